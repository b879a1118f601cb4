"""fleet_node (docs/interface.md, "Node fleet"): many arms in one process, each node reading
its parameters as it would alone.

In process: the fleet built on a context of the test's own whose arguments are what a
command line would give (``-r __ns:=``, ``--params-file``, ``-p``), checked through the ROS
graph and each node's parameters; three arms in lockstep, each on the zero-delay loop
(test_lockstep's oracle: closed form + textbook RK4 + Pinocchio's gravity). Installed: the
console script, its arms held at the configured pose with G(θ) applied (Pinocchio), its
refusals, and clean stops on SIGINT and SIGTERM.
"""

import signal
import threading
import time

import pytest
import yaml

from conftest import REPO, spin_until, stop_cleanly, wait_until
from oracles import PinocchioArm
from twor_sim.model.dynamics import ArmParams

pytestmark = pytest.mark.ros

CONFIG = str(REPO / "config/twor_sim.yaml")
POSE = [0.3, -0.5]  # config/twor_sim.yaml's initial_positions
MODEL = ArmParams(1.0, 1.0, 1.0, 1.0)  # config/twor_sim.yaml's model


@pytest.fixture
def fleet_on():
    """``fleet_on(*ros_args, **kwargs)``: a FleetNode on a context initialised with those
    arguments, spun by an executor of that context (``.spin_until(pred, timeout, what)``);
    everything destroyed after the test."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from twor_sim.ros.fleet_node import FleetNode

    made = []

    class Running:
        def __init__(self, ros_args, kwargs):
            self.context = rclpy.Context()
            rclpy.init(args=["--ros-args", *ros_args], context=self.context)
            self.executor = SingleThreadedExecutor(context=self.context)
            made.append(self)
            self.fleet = FleetNode(context=self.context, **kwargs)
            for n in (self.fleet, *self.fleet.nodes):
                self.executor.add_node(n)

        def node(self, name):
            from rclpy.node import Node

            n = Node(name, context=self.context)
            self.executor.add_node(n)
            return n

        def spin_until(self, predicate, timeout, what):
            spin_until(self.executor, predicate, timeout, what)

    def start(*ros_args, **kwargs):
        return Running(list(ros_args), kwargs)

    yield start
    for r in made:
        fleet = getattr(r, "fleet", None)
        if fleet is not None:
            fleet.stop()
        for n in list(r.executor.get_nodes()):
            r.executor.remove_node(n)
            n.destroy_node()
        r.executor.shutdown()
        if r.context.ok():
            rclpy.shutdown(context=r.context)


class _Samples(dict):
    """Every joint_states sample on ``topic``, {stamp ns: (θ, θ̇, τ)} (copies collapse)."""

    def __init__(self, node, topic: str) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        super().__init__()
        qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        self.subscription = node.create_subscription(JointState, topic, self._on, qos)

    def _on(self, m) -> None:
        self[m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec] = (
            tuple(m.position), tuple(m.velocity), tuple(m.effort))


def _graph_nodes(node) -> set[str]:
    return {f"{ns.rstrip('/')}/{name}" for name, ns in node.get_node_names_and_namespaces()}


def test_arms_in_namespaces_relative_to_the_process_namespace(fleet_on):
    """-r __ns:=/lab, arms:=3, first_arm:=2: /lab/arm2 ... /lab/arm4, each a simulator and
    its gravity_compensation, on one physics thread and one subscription thread (no thread of
    their own)."""
    own = ("twor_sim_physics", "twor_sim_commands", "twor_sim_joint_states")  # a node's own threads
    before = {t for t in threading.enumerate() if t.name in own}
    r = fleet_on("-r", "__ns:=/lab", "--params-file", CONFIG, "-p", "arms:=3", "-p", "first_arm:=2")
    assert r.fleet.get_fully_qualified_name() == "/lab/fleet"
    names = [n.get_fully_qualified_name() for n in r.fleet.nodes]
    assert names == [f"/lab/arm{k}/{n}" for k in (2, 3, 4) for n in ("simulator", "gravity_compensation")]
    assert {t for t in threading.enumerate() if t.name in own} <= before
    assert r.fleet.physics.members == 3 and r.fleet.physics.is_alive and r.fleet.subscription_thread.is_alive
    probe = r.node("fleet_test_probe")
    expected = {"/lab/fleet", *names}
    r.spin_until(lambda: expected <= _graph_nodes(probe), 30.0, "every hosted node in the graph")
    assert r.fleet.get_parameter("arms").value == 3 and r.fleet.get_parameter("first_arm").value == 2
    assert r.fleet.get_parameter("controller").value == "gravity_compensation"


def test_launch_style_node_remap_renames_only_the_fleet(fleet_on):
    """ros2 launch gives the process -r __node:=fleet_a: the hosted nodes keep their names."""
    r = fleet_on("-r", "__node:=fleet_a", "--params-file", CONFIG, "-p", "arms:=1")
    assert r.fleet.get_fully_qualified_name() == "/fleet_a"
    assert [n.get_fully_qualified_name() for n in r.fleet.nodes] == ["/arm0/simulator",
                                                                      "/arm0/gravity_compensation"]


@pytest.mark.parametrize("controller, hosted", [("computed_torque", ["simulator", "computed_torque"]),
                                                ("none", ["simulator"])])
def test_controller_choice(fleet_on, controller, hosted):
    r = fleet_on("--params-file", CONFIG, "-p", "arms:=2", "-p", f"controller:={controller}")
    assert [n.get_fully_qualified_name() for n in r.fleet.nodes] == \
        [f"/arm{k}/{h}" for k in (0, 1) for h in hosted]


def test_every_node_reads_the_file_per_arm_sections_and_the_command_line(fleet_on, tmp_path):
    """/**/simulator for all, /arm1/simulator for arm 1 only (winning over /**), -p for
    every node of the process; with publish_clock each arm publishes its own armK/clock."""
    params = tmp_path / "fleet.yaml"
    params.write_text(yaml.safe_dump({
        "/**": {"ros__parameters": {"lengths": [0.7, 0.6]}},
        "/**/simulator": {"ros__parameters": {"initial_positions": [0.1, 0.2], "publish_clock": True}},
        "/arm1/simulator": {"ros__parameters": {"initial_positions": [0.4, -0.2]}},
        "/**/gravity_compensation": {"ros__parameters": {"kd": [1.0, 2.0]}},
        "/arm2/gravity_compensation": {"ros__parameters": {"kd": [3.0, 4.0]}},
    }))
    # (-p names parameters no file section sets: a /**/<node> section of a file wins over a
    # bare -p in rcl's matching, for a node alone as here)
    r = fleet_on("--params-file", CONFIG, "--params-file", str(params), "-p", "arms:=3",
                 "-p", "lockstep_timeout:=3.5", "-p", "feedforward_timeout:=0.7")
    by_name = {n.get_fully_qualified_name(): n for n in r.fleet.nodes}

    def value(node, name):
        v = by_name[node].get_parameter(name).value
        return v if isinstance(v, (str, bool, int, float)) else list(v)

    assert value("/arm0/simulator", "initial_positions") == [0.1, 0.2]
    assert value("/arm1/simulator", "initial_positions") == [0.4, -0.2]
    assert value("/arm2/simulator", "initial_positions") == [0.1, 0.2]
    for k in range(3):
        assert value(f"/arm{k}/simulator", "lockstep_timeout") == 3.5  # -p: every node
        assert value(f"/arm{k}/gravity_compensation", "feedforward_timeout") == 0.7
        assert value(f"/arm{k}/simulator", "lengths") == [0.7, 0.6]
        assert value(f"/arm{k}/gravity_compensation", "lengths") == [0.7, 0.6]
    assert value("/arm0/gravity_compensation", "kd") == [1.0, 2.0]
    assert value("/arm2/gravity_compensation", "kd") == [3.0, 4.0]
    probe = r.node("fleet_test_probe")

    def topics():
        return {name for name, _ in probe.get_topic_names_and_types()}

    r.spin_until(lambda: {f"/arm{k}/clock" for k in range(3)} <= topics(), 30.0, "every arm's own clock")
    assert "/clock" not in topics()


