"""The gravity_compensation node alone, in-process: a test node feeds it JointStates and
feed-forward and reads its effort_commands.

Expected torques are computed here from the Pinocchio model (test/oracles.py), not from
twor_sim. Waiting is always on a condition with a deadline (spin_until). "No command was
sent for message A" is shown by sending a good message B after it on the same topic:
messages and the answers to them are delivered in order, so the next command to arrive
must be B's.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from conftest import REPO, refusal, spin_until, stop_cleanly
from oracles import expected_effort
from recorders import Commands
from twor_sim.model.dynamics import ArmParams
from twor_sim.ros.gravity_compensation_node import GravityCompensationNode
from twor_sim.ros.params.binding import ConfigurationError
from twor_sim.stamps import ns_to_sec_nanosec

pytestmark = pytest.mark.ros

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
P = ArmParams(1.0, 1.0, 1.0, 1.0)


class Probe(Node):
    """Publishes joint_states and feedforward_efforts, records effort_commands."""

    def __init__(self, context):
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        super().__init__("gc_probe", context=context)
        self.JointState, self.Array = JointState, Float64MultiArray
        self.js = self.create_publisher(JointState, "joint_states", QOS)
        self.ff = self.create_publisher(Float64MultiArray, "feedforward_efforts", QOS)
        self.commands = Commands(self, qos=QOS).commands
        self.stamp_ns = 1_000_000_000

    def send(self, q=(0.3, -0.5), dq=(0.0, 0.0), names=("joint1", "joint2"), *, stamp_ns=None,
             position=None, velocity=None):
        msg = self.JointState()
        self.stamp_ns = self.stamp_ns + 10_000_000 if stamp_ns is None else stamp_ns
        msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_sec_nanosec(self.stamp_ns)
        msg.name = list(names)
        msg.position = [float(v) for v in (q if position is None else position)]
        msg.velocity = [float(v) for v in (dq if velocity is None else velocity)]
        self.js.publish(msg)

    def send_ff(self, data):
        self.ff.publish(self.Array(data=[float(v) for v in data]))


@pytest.fixture
def setup(ros_context, executor):
    """make(**params) -> (controller, probe), both spinning in ``executor``, connected."""

    def make(**params):
        ctl = GravityCompensationNode(context=ros_context,
                                      parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        probe = Probe(ros_context)
        executor.add_node(ctl)
        executor.add_node(probe)
        spin_until(executor, lambda: probe.js.get_subscription_count() >= 1
                   and probe.ff.get_subscription_count() >= 1
                   and ctl._pub.get_subscription_count() >= 1, what="discovery")
        return ctl, probe

    return make


def exchange(executor, probe, n_before, **send_kwargs):
    """Send one JointState and wait for the next command; returns it."""
    probe.send(**send_kwargs)
    spin_until(executor, lambda: len(probe.commands) > n_before, what="effort command")
    return np.array(probe.commands[n_before])


# ------------------------------------------------------------------------------ topics


def test_names_matched_in_any_order(executor, setup):
    ctl, probe = setup()
    rng = np.random.default_rng(3)
    for i in range(6):
        q = rng.uniform(-3, 3, 2)
        names, pos = ["joint1", "joint2", "wrist"], [q[0], q[1], 7.0]
        order = rng.permutation(3)
        tau = exchange(executor, probe, i, names=[names[j] for j in order], q=[pos[j] for j in order],
                       dq=[0.0, 0.0, 0.0])
        np.testing.assert_allclose(tau, expected_effort(P, q), atol=1e-12)


def test_custom_joint_names_and_model(executor, setup):
    p = ArmParams(0.5, 2.0, 0.8, 1.3, g=3.0)
    ctl, probe = setup(joint_names=["elbow", "shoulder"], masses=[0.5, 2.0], lengths=[0.8, 1.3], gravity=3.0)
    tau = exchange(executor, probe, 0, names=["shoulder", "elbow"], q=[-0.4, 1.1])
    # [elbow, shoulder] = [θ1, θ2]
    np.testing.assert_allclose(tau, expected_effort(p, [1.1, -0.4]), atol=1e-12)


@pytest.mark.parametrize("bad, reason", [
    (dict(names=["joint1"], q=[0.1], dq=[0.0]), "joint 'joint2' is missing"),
    (dict(names=["joint1", "joint1"]), "joint 'joint1' appears 2 times"),
    (dict(names=["joint1", "joint2", "joint2"], q=[0.0] * 3, dq=[]), "appears 2 times"),
    (dict(q=[0.1, float("nan")]), "position of joint 'joint2' is nan"),
    (dict(dq=[float("inf"), 0.0]), "velocity of joint 'joint1' is inf"),
    (dict(position=[0.1, 0.2, 0.3]), "2 names but 3 positions"),
    (dict(velocity=[0.0]), "2 names but 1 velocities"),
])
def test_bad_joint_state_gets_no_command(executor, setup, bad, reason):
    ctl, probe = setup()
    probe.send(**bad)
    tau = exchange(executor, probe, 0, q=(0.7, 0.2))
    assert len(probe.commands) == 1  # the bad message produced nothing before it
    np.testing.assert_allclose(tau, expected_effort(P, (0.7, 0.2)), atol=1e-12)
    assert ctl.rejected == 1 and reason in ctl.last_rejection


def test_empty_velocity_accepted_without_kd_rejected_with_kd(executor, setup):
    ctl, probe = setup()
    tau = exchange(executor, probe, 0, q=(0.2, 0.4), dq=[])
    np.testing.assert_allclose(tau, expected_effort(P, (0.2, 0.4)), atol=1e-12)
    assert ctl.set_parameters([Parameter("kd", value=[1.0, 1.0])])[0].successful
    probe.send(dq=[])
    tau = exchange(executor, probe, 1, q=(0.2, 0.4), dq=(1.0, -1.0))
    assert len(probe.commands) == 2 and "no velocities" in ctl.last_rejection
    np.testing.assert_allclose(tau, expected_effort(P, (0.2, 0.4), (1.0, -1.0), kd=(1.0, 1.0)), atol=1e-12)


def test_exactly_one_command_per_joint_state(executor, setup):
    ctl, probe = setup()
    rng = np.random.default_rng(11)
    qs = rng.uniform(-3, 3, (40, 2))
    for burst in range(5):  # bursts of 8: within the depth-10 queues, so nothing is dropped
        for q in qs[8 * burst:8 * burst + 8]:
            probe.send(q=q)
        spin_until(executor, lambda n=8 * burst + 8: len(probe.commands) >= n, what="a burst of commands")
    probe.send(q=(0.0, 0.0))  # sentinel: its answer arrives after any extra answers
    spin_until(executor, lambda: len(probe.commands) >= 41, what="sentinel command")
    assert len(probe.commands) == 41 and ctl.commands_sent == 41
    np.testing.assert_allclose(probe.commands[:40], [expected_effort(P, q) for q in qs], atol=1e-12)


def test_pd_and_feedforward_terms(executor, setup):
    kp, kd, target = (30.0, 12.0), (4.0, 1.5), (0.4, -1.2)
    ctl, probe = setup(kp=list(kp), kd=list(kd), target_positions=list(target))
    q, dq, ff = (0.1, 0.3), (0.5, -2.0), (0.7, -0.25)
    tau = exchange(executor, probe, 0, q=q, dq=dq)
    np.testing.assert_allclose(tau, expected_effort(P, q, dq, kp, kd, target), atol=1e-12)
    probe.send_ff(ff)
    probe.send_ff([1.0, float("nan")])  # rejected: the previous feed-forward stays
    spin_until(executor, lambda: ctl.rejected == 1, what="feed-forward rejection")
    tau = exchange(executor, probe, 1, q=q, dq=dq)
    np.testing.assert_allclose(tau, expected_effort(P, q, dq, kp, kd, target, ff), atol=1e-12)
    assert "finite" in ctl.last_rejection


def test_stale_feedforward_drops_to_zero_on_joint_state_time(executor, setup):
    ctl, probe = setup(feedforward_timeout=0.5)
    q, ff, t0 = (0.3, -0.5), (2.0, -1.0), 50_000_000_000
    exchange(executor, probe, 0, q=q, stamp_ns=t0)  # the controller's time is now t0
    probe.send_ff(ff)
    # The feed-forward is stamped t0 on arrival; wait for it without sending any JointState.
    spin_until(executor, lambda: ctl._ff.active, what="feed-forward received")
    answers = [exchange(executor, probe, i + 1, q=q, stamp_ns=t0 + dt)
               for i, dt in enumerate([100_000_000, 500_000_000, 500_000_001, 400_000_000])]
    g = expected_effort(P, q)
    np.testing.assert_allclose(answers[0], g + ff, atol=1e-12)
    np.testing.assert_allclose(answers[1], g + ff, atol=1e-12)  # age = timeout: still in force
    np.testing.assert_allclose(answers[2], g, atol=1e-12)  # older: dropped
    np.testing.assert_allclose(answers[3], g, atol=1e-12)  # and stays dropped
    probe.send_ff(ff)  # a new one counts again
    spin_until(executor, lambda: ctl._ff.active, what="second feed-forward")
    tau = exchange(executor, probe, 5, q=q, stamp_ns=t0 + 900_000_000)
    np.testing.assert_allclose(tau, g + ff, atol=1e-12)


# -------------------------------------------------------------------------- parameters


@pytest.mark.parametrize("name, value, reason", [
    ("kp", [-1.0, 0.0], "'kp' must be >= 0"),
    ("kd", [0.0, float("nan")], "'kd' must be finite"),
    ("kp", [1.0, 2.0, 3.0], "'kp' must have exactly 2 values"),
    ("target_positions", [0.5], "'target_positions' must have exactly 2 values"),
    ("target_positions", [float("inf"), 0.0], "'target_positions' must be finite"),
    ("masses", [1.0, 0.0], "'masses' must be > 0"),
    ("lengths", [1.0], "'lengths' must have exactly 2 values"),
    ("joint_names", ["a", "a"], "'joint_names' must be 2 distinct"),
    ("feedforward_timeout", -0.1,
     "parameter 'feedforward_timeout' must be finite and between 0 and 1000000000 (got -0.1)"),
    ("feedforward_timeout", float("nan"),
     "parameter 'feedforward_timeout' must be finite and between 0 and 1000000000 (got nan)"),
])  # (types, unset and the other checks of the parameter machinery: test_ros_params.py)
def test_invalid_run_time_change_refused_with_reason(executor, setup, name, value, reason):
    ctl, probe = setup(kp=[5.0, 5.0], target_positions=[0.1, 0.2])
    before = ctl.config
    values = {n: ctl.get_parameter(n) for n in ("kp", "target_positions", name)}
    result = ctl.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful and reason in result.reason
    if reason.startswith("parameter"):
        assert result.reason == reason
    assert ctl.config == before
    for n, p in values.items():
        assert ctl.get_parameter(n).type_ == p.type_ and list(np.atleast_1d(ctl.get_parameter(n).value)) == \
            list(np.atleast_1d(p.value)), n
        assert ctl.describe_parameter(n).type == p.type_.value, n
    tau = exchange(executor, probe, 0, q=(0.3, -0.5))
    expected = expected_effort(P, (0.3, -0.5), kp=(5.0, 5.0), target=(0.1, 0.2))
    np.testing.assert_allclose(tau, expected, atol=1e-12)


def test_run_time_changes_take_effect(executor, setup):
    ctl, probe = setup()
    q, dq = (0.3, -0.5), (0.2, 0.1)
    assert all(r.successful for r in ctl.set_parameters([
        Parameter("kp", value=[10, 20]),  # integers accepted for doubles
        Parameter("kd", value=[1.0, 2.0]),
        Parameter("target_positions", value=[0.0, 0.0])]))
    tau = exchange(executor, probe, 0, q=q, dq=dq)
    np.testing.assert_allclose(tau, expected_effort(P, q, dq, (10, 20), (1, 2), (0, 0)), atol=1e-12)
    # Empty target: no position term. `ros2 param set` sends `[]` as an empty bool array.
    assert ctl.set_parameters([Parameter("target_positions", Parameter.Type.BOOL_ARRAY, [])])[0].successful
    assert ctl.config.target_positions is None
    tau = exchange(executor, probe, 1, q=q, dq=dq)
    np.testing.assert_allclose(tau, expected_effort(P, q, dq, kd=(1, 2)), atol=1e-12)
    # A different model (mismatch studies), changed as a whole.
    p2 = ArmParams(1.0, 1.1, 1.0, 1.0, g=9.81)
    assert ctl.set_parameters_atomically([Parameter("masses", value=[1.0, 1.1]),
                                          Parameter("kd", value=[0.0, 0.0])]).successful
    tau = exchange(executor, probe, 2, q=q, dq=dq)
    np.testing.assert_allclose(tau, expected_effort(p2, q), atol=1e-12)


@pytest.mark.parametrize("name, value, reason", [
    ("kd", [-1.0, 0.0], "parameter 'kd' must be >= 0 (got [-1.0, 0.0])"),
    ("target_positions", [0.1], "parameter 'target_positions' must have exactly 2 values (got 1: [0.1])"),
    ("feedforward_timeout", -1,
     "parameter 'feedforward_timeout' must be finite and between 0 and 1000000000 (got -1)"),
    ("kp", None, "parameter 'kp' must have exactly 2 values (got 0: [])"),  # None: as `-p kp:=[]` arrives
])
def test_invalid_start_up_parameters_raise_configuration_error(ros_context, name, value, reason):
    with pytest.raises(ConfigurationError) as e:
        GravityCompensationNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])
    assert str(e.value) == reason


def test_specs_are_the_interface_and_take_the_control_law_defaults():
    """The node's own parameters, their defaults (GravityCompensationConfig's) and rules."""
    from twor_sim.control.gravity_compensation import GravityCompensationConfig
    from twor_sim.ros.gravity_compensation_node import SPECS

    specs = {s.name: s for s in SPECS}
    assert list(specs) == ["masses", "lengths", "gravity", "joint_names", "kp", "kd", "target_positions",
                           "feedforward_timeout"]
    law = GravityCompensationConfig(P)
    assert [specs[n].default for n in ("kp", "kd", "target_positions", "feedforward_timeout")] == \
        [list(law.kp), list(law.kd), [], law.feedforward_timeout] == [[0.0, 0.0], [0.0, 0.0], [], 0.5]
    assert specs["target_positions"].param_type == Parameter.Type.DOUBLE_ARRAY
    assert specs["feedforward_timeout"].range == (0.0, 1e9)
    assert not any(s.read_only for s in SPECS)  # all changeable at run time


@pytest.mark.parametrize("args", [
    ["--params-file", str(REPO / "config/twor_sim.yaml")],  # contains `target_positions: []`
    ["-p", "target_positions:=[]"],
])
def test_empty_target_from_yaml_and_command_line(args):
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["--ros-args", *args])
    try:
        node = GravityCompensationNode(context=ctx)
        assert node.config.target_positions is None
        assert node.get_parameter("target_positions").value == []
        assert node.get_parameter("target_positions").type_ == Parameter.Type.DOUBLE_ARRAY
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


@pytest.mark.slow
@pytest.mark.parametrize("arg, reason", [
    ("kp:=[-1.0, 2.0]", "parameter 'kp' must be >= 0 (got [-1.0, 2.0])"),
    ("kp:=[]", "parameter 'kp' must have exactly 2 values (got 0: [])"),
    ("gravity:=abc", "parameter 'gravity' must be a double (got the string 'abc')"),
])
def test_installed_executable_exits_2_with_a_reason_on_bad_parameters(start_installed, arg, reason):
    assert refusal(start_installed("gravity_compensation_node", arg), "gravity_compensation") == reason


@pytest.mark.slow
def test_module_runs_and_exits_cleanly_on_sigint():
    """``python -m twor_sim.ros.gravity_compensation_node`` from the source tree: starts,
    serves, and exits 0 on SIGINT without a traceback."""
    import os
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "-u", "-m", "twor_sim.ros.gravity_compensation_node",
                             "--ros-args", "--params-file", str(REPO / "config/twor_sim.yaml")],
                            cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # Ready once it answers: spin a probe until a command comes back.
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        probe = Probe(ctx)
        ex.add_node(probe)
        deadline = time.monotonic() + 30
        while not probe.commands:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no command from the controller process"
            if probe.js.get_subscription_count() >= 1:
                probe.send()
            ex.spin_once(timeout_sec=0.05)
        np.testing.assert_allclose(probe.commands[0], expected_effort(P, (0.3, -0.5)), atol=1e-12)
        probe.destroy_node()
        ex.shutdown()
        rclpy.shutdown(context=ctx)
    finally:
        stop_cleanly(proc, signal.SIGINT, 20, "gravity_compensation_node")