@pytest.mark.parametrize("ros_args, reason", [
    (["-p", "arms:=0"], "parameter 'arms' must be an integer >= 1 (got 0)"),
    (["-p", "first_arm:=-1"], "parameter 'first_arm' must be an integer >= 0 (got -1)"),
    (["-p", "controller:=pid"], "parameter 'controller' must be one of gravity_compensation, "
                                "computed_torque, none (got 'pid')"),
    (["-p", "arms:=2.5"], "parameter 'arms' must be an integer (got the double 2.5)"),
])
def test_invalid_fleet_parameters_are_refused_with_the_reason(fleet_on, ros_args, reason):
    from twor_sim.ros.params.binding import ConfigurationError

    with pytest.raises(ConfigurationError) as e:
        fleet_on("--params-file", CONFIG, *ros_args)
    assert str(e.value) == reason


def test_an_invalid_arm_is_refused_naming_it_and_nothing_is_left_running(fleet_on, tmp_path):
    import rclpy
    from rclpy.node import Node

    from twor_sim.ros.params.binding import ConfigurationError

    params = tmp_path / "bad.yaml"
    params.write_text(yaml.safe_dump({"/arm1/simulator": {"ros__parameters": {"masses": [1.0, -2.0]}}}))
    threads = threading.active_count()
    with pytest.raises(ConfigurationError) as e:
        fleet_on("--params-file", CONFIG, "--params-file", str(params), "-p", "arms:=3")
    assert str(e.value).startswith("/arm1/simulator: parameter 'masses'"), str(e.value)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        probe = Node("fleet_test_probe", context=ctx)
        time.sleep(1.0)  # (nothing to wait for: checking that nothing shows up)
        assert not {n for n in _graph_nodes(probe) if "/arm" in n or n.endswith("/fleet")}
        probe.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    wait_until(lambda: threading.active_count() <= threads, 10.0, "the fleet's physics thread to end")


def test_three_arms_in_lockstep_are_each_the_zero_delay_loop(fleet_on, tmp_path):
    """Lockstep as fast as possible through the parameter file, as a user would set it:
    every sample of every arm on the zero-delay PD + G loop (1e-9 rad over 2 s simulated)."""
    import test_lockstep as ls  # (its oracle: closed form, textbook RK4, Pinocchio's G)
    from test_lockstep import KD, KP, LONG_TIMEOUT, START, TARGET

    params = tmp_path / "lockstep.yaml"
    params.write_text(yaml.safe_dump({
        "/**/simulator": {"ros__parameters": {
            "physics_rate": ls.PHYSICS_RATE, "publish_rate": ls.PUBLISH_RATE, "lockstep": True,
            "real_time_factor": 0.0, "initial_positions": list(START), "effort_limits": [1000.0, 1000.0],
            "lockstep_timeout": LONG_TIMEOUT, "wait_for_command": False}},
        "/**/gravity_compensation": {"ros__parameters": {
            "kp": list(KP), "kd": list(KD), "target_positions": list(TARGET)}},
    }))
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    r = fleet_on("--params-file", CONFIG, "--params-file", str(params), "-p", "arms:=3", autostart=False)
    # The recorders on an executor of their own, on a thread: on the fleet's executor (six
    # nodes' services and parameters in its wait set) they took a sample per wait and fell so
    # far behind lockstep that the simulators' reliable depth-10 history dropped samples
    # (arm 1: samples 3 to 3116 never arrived, a CI run).
    node = Node("fleet_recorders", context=r.context)
    rec_executor = SingleThreadedExecutor(context=r.context)
    rec_executor.add_node(node)
    recorders = [_Samples(node, f"/arm{k}/joint_states") for k in range(3)]
    done = threading.Event()
    spinner = threading.Thread(target=lambda: [rec_executor.spin_once(timeout_sec=0.05) for _ in
                                               iter(done.is_set, True)], daemon=True)
    spinner.start()
    try:
        # The arms start once every recorder has matched its arm (a recorder made after the
        # start misses the samples published before it matched).
        r.spin_until(lambda: all(rec.subscription.get_publisher_count() > 0 for rec in recorders), 30.0,
                     "the recorders matched to every arm's joint_states")
        r.fleet.start()
        sims = r.fleet.simulators
        r.spin_until(lambda: all(max(rec, default=-1) - s.start_time_ns >= 2 * 10**9
                                 for s, rec in zip(sims, recorders)), 180.0, "2 s simulated on every arm")
    finally:
        done.set()
        spinner.join(5.0)
        rec_executor.remove_node(node)
        node.destroy_node()
        rec_executor.shutdown()
    period = round(1e9 / ls.PUBLISH_RATE)
    for k, (sim, rec) in enumerate(zip(sims, recorders)):
        indexed = {}
        for ns, row in rec.items():
            i, rest = divmod(ns - sim.start_time_ns, period)
            assert rest == 0, f"arm {k}: stamp {ns} is not on a sample boundary"
            indexed[i] = row
        ls.assert_on_oracle(indexed, 200, f"fleet arm {k} of 3")
        assert sim.lockstep_timeouts == 0
    r.fleet.stop()  # clean: both shared threads end, then every node goes
    assert not r.fleet.physics.is_alive and not r.fleet.subscription_thread.is_alive


# ---------------------------------------------------------------------------- installed


@pytest.fixture
def start_fleet(colcon_install, tmp_path):
    """``start_fleet(*ros_args)``: the installed fleet_node as ``ros2 run`` starts it, with
    the installed config file; killed by its pid if still running after the test."""
    import subprocess

    from conftest import installed_env

    config = str(colcon_install / "share/twor_sim/config/twor_sim.yaml")
    procs = []

    def start(*ros_args):
        cmd = [str(colcon_install / "lib/twor_sim/fleet_node"), "--ros-args", "--params-file", config,
               *ros_args]
        procs.append(subprocess.Popen(cmd, env=installed_env(colcon_install), cwd=tmp_path,
                                      stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True))
        return procs[-1]

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
        proc.communicate(timeout=20.0)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_installed_fleet_holds_every_arm_and_stops_cleanly(start_fleet, ros_context, executor, sig):
    """fleet_node --ros-args --params-file <config> -p arms:=3 -r __ns:=/f: /f/arm0 ...
    /f/arm2 held at the configured pose, G(θ) applied (Pinocchio), simulated time
    advancing; a signal stops the process: status 0, no traceback."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    g = PinocchioArm(MODEL).gravity(POSE)
    proc = start_fleet("-r", "__ns:=/f", "-p", "arms:=3")
    node = Node("fleet_test_probe", context=ros_context)
    executor.add_node(node)
    got = {k: [] for k in range(3)}
    for k in range(3):
        node.create_subscription(JointState, f"/f/arm{k}/joint_states", lambda m, k=k: got[k].append(m), 10)

    def every_arm_ran_a_second():
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        return all(v and v[-1].effort[0] != 0.0 and _t(v[-1]) - _t(v[0]) >= 1.0 for v in got.values())

    try:
        spin_until(executor, every_arm_ran_a_second, 90.0, "1 s of joint_states from every arm")
        for k, msgs in got.items():
            last = msgs[-1]
            assert list(last.position) == pytest.approx(POSE, abs=1e-9), f"arm{k}"
            assert list(last.velocity) == pytest.approx([0.0, 0.0], abs=1e-9), f"arm{k}"
            assert list(last.effort) == pytest.approx(list(g), abs=1e-12), f"arm{k}"
    finally:
        out, err = stop_cleanly(proc, sig, 30, "fleet_node")
    assert "hosting 3 arms" in err + out


@pytest.mark.slow
def test_installed_fleet_refuses_invalid_parameters_with_status_2(start_fleet):
    proc = start_fleet("-p", "arms:=0")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, err
    assert "[fleet] invalid configuration: parameter 'arms' must be an integer >= 1 (got 0)" in err
    assert "Traceback" not in err


def _t(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
