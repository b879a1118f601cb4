"""The ``simulator`` node in-process: its own rclpy context, a test node beside it, one
executor, and assertions on the messages it publishes.

Motion is checked sample by sample against an independent reference: a textbook RK4
written below over the closed-form dynamics of shared/design/dynamics.md (and, once,
over Pinocchio's ABA), evaluated at the simulated time each JointState's stamp says
(stamp − start stamp). Nothing here imports twor_sim's dynamics or integrators.

Synchronisation is always "spin until a condition, with a deadline" (conftest.spin_until).
Where a test must know *when* (in simulated steps) the node handled a command or a reset,
it wraps that method of the node's Simulator and records the step count at the call (see
:func:`record_steps`); with the simulator paused around parameter changes, the change
step is simply the pause step.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402

from conftest import spin_until, wait_until  # noqa: E402
from oracles import PinocchioArm, closed_form_accel, rk4_reference  # noqa: E402
from twor_sim.dynamics import ArmParams  # noqa: E402  (a value holder; the physics is the oracles')
from twor_sim.ros_params import ConfigurationError  # noqa: E402
from twor_sim.simulator_node import SPECS as SIM_SPECS  # noqa: E402
from twor_sim.simulator_node import SimulatorNode  # noqa: E402

pytestmark = pytest.mark.ros

TOL = 1e-9  # rad, rad/s: node vs reference, sample by sample
FAST = 0.0  # real_time_factor: as fast as possible
# real_time_factor for runs that need most samples: fast mode outruns the test's
# subscription (on a loaded machine it may see 1 sample in 100); paced at 20x it keeps up.
QUICK = 20.0


# ------------------------------------------------------------------ reference physics
# The independent references of test/oracles.py: θ̈ transcribed from dynamics.md or from
# Pinocchio's ABA, integrated by a textbook RK4.


def pinocchio_accel(m1, m2, l1, l2, g):
    """The same arm in Pinocchio (test/oracles.py); ABA."""
    pytest.importorskip("pinocchio")
    return PinocchioArm(ArmParams(m1, m2, l1, l2, g)).accel()


# ------------------------------------------------------------------------ harness


class Sample:
    __slots__ = ("ns", "step", "x", "effort", "names", "wall")

    def __init__(self, ns, step, x, effort, names, wall):
        self.ns, self.step, self.x, self.effort, self.names, self.wall = ns, step, x, effort, names, wall


def record_steps(simulator, method: str) -> list[int]:
    """Wrap one method of the node's Simulator (``set_command``, ``reset``), which the node
    calls with its lock held; returns the list, appended at each call (accepted or not),
    of the step count at which the call took effect."""
    steps: list[int] = []
    inner = getattr(simulator, method)

    def wrapped(*args, **kwargs):
        try:
            return inner(*args, **kwargs)
        finally:
            steps.append(simulator.steps)

    setattr(simulator, method, wrapped)
    return steps


class Harness:
    """A SimulatorNode plus a test node in one context and executor."""

    def __init__(self, ros_context, executor, *, autostart=True, on_sample=None, **params):
        self.executor = executor
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        self.sim = SimulatorNode(context=ros_context, parameter_overrides=overrides, autostart=autostart)
        executor.add_node(self.sim)
        self.rate = self.sim.get_parameter("physics_rate").value
        self.node = Node("sim_tester", context=ros_context)
        executor.add_node(self.node)
        self.samples: list[Sample] = []
        self.clock: list[int] = []
        self._on_sample = on_sample
        # Deep enough that fast mode (thousands of samples per second) loses few of them.
        qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        self.js_sub = self.node.create_subscription(JointState, "joint_states", self._on_js, qos)
        self.cmd_pub = self.node.create_publisher(Float64MultiArray, "effort_commands", 10)
        self.reset_cli = self.node.create_client(Trigger, "/simulator/reset")
        self.pause_cli = self.node.create_client(SetBool, "/simulator/set_paused")
        self.params = AsyncParameterClient(self.node, "simulator")
        self.commands_taken = record_steps(self.sim.simulator, "set_command")
        self.resets_done = record_steps(self.sim.simulator, "reset")
        self.spin_until(lambda: self.cmd_pub.get_subscription_count() > 0 and self.js_sub.get_publisher_count() > 0,
                        what="discovery of the simulator's topics")

    def _on_js(self, msg: JointState) -> None:
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec - self.sim.start_time_ns
        step = round(ns * self.rate / 1e9)
        assert ns == round(step * 1_000_000_000 / self.rate), f"stamp {ns} ns is not on the step grid"
        s = Sample(ns, step, tuple(msg.position) + tuple(msg.velocity), tuple(msg.effort), tuple(msg.name),
                   time.monotonic())
        self.samples.append(s)
        if self._on_sample is not None:
            self._on_sample(s)

    def spin_until(self, predicate, timeout=10.0, what="condition"):
        spin_until(self.executor, predicate, timeout=timeout, what=what)

    def spin_for(self, seconds):
        """Observe for a wall-time window (not a synchronisation: nothing is awaited)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def until_step(self, step, timeout=10.0):
        self.spin_until(lambda: self.samples and self.samples[-1].step >= step, timeout,
                        what=f"a JointState at or after step {step}")

    def steps(self) -> int:
        with self.sim.lock:
            return self.sim.simulator.steps

    def send(self, data) -> None:
        self.cmd_pub.publish(Float64MultiArray(data=[float(v) for v in data]))

    def send_and_wait(self, data, count=1) -> int:
        """Publish and wait until the node has handled it; the step it took effect at."""
        n = len(self.commands_taken)
        self.send(data)
        self.spin_until(lambda: len(self.commands_taken) >= n + count, what="the node to take the command")
        return self.commands_taken[n]

    def call(self, client, request, timeout=10.0):
        assert client.wait_for_service(timeout_sec=timeout), f"service {client.srv_name} not available"
        future = client.call_async(request)
        self.spin_until(future.done, timeout, what=f"a response from {client.srv_name}")
        return future.result()

    def pause(self, paused: bool) -> int:
        """Pause or resume; returns the step count right after (the pause step)."""
        response = self.call(self.pause_cli, SetBool.Request(data=paused))
        assert response.success
        return self.steps()

    def set_params(self, *params, timeout=10.0):
        assert self.params.wait_for_services(timeout_sec=timeout)
        future = self.params.set_parameters(list(params))
        self.spin_until(future.done, timeout, what="set_parameters")
        return future.result().results

    def after(self, step):
        return [s for s in self.samples if s.step > step]


def deviation(samples, ref, offset=0):
    """Largest |node − reference| over all samples (reference indexed by step − offset)."""
    assert samples, "no samples to compare"
    return max(float(np.max(np.abs(np.array(s.x) - ref[s.step - offset]))) for s in samples)


ARM = dict(masses=[1.0, 2.0], lengths=[0.8, 0.6], gravity=9.81)
ARM_ARGS = (1.0, 2.0, 0.8, 0.6, 9.81)
X0 = (0.3, -0.5, 0.5, -1.0)


# ------------------------------------------------------------------ motion vs reference


@pytest.mark.parametrize("physics_rate, publish_rate, damping", [
    (1000.0, 100.0, [0.0, 0.0]),
    (1000.0, 300.0, [0.1, 0.05]),  # non-integer steps per sample: sample k after step ceil(10k/3)
])
def test_passive_motion_matches_reference(ros_context, executor, physics_rate, publish_rate, damping):
    h = Harness(ros_context, executor, autostart=False, real_time_factor=QUICK, physics_rate=physics_rate,
                publish_rate=publish_rate, damping=damping, initial_positions=list(X0[:2]),
                initial_velocities=list(X0[2:]), **ARM)
    n = int(3 * physics_rate)
    ref = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1.0 / physics_rate, n, damping=damping)
    h.sim.start()
    h.until_step(n)
    samples = [s for s in h.samples if s.step <= n]
    # (A loaded machine may lose a few samples on the way: each one received is compared
    # at its own stamp.)
    assert len(samples) >= 10 and samples[-1].step >= 0.5 * n
    # Every sample sits on the publishing grid ceil(k · physics_rate / publish_rate).
    ratio = physics_rate / publish_rate
    for s in samples:
        k = math.floor(s.step / ratio + 1e-9)
        assert s.step == math.ceil(k * ratio - 1e-9), s.step
    assert [s.step for s in samples] == sorted({s.step for s in samples})
    err = deviation(samples, ref)
    print(f"passive motion: max deviation {err:.2e} over {len(samples)} samples")
    assert err < TOL
    assert all(s.effort == (0.0, 0.0) for s in samples)
    assert all(s.names == ("joint1", "joint2") for s in samples)
    # The reference really moves: this is not a trivially satisfied comparison.
    assert np.max(np.abs(ref[:, :2] - ref[0, :2])) > 0.5


def test_constant_torque_matches_closed_form_and_pinocchio(ros_context, executor):
    tau = (2.0, -1.0)
    h = Harness(ros_context, executor, autostart=False, real_time_factor=QUICK, command_timeout=0.0,
                initial_positions=list(X0[:2]), initial_velocities=list(X0[2:]),
                joint_names=["shoulder", "elbow"], **ARM)
    assert h.send_and_wait(tau) == 0  # taken before the physics thread starts: in force from step 0
    n = 2000
    ref = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1e-3, n, torque=tau)
    ref_pin = rk4_reference(pinocchio_accel(*ARM_ARGS), X0, 1e-3, n, torque=tau)
    assert np.max(np.abs(ref - ref_pin)) < 1e-10  # the two references agree
    passive = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1e-3, n)
    assert np.max(np.abs(ref - passive)) > 0.1  # and the torque matters
    h.sim.start()
    h.until_step(n)
    samples = [s for s in h.samples if s.step <= n]
    err = max(deviation(samples, ref), deviation(samples, ref_pin))
    print(f"constant torque: max deviation {err:.2e} over {len(samples)} samples")
    assert err < TOL
    assert all(s.effort == tau for s in samples)
    assert all(s.names == ("shoulder", "elbow") for s in samples)


@pytest.mark.parametrize("physics_rate, publish_rate", [(1000.0, 100.0), (3000.0, 300.0), (1000.0, 300.0)])
def test_stamps_differ_by_exactly_the_simulated_time(ros_context, executor, physics_rate, publish_rate):
    h = Harness(ros_context, executor, real_time_factor=QUICK, physics_rate=physics_rate, publish_rate=publish_rate)
    h.until_step(int(physics_rate))
    for a, b in zip(h.samples, h.samples[1:]):
        # stamp difference == simulated time between the two samples, in integer ns
        assert b.ns - a.ns == round(b.step * 1e9 / physics_rate) - round(a.step * 1e9 / physics_rate)
        assert b.step > a.step
    # Consecutive samples (none lost in between) are 1/publish_rate apart to within a step.
    gaps = {b.step - a.step for a, b in zip(h.samples, h.samples[1:])}
    ratio = physics_rate / publish_rate
    assert min(gaps) in (math.floor(ratio), math.ceil(ratio))


@pytest.mark.parametrize("command, limits, applied", [
    ((150.0, -300.0), [5.0, 3.0], (5.0, -3.0)),
    ((-7.5, 0.25), [5.0, 3.0], (-5.0, 0.25)),
    ((30.0, -1e6), [float("inf"), 2.0], (30.0, -2.0)),
])
def test_commands_are_clamped_to_effort_limits(ros_context, executor, command, limits, applied):
    h = Harness(ros_context, executor, autostart=False, real_time_factor=QUICK, command_timeout=0.0,
                effort_limits=limits, initial_positions=list(X0[:2]), initial_velocities=list(X0[2:]), **ARM)
    h.send_and_wait(command)
    n = 1000
    ref = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1e-3, n, torque=applied)
    h.sim.start()
    h.until_step(n)
    samples = [s for s in h.samples if s.step <= n]
    assert all(s.effort == applied for s in samples)
    assert deviation(samples, ref) < TOL


def test_command_timeout_zeroes_the_torque_after_that_much_simulated_time(ros_context, executor):
    tau, timeout = (3.0, 1.0), 0.25
    h = Harness(ros_context, executor, autostart=False, real_time_factor=QUICK, command_timeout=timeout,
                initial_positions=list(X0[:2]), initial_velocities=list(X0[2:]), **ARM)
    h.send_and_wait(tau)
    n, cut = 800, round(timeout * 1000)
    ref = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1e-3, n, torque=lambda k: tau if k < cut else (0.0, 0.0))
    h.sim.start()
    h.until_step(n)
    samples = [s for s in h.samples if s.step <= n]
    assert deviation(samples, ref) < TOL
    # effort = the torque applied in the step that ended at the sample: τ up to and
    # including the sample at t = timeout, 0 after it.
    assert any(s.step <= cut for s in samples) and any(s.step > cut for s in samples)
    for s in samples:
        assert s.effort == (tau if s.step <= cut else (0.0, 0.0)), (s.step, s.effort)
    # A new valid command brings the torque back.
    step = h.send_and_wait((0.5, 0.5))
    h.until_step(step + 500)
    assert any(s.effort == (0.5, 0.5) for s in h.after(step))


def test_timeout_disabled_keeps_the_command(ros_context, executor):
    h = Harness(ros_context, executor, real_time_factor=FAST, command_timeout=0.0)
    step = h.send_and_wait((0.1, 0.2))
    h.until_step(step + 5000)  # 5 s of simulated time without a new command
    assert all(s.effort == (0.1, 0.2) for s in h.after(step))


BAD_COMMANDS = [[float("nan"), 0.0], [0.0, float("inf")], [float("-inf"), 1.0], [1.0, 2.0, 3.0], [1.0], []]


def test_bad_commands_leave_the_last_valid_one_applied(ros_context, executor):
    good = (0.7, -0.3)
    h = Harness(ros_context, executor, real_time_factor=FAST, command_timeout=0.0, **ARM)
    rosout = []
    from rcl_interfaces.msg import Log
    h.node.create_subscription(Log, "/rosout", rosout.append, QoSProfile(depth=100))
    start = h.send_and_wait(good)
    h.until_step(start + 10)
    before = len(h.commands_taken)
    for data in BAD_COMMANDS:
        h.send(data)
    h.spin_until(lambda: len(h.commands_taken) == before + len(BAD_COMMANDS), what="the bad commands to be taken")
    last_bad = h.commands_taken[-1]
    with h.sim.lock:
        assert h.sim.simulator.last_command == good
    # The node keeps publishing, still applying the last valid command.
    h.until_step(last_bad + 1000)
    assert all(s.effort == good for s in h.samples if s.step > start)
    assert all(math.isfinite(v) for s in h.samples for v in s.x)
    # ... and says what was wrong (the warning is throttled: at least the first one).
    h.spin_until(lambda: any("rejected effort command" in m.msg for m in rosout), what="the warning on /rosout")
    warning = next(m for m in rosout if "rejected effort command" in m.msg)
    assert warning.name == "simulator" and "finite" in warning.msg
    # A valid command is still taken afterwards.
    step = h.send_and_wait((-0.2, 0.1))
    h.until_step(step + 10)
    assert h.after(step)[0].effort == (-0.2, 0.1)


def test_bad_commands_do_not_refresh_the_timeout(ros_context, executor):
    h = Harness(ros_context, executor, autostart=False, real_time_factor=QUICK, command_timeout=0.1)
    h.send_and_wait((1.0, 1.0))
    for data in BAD_COMMANDS:
        h.send(data)
    h.spin_until(lambda: len(h.commands_taken) == 1 + len(BAD_COMMANDS))
    h.sim.start()
    h.until_step(300)
    assert any(0 < s.step <= 100 for s in h.samples) and any(s.step > 100 for s in h.samples)
    for s in h.samples:
        if s.step > 0:
            assert s.effort == ((1.0, 1.0) if s.step <= 100 else (0.0, 0.0)), s.step


def test_wait_for_command_holds_exactly_still_then_releases(ros_context, executor):
    q0, v0 = (0.3, -0.5), (1.0, 0.5)
    h = Harness(ros_context, executor, real_time_factor=QUICK, wait_for_command=True, command_timeout=0.0,
                initial_positions=list(q0), initial_velocities=list(v0), **ARM)
    # 3 s of simulated time with gravity and no command (and a few samples of it)
    h.spin_until(lambda: len(h.samples) >= 5 and h.samples[-1].step >= 3000, what="held samples")
    held = list(h.samples)
    for s in held:
        assert s.x == (*q0, 0.0, 0.0) and s.effort == (0.0, 0.0)
    tau = (0.5, -0.2)
    release = h.send_and_wait(tau)
    h.until_step(release + 1000)
    ref = rk4_reference(closed_form_accel(*ARM_ARGS), (*q0, 0.0, 0.0), 1e-3, 1000, torque=tau)
    after = [s for s in h.after(release) if s.step <= release + 1000]
    assert all(s.effort == tau for s in after)
    assert deviation(after, ref, offset=release) < TOL
    assert abs(after[-1].x[0] - q0[0]) > 0.1  # it does move once released


def test_reset_restores_the_initial_state_and_clears_commands(ros_context, executor):
    h = Harness(ros_context, executor, real_time_factor=QUICK, command_timeout=0.0,
                initial_positions=list(X0[:2]), initial_velocities=list(X0[2:]), **ARM)
    h.send_and_wait((5.0, 5.0))
    h.until_step(h.commands_taken[-1] + 700)
    response = h.call(h.reset_cli, Trigger.Request())
    assert response.success and response.message
    reset_step = h.resets_done[-1]
    h.until_step(reset_step + 1000)
    ref = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1e-3, 1000)  # from the initial state, zero torque
    after = [s for s in h.after(reset_step) if s.step <= reset_step + 1000]
    assert deviation(after, ref, offset=reset_step) < TOL
    assert all(s.effort == (0.0, 0.0) for s in after)
    # Simulated time (and so every stamp) keeps running through a reset.
    assert all(b.ns > a.ns for a, b in zip(h.samples, h.samples[1:]))


def test_reset_with_wait_for_command_holds_again(ros_context, executor):
    h = Harness(ros_context, executor, real_time_factor=FAST, wait_for_command=True, command_timeout=0.0,
                initial_positions=[0.1, 0.2], **ARM)
    h.send_and_wait((0.0, 0.0))
    h.until_step(h.commands_taken[-1] + 500)
    assert h.samples[-1].x[:2] != (0.1, 0.2)  # released: it fell
    h.call(h.reset_cli, Trigger.Request())
    step = h.resets_done[-1]
    h.until_step(step + 2000)
    assert all(s.x == (0.1, 0.2, 0.0, 0.0) for s in h.after(step))


def test_pause_stops_integration_and_resume_continues_seamlessly(ros_context, executor):
    # Paced at 20x, not fast mode: in fast mode the step the pause lands on depends on
    # the machine's load (up to tens of thousands of steps), and this chaotic motion
    # compared over that long exceeds 1e-9 by rounding alone.
    h = Harness(ros_context, executor, real_time_factor=QUICK, command_timeout=0.0,
                initial_positions=list(X0[:2]), initial_velocities=list(X0[2:]), **ARM)
    h.until_step(300)
    paused_at = h.pause(True)
    seen = len(h.samples)
    h.spin_for(0.3)  # running, this would be 6 simulated seconds
    assert h.steps() == paused_at
    assert all(s.step <= paused_at for s in h.samples[seen:])
    h.pause(False)
    h.until_step(paused_at + 1000)
    assert any(s.step > paused_at for s in h.samples)
    # The motion is unaffected by the pause: one reference across it, no gap in time.
    n = h.samples[-1].step
    ref = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1e-3, n)
    assert deviation(h.samples, ref) < TOL
    steps = [s.step for s in h.samples]
    assert steps == sorted(set(steps))


def test_pause_in_real_time_mode_does_not_catch_up_afterwards(ros_context, executor):
    rtf = 2.0
    h = Harness(ros_context, executor, real_time_factor=rtf)
    h.until_step(200)
    paused_at = h.pause(True)
    h.spin_for(0.5)
    assert h.steps() == paused_at
    resumed_wall = time.monotonic()
    h.pause(False)
    h.spin_until(lambda: h.samples[-1].wall - resumed_wall > 0.5, what="samples after resuming")
    s = h.samples[-1]
    sim_since = (s.step - paused_at) / 1000.0
    wall_since = s.wall - resumed_wall
    # Simulated time since the resume ~ rtf × wall time since it (no 0.25 s catch-up burst).
    assert abs(sim_since - rtf * wall_since) < 0.1, (sim_since, wall_since)


# ------------------------------------------------------------------------- parameters


def graph_has_node(h_node, name):
    return name in h_node.get_node_names()


@pytest.mark.parametrize("name, value", [
    ("masses", [0.0, 1.0]),
    ("masses", [1.0]),
    ("masses", [1.0, float("nan")]),
    ("masses", None),  # None: no type, as `-p masses:=[]` or YAML `masses: []` arrive
    ("lengths", [-1.0, 1.0]),
    ("gravity", float("nan")),
    ("gravity", 5000.0),
    ("gravity", "strong"),
    ("gravity", None),
    ("physics_rate", 0.0),
    ("publish_rate", 2000.0),
    ("publish_rate", 0.0),
    ("integrator", "euler"),
    ("integrator", None),
    ("initial_positions", [float("inf"), 0.0]),
    ("initial_velocities", [0.0]),
    ("damping", [-0.1, 0.0]),
    ("effort_limits", [0.0, 1.0]),
    ("command_timeout", -1.0),
    ("real_time_factor", -1.0),
    ("joint_names", ["a", "a"]),
    ("joint_names", ["a", ""]),
    ("joint_names", None),
    ("wait_for_command", "yes"),
])
def test_invalid_parameters_are_refused_at_startup(ros_context, name, value):
    watcher = Node("watcher", context=ros_context)
    try:
        with pytest.raises(ConfigurationError, match=f"^parameter '{name}' ") as excinfo:
            SimulatorNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])
        assert "\n" not in str(excinfo.value)
        # The refused node does not linger half-started in the ROS graph (with its
        # parameter services): a valid node built after it is seen, it is not.
        ok = SimulatorNode(node_name="valid_sim", context=ros_context, autostart=False)
        try:
            wait_until(lambda: graph_has_node(watcher, "valid_sim"), 5.0, "the valid node in the graph")
            assert not graph_has_node(watcher, "simulator"), watcher.get_node_names()
        finally:
            ok.destroy_node()
    finally:
        watcher.destroy_node()


RANGES = {s.name: s.range for s in SIM_SPECS}


def out_of_range(name, got):
    """The refusal of a value outside a parameter's declared range (bounds from SPECS)."""
    lo, hi = RANGES[name]
    return f"parameter '{name}' must be finite and between {lo:.15g} and {hi:.15g} (got {got})"


# Expected refusals: a sentence of the binding's own (type, range, unset, fixed after
# start-up), compared whole; one ending in "..." comes from the node's build_config and
# is compared by its beginning (its wording belongs to simulator_node).
STARTUP_REFUSALS = [
    ("masses", None, "parameter 'masses' must have exactly 2 values (got 0: [])"),
    ("masses", [], "parameter 'masses' must have exactly 2 values (got 0: [])"),
    ("masses", ["a", "b"], "parameter 'masses' must be a list of doubles (got the string list ['a', 'b'])"),
    ("masses", 1.0, "parameter 'masses' must be a list of doubles (got the double 1)"),
    ("gravity", None, "parameter 'gravity' must be a double (got an empty list)"),
    ("gravity", "strong", "parameter 'gravity' must be a double (got the string 'strong')"),
    ("gravity", True, "parameter 'gravity' must be a double (got the bool true)"),
    ("gravity", float("nan"), "parameter 'gravity' must be finite and between -1000 and 1000 (got nan)"),
    ("gravity", 5000.0, "parameter 'gravity' must be finite and between -1000 and 1000 (got 5000)"),
    ("gravity", -5000, "parameter 'gravity' must be finite and between -1000 and 1000 (got -5000)"),
    ("integrator", None, "parameter 'integrator' must be a string (got an empty list)"),
    ("integrator", 4, "parameter 'integrator' must be a string (got the integer 4)"),
    ("integrator", "euler", "parameter 'integrator' ..."),
    ("joint_names", None, "parameter 'joint_names' must be 2 distinct non-empty names (got [])"),
    ("joint_names", [1, 2], "parameter 'joint_names' must be a list of strings (got the integer list [1, 2])"),
    ("physics_rate", 0.0, out_of_range("physics_rate", "0")),
    ("physics_rate", float("inf"), out_of_range("physics_rate", "inf")),
    ("real_time_factor", float("-inf"), out_of_range("real_time_factor", "-inf")),
    ("command_timeout", -1, out_of_range("command_timeout", "-1")),
    ("wait_for_command", "yes", "parameter 'wait_for_command' must be a bool (true or false) (got the string 'yes')"),
    ("publish_clock", 1, "parameter 'publish_clock' must be a bool (true or false) (got the integer 1)"),
    ("initial_positions", None, "parameter 'initial_positions' must have exactly 2 values (got 0: [])"),
    ("initial_positions", [True, False],
     "parameter 'initial_positions' must be a list of doubles (got the bool list [true, false])"),
    ("publish_rate", 2000.0, "parameter 'publish_rate' ..."),
]


def assert_sentence(reason, expected):
    if expected.endswith("..."):
        assert reason.startswith(expected[:-3]) and len(reason) > len(expected) - 3, reason
    else:
        assert reason == expected
    assert "\n" not in reason and "Traceback" not in reason


@pytest.mark.parametrize("name, value, expected", STARTUP_REFUSALS)
def test_start_up_refusals_are_one_clear_sentence(ros_context, name, value, expected):
    with pytest.raises(ConfigurationError) as excinfo:
        SimulatorNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)], autostart=False)
    assert_sentence(str(excinfo.value), expected)


@pytest.mark.parametrize("name, kind", [("masses", "must have exactly 2 values (got 0: [])"),
                                        ("gravity", "must be a double (got an empty list)"),
                                        ("integrator", "must be a string (got an empty list)"),
                                        ("joint_names", "must be 2 distinct non-empty names (got [])")])
def test_empty_list_on_the_command_line_is_refused_with_a_sentence(name, kind):
    """`-p name:=[]` through rcl's own argument parsing (it arrives with no type)."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["--ros-args", "-p", f"{name}:=[]"])
    try:
        with pytest.raises(ConfigurationError) as excinfo:
            SimulatorNode(context=ctx, autostart=False)
        assert str(excinfo.value) == f"parameter '{name}' {kind}"
    finally:
        rclpy.shutdown(context=ctx)


def test_yaml_and_command_line_values_of_every_type(ros_context, tmp_path):
    """A parameters file and -p overrides reach the node with their declared types (double,
    double[], string, string[], bool), integer literals as doubles, -p over the file."""
    yaml = tmp_path / "params.yaml"
    yaml.write_text(
        "/**:\n  ros__parameters:\n    masses: [1, 2]\n    gravity: 10\n    joint_names: [a, b]\n"
        "simulator:\n  ros__parameters:\n    integrator: symplectic_euler\n    physics_rate: 2000\n"
        "    publish_rate: 50.0\n    wait_for_command: true\n    initial_positions: [0.5, -0.25]\n"
        "    damping: [0.1, 0.2]\n")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["--ros-args", "--params-file", str(yaml), "-p", "lengths:=[2, 1]",
                                  "-p", "gravity:=3", "-p", "publish_clock:=true", "-p", "command_timeout:=2",
                                  "-p", "joint_names:=[shoulder, elbow]"])
    try:
        sim = SimulatorNode(context=ctx, autostart=False)
        T = Parameter.Type
        want = {"masses": (T.DOUBLE_ARRAY, [1.0, 2.0]), "lengths": (T.DOUBLE_ARRAY, [2.0, 1.0]),
                "gravity": (T.DOUBLE, 3.0), "joint_names": (T.STRING_ARRAY, ["shoulder", "elbow"]),
                "integrator": (T.STRING, "symplectic_euler"), "physics_rate": (T.DOUBLE, 2000.0),
                "publish_rate": (T.DOUBLE, 50.0), "wait_for_command": (T.BOOL, True),
                "publish_clock": (T.BOOL, True), "command_timeout": (T.DOUBLE, 2.0),
                "initial_positions": (T.DOUBLE_ARRAY, [0.5, -0.25]), "damping": (T.DOUBLE_ARRAY, [0.1, 0.2])}
        for name, (type_, value) in want.items():
            p = sim.get_parameter(name)
            assert p.type_ == type_, name
            assert (list(p.value) if isinstance(value, list) else p.value) == value, name
            assert sim.describe_parameter(name).type == type_.value, name
        c = sim.simulator.config
        assert (c.params.m2, c.params.l1, c.params.g, c.physics_rate, c.integrator, c.damping) == \
            (2.0, 2.0, 3.0, 2000.0, "symplectic_euler", (0.1, 0.2))
        sim.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_integer_literals_are_accepted_for_doubles_at_startup(ros_context, executor):
    h = Harness(ros_context, executor, autostart=False, real_time_factor=20, command_timeout=0,
                gravity=10, masses=[1, 2], lengths=[1, 1], physics_rate=500, publish_rate=50,
                initial_positions=[0, 1], damping=[0, 0])
    for name, value in [("gravity", 10.0), ("masses", [1.0, 2.0]), ("physics_rate", 500.0),
                        ("real_time_factor", 20.0), ("command_timeout", 0.0), ("initial_positions", [0.0, 1.0])]:
        p = h.sim.get_parameter(name)
        assert p.type_ in (Parameter.Type.DOUBLE, Parameter.Type.DOUBLE_ARRAY), name
        assert list(np.atleast_1d(p.value)) == list(np.atleast_1d(value)), name
    p = h.sim.simulator.config.params
    assert (p.m1, p.m2, p.l1, p.l2, p.g) == (1.0, 2.0, 1.0, 1.0, 10.0)
    # ... and the node runs with them: 1 s at 500 Hz, g = 10.
    ref = rk4_reference(closed_form_accel(1.0, 2.0, 1.0, 1.0, 10.0), (0.0, 1.0, 0.0, 0.0), 1.0 / 500, 500)
    h.sim.start()
    h.until_step(500)
    assert deviation([s for s in h.samples if s.step <= 500], ref) < TOL


T = Parameter.Type
FIXED = "is fixed after start-up; restart the node with -p {0}:=<value>"


@pytest.mark.parametrize("param, expected", [
    (Parameter("masses", value=[0.0, 1.0]), "parameter 'masses' ..."),
    (Parameter("masses", value=[0, 1]), "parameter 'masses' ..."),  # integer array: coerced, then refused as <= 0
    (Parameter("masses", value="abc"), "parameter 'masses' must be a list of doubles (got the string 'abc')"),
    # `ros2 param set masses "[]"` sends an empty bool[]: taken as an empty list of doubles
    (Parameter("masses", T.BOOL_ARRAY, []), "parameter 'masses' must have exactly 2 values (got 0: [])"),
    (Parameter("masses"), "parameter 'masses' cannot be unset or deleted"),  # NOT_SET: `ros2 param delete`
    (Parameter("lengths", value=[1.0, 2.0, 3.0]), "parameter 'lengths' ..."),
    (Parameter("gravity", value=float("inf")),
     "parameter 'gravity' must be finite and between -1000 and 1000 (got inf)"),
    (Parameter("gravity", value=float("nan")),
     "parameter 'gravity' must be finite and between -1000 and 1000 (got nan)"),
    (Parameter("gravity", value=5000), "parameter 'gravity' must be finite and between -1000 and 1000 (got 5000)"),
    (Parameter("gravity", value="strong"), "parameter 'gravity' must be a double (got the string 'strong')"),
    (Parameter("gravity", value=[9.81]), "parameter 'gravity' must be a double (got the double list [9.81])"),
    (Parameter("gravity"), "parameter 'gravity' cannot be unset or deleted"),
    (Parameter("publish_rate", value=5000.0), "parameter 'publish_rate' ..."),
    (Parameter("publish_rate", value=0.0), out_of_range("publish_rate", "0")),
    (Parameter("integrator", value="euler"), "parameter 'integrator' ..."),
    (Parameter("integrator", value=[]), "parameter 'integrator' must be a string (got an empty list)"),
    (Parameter("damping", value=[-1.0, 0.0]), "parameter 'damping' ..."),
    (Parameter("effort_limits", value=[1.0, -1.0]), "parameter 'effort_limits' ..."),
    (Parameter("command_timeout", value=float("nan")), out_of_range("command_timeout", "nan")),
    (Parameter("command_timeout", value=-1), out_of_range("command_timeout", "-1")),
    (Parameter("real_time_factor", value=-2.0), out_of_range("real_time_factor", "-2")),
    (Parameter("joint_names", value=["j", "j"]), "parameter 'joint_names' must be 2 distinct non-empty names ..."),
    (Parameter("joint_names", value=[1, 2]),
     "parameter 'joint_names' must be a list of strings (got the integer list [1, 2])"),
    (Parameter("initial_positions", value=[float("nan"), 0.0]), "parameter 'initial_positions' ..."),
    # fixed after start-up, whatever the value
    (Parameter("physics_rate", value=500.0), "parameter 'physics_rate' " + FIXED.format("physics_rate")),
    (Parameter("physics_rate", value="fast"), "parameter 'physics_rate' " + FIXED.format("physics_rate")),
    (Parameter("physics_rate"), "parameter 'physics_rate' cannot be unset or deleted"),
    (Parameter("wait_for_command", value=True), "parameter 'wait_for_command' " + FIXED.format("wait_for_command")),
    (Parameter("publish_clock", value=True), "parameter 'publish_clock' " + FIXED.format("publish_clock")),
])
def test_invalid_parameters_are_refused_at_run_time(ros_context, executor, param, expected):
    h = Harness(ros_context, executor, real_time_factor=FAST)
    names = ("masses", "gravity", param.name)
    before = {n: h.sim.get_parameter(n) for n in names}
    described = {n: h.sim.describe_parameter(n).type for n in names}
    config = h.sim.simulator.config

    def unchanged():
        for n, p in before.items():
            now = h.sim.get_parameter(n)
            assert now.type_ == p.type_, n
            assert np.array_equal(np.atleast_1d(now.value), np.atleast_1d(p.value)), n
            assert h.sim.describe_parameter(n).type == described[n], n  # `ros2 param describe` too
        assert h.sim.simulator.config == config

    (result,) = h.set_params(param)  # through the parameter service, as `ros2 param set` does
    assert not result.successful
    assert_sentence(result.reason, expected)
    unchanged()
    # Also when called in-process, alone and atomically with a valid change.
    (result,) = h.sim.set_parameters([param])
    assert not result.successful
    assert_sentence(result.reason, expected)
    result = h.sim.set_parameters_atomically([Parameter("gravity", value=1.5), param])
    assert not result.successful
    assert_sentence(result.reason, expected)
    unchanged()


def test_fixed_parameters_say_how_to_change_them(ros_context, executor):
    h = Harness(ros_context, executor, real_time_factor=FAST)
    (result,) = h.set_params(Parameter("physics_rate", value=2000.0))
    assert not result.successful
    assert result.reason == ("parameter 'physics_rate' is fixed after start-up; "
                             "restart the node with -p physics_rate:=<value>")
    assert h.sim.get_parameter("physics_rate").value == 1000.0
    # Setting a fixed parameter to the value it has is a no-op, not an error (so
    # `ros2 param load` of the start-up file works); 1000 is the integer literal.
    results = h.set_params(Parameter("physics_rate", value=1000), Parameter("wait_for_command", value=False),
                           Parameter("publish_clock", value=False))
    assert all(r.successful for r in results), [r.reason for r in results]
    assert h.sim.get_parameter("physics_rate").type_ == Parameter.Type.DOUBLE


def test_run_time_changes_of_every_type_are_accepted(ros_context, executor):
    """double, double[], string, string[] and bool (a fixed one, to the value it has)
    through the parameter service; each keeps its type."""
    h = Harness(ros_context, executor, real_time_factor=FAST)
    results = h.set_params(Parameter("gravity", value=2.5), Parameter("masses", value=[2.0, 3.0]),
                           Parameter("integrator", value="symplectic_euler"),
                           Parameter("joint_names", value=["a", "b"]), Parameter("wait_for_command", value=False))
    assert all(r.successful for r in results), [r.reason for r in results]
    for name, type_ in [("gravity", T.DOUBLE), ("masses", T.DOUBLE_ARRAY), ("integrator", T.STRING),
                        ("joint_names", T.STRING_ARRAY), ("wait_for_command", T.BOOL)]:
        assert h.sim.get_parameter(name).type_ == type_, name
        assert h.sim.describe_parameter(name).type == type_.value, name
    c = h.sim.simulator.config
    assert (c.params.g, c.params.m1, c.params.m2, c.integrator) == (2.5, 2.0, 3.0, "symplectic_euler")


def test_descriptors_for_ros2_param_describe(ros_context, executor):
    """What `ros2 param describe` and `ros2 param get` show, through the node's services."""
    h = Harness(ros_context, executor, real_time_factor=FAST)
    names = ["gravity", "physics_rate", "masses", "integrator", "joint_names", "publish_clock", "command_timeout"]
    h.set_params(Parameter("gravity", value="strong"))  # refused: must not change the type shown

    def ask(call):
        assert h.params.wait_for_services(timeout_sec=10.0)
        future = call()
        h.spin_until(future.done, what="a parameter service")
        return future.result()

    d = {n: x for n, x in zip(names, ask(lambda: h.params.describe_parameters(names)).descriptors)}
    types = ask(lambda: h.params.get_parameter_types(names)).types
    assert [T(t) for t in types] == [T.DOUBLE, T.DOUBLE, T.DOUBLE_ARRAY, T.STRING, T.STRING_ARRAY,
                                     T.BOOL, T.DOUBLE]
    assert [T(d[n].type) for n in names] == [T(t) for t in types]
    g = d["gravity"]
    assert g.description.startswith("gravity (m/s^2)")
    assert [(r.from_value, r.to_value) for r in g.floating_point_range] == [(-1000.0, 1000.0)]
    assert g.additional_constraints == "must be a double (integers accepted), finite and between -1000 and 1000"
    lo, hi = RANGES["physics_rate"]
    assert [(r.from_value, r.to_value) for r in d["physics_rate"].floating_point_range] == [(lo, hi)]
    for n in ("physics_rate", "publish_clock"):
        assert d[n].additional_constraints.endswith("; fixed after start-up"), n
    assert d["publish_clock"].additional_constraints == "must be a bool (true or false); fixed after start-up"
    assert d["masses"].additional_constraints == "must be a list of doubles (integers accepted)"
    assert d["joint_names"].additional_constraints == "must be a list of strings"
    values = ask(lambda: h.params.get_parameters(names)).values
    assert values[0].double_value == 9.81 and list(values[2].double_array_value) == [1.0, 1.0]


def test_integer_literals_are_accepted_at_run_time(ros_context, executor):
    h = Harness(ros_context, executor, real_time_factor=FAST)
    results = h.set_params(Parameter("gravity", value=3), Parameter("masses", value=[2, 3]),
                           Parameter("command_timeout", value=1))
    assert all(r.successful for r in results), [r.reason for r in results]
    assert h.sim.get_parameter("gravity").type_ == Parameter.Type.DOUBLE
    assert h.sim.get_parameter("gravity").value == 3.0
    assert list(h.sim.get_parameter("masses").value) == [2.0, 3.0]
    c = h.sim.simulator.config
    assert (c.params.g, c.params.m1, c.params.m2, c.command_timeout) == (3.0, 2.0, 3.0, 1.0)


def test_run_time_changes_of_gravity_damping_and_limits_take_effect(ros_context, executor):
    tau = (1.0, -1.0)
    h = Harness(ros_context, executor, autostart=False, real_time_factor=QUICK, command_timeout=0.0,
                initial_positions=list(X0[:2]), initial_velocities=list(X0[2:]), **ARM)
    h.send_and_wait(tau)
    h.sim.start()
    h.until_step(400)
    change = h.pause(True)
    results = h.set_params(Parameter("gravity", value=3), Parameter("damping", value=[0.4, 0.2]),
                           Parameter("effort_limits", value=[0.5, 0.25]))
    assert all(r.successful for r in results), [r.reason for r in results]
    assert h.steps() == change
    h.pause(False)
    n = change + 800
    h.until_step(n)
    phase1 = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1e-3, change, torque=tau)
    phase2 = rk4_reference(closed_form_accel(1.0, 2.0, 0.8, 0.6, 3.0), phase1[-1], 1e-3, n - change,
                 torque=(0.5, -0.25), damping=(0.4, 0.2))
    ref = np.vstack([phase1, phase2[1:]])
    unchanged = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1e-3, n, torque=tau)
    assert np.max(np.abs(ref[-1] - unchanged[-1])) > 0.05  # the change matters
    samples = [s for s in h.samples if s.step <= n]
    assert deviation(samples, ref) < TOL
    for s in samples:
        assert s.effort == (tau if s.step <= change else (0.5, -0.25)), s.step


@pytest.mark.parametrize("rtf", [FAST, QUICK])
def test_run_time_change_of_publish_rate(ros_context, executor, rtf):
    h = Harness(ros_context, executor, real_time_factor=rtf, publish_rate=30.0)
    h.until_step(100)
    change = h.pause(True)
    (result,) = h.set_params(Parameter("publish_rate", value=20.0))
    assert result.successful, result.reason
    h.pause(False)
    h.until_step(change + 1000)
    after = h.after(change)
    assert after and all(s.step % 50 == 0 for s in after)  # the new 20 Hz grid
    assert any(s.step % 50 != 0 for s in h.samples if s.step <= change)  # (not the old 30 Hz one)


def test_run_time_change_from_fast_to_real_time(ros_context, executor):
    h = Harness(ros_context, executor, real_time_factor=FAST)
    h.until_step(2000)
    (result,) = h.set_params(Parameter("real_time_factor", value=1.0))
    assert result.successful, result.reason
    # (Measured on the simulator's step count: the test's queue still holds fast-mode
    # samples for a while.)
    wall0, steps0 = time.monotonic(), h.steps()
    h.spin_for(0.6)
    ratio = (h.steps() - steps0) / 1000.0 / (time.monotonic() - wall0)
    assert 0.7 < ratio < 1.3, ratio


# ------------------------------------------------------------------------ time modes


def test_clock_in_fast_mode_advances_with_the_stamps(ros_context, executor):
    h = Harness(ros_context, executor, real_time_factor=FAST, publish_clock=True)
    assert h.sim.start_time_ns == 0
    h.node.create_subscription(
        Clock, "/clock", lambda m: h.clock.append(m.clock.sec * 1_000_000_000 + m.clock.nanosec),
        QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
    user = Node("sim_time_user", context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=True)])
    executor.add_node(user)
    wall0 = time.monotonic()
    h.spin_until(lambda: len(h.clock) > 20 and h.clock[-1] > 2_000_000_000 and h.samples
                 and user.get_clock().now().nanoseconds > 1_000_000_000, what="/clock to pass 2 s")
    wall = time.monotonic() - wall0
    ratio = h.clock[-1] * 1e-9 / wall
    print(f"fast mode with /clock: {h.clock[-1] * 1e-9:.2f} s simulated in {wall:.3f} s wall (x{ratio:.0f})")
    assert ratio > 5
    assert all(b > a for a, b in zip(h.clock, h.clock[1:]))
    assert all(c % 10_000_000 == 0 for c in h.clock)  # on the publishing grid, like the stamps
    # Pause: the last sample published is then the last /clock too, and both say the same
    # simulated time (fast mode loses messages in between, but never the newest).
    paused_at = h.pause(True)
    t = paused_at * 1_000_000
    h.spin_until(lambda: h.clock[-1] == t and h.samples[-1].ns == t and user.get_clock().now().nanoseconds == t,
                 what=f"/clock, the stamps and a use_sim_time node all at {t} ns")
    assert t > 2_000_000_000


def test_fast_mode_runs_much_faster_than_real_time(ros_context, executor):
    h = Harness(ros_context, executor, real_time_factor=FAST)
    h.until_step(1)
    first = h.samples[0]
    h.spin_until(lambda: h.samples[-1].wall - first.wall > 0.5, what="half a second of samples")
    last = h.samples[-1]
    ratio = (last.ns - first.ns) * 1e-9 / (last.wall - first.wall)
    print(f"fast mode: simulated/wall = {ratio:.0f}")
    assert ratio > 2  # shown faster than real time; the speed itself is measured by `make bench`


@pytest.mark.slow
def test_real_time_mode_tracks_wall_time(ros_context, executor):
    h = Harness(ros_context, executor, real_time_factor=1.0)
    h.until_step(1)
    h.spin_until(lambda: h.samples[-1].wall - h.samples[0].wall > 3.0, timeout=15, what="3 s of samples")
    a, b = h.samples[0], h.samples[-1]
    ratio = (b.ns - a.ns) * 1e-9 / (b.wall - a.wall)
    print(f"real time: simulated/wall = {ratio:.4f} over {b.wall - a.wall:.2f} s, {len(h.samples)} samples")
    assert abs(ratio - 1.0) < 0.05  # loose: receive-time jitter on a loaded 2-core machine; `make bench` measures it
    # Every sample arrives (100 Hz is easy to keep up with), 10 ms of simulated time apart.
    assert {y.step - x.step for x, y in zip(h.samples, h.samples[1:])} == {10}
    # And stamps are wall-clock times: start time + simulated time tracks the system clock.
    assert abs(h.sim.start_time_ns + b.ns - time.time_ns()) < 0.2e9


@pytest.mark.slow
def test_real_time_mode_with_slow_publishing(ros_context, executor):
    """Samples 0.5 s of simulated time apart (publish_rate 2) at real_time_factor 4: the
    physics must still run every step, in real time, dropping nothing."""
    h = Harness(ros_context, executor, real_time_factor=4.0, publish_rate=2.0)
    h.until_step(1)
    h.spin_until(lambda: len(h.samples) >= 10, timeout=10, what="10 samples")
    a, b = h.samples[0], h.samples[-1]
    assert {y.step - x.step for x, y in zip(h.samples, h.samples[1:])} == {500}
    ratio = (b.ns - a.ns) * 1e-9 / (b.wall - a.wall)
    assert abs(ratio - 4.0) < 0.4, ratio


@pytest.mark.parametrize("rtf, physics_rate", [(FAST, 1000.0), (1.0, 1000.0), (1.0, 10000.0)])
def test_commands_take_effect_at_sample_boundaries(ros_context, executor, rtf, physics_rate):
    """A controller answering every JointState: each command must act from a sample
    boundary on (zero-order hold over a publish period), so every interval between two
    consecutive samples is reproduced by the reference with the torque the later sample
    reports. A command taking effect mid-interval breaks this by far more than 1e-9."""
    pub = {}

    def answer(s):
        k = s.step // round(physics_rate / 100)
        pub["h"].send((4.0 * math.sin(0.7 * k), 2.0 * math.cos(1.3 * k)))

    h = Harness(ros_context, executor, autostart=False, on_sample=answer, real_time_factor=rtf,
                physics_rate=physics_rate, command_timeout=0.0, initial_positions=[0.3, -0.5], **ARM)
    pub["h"] = h
    h.sim.start()
    per = round(physics_rate / 100)

    def intervals():  # pairs of consecutive samples (none lost in between)
        return [(a, b) for a, b in zip(h.samples, h.samples[1:]) if b.step - a.step == per]

    h.spin_until(lambda: h.samples and h.samples[-1].step >= 0.6 * physics_rate and len(intervals()) >= 20
                 and len({b.effort for a, b in intervals()}) > 10, timeout=60, what="a closed-loop run")
    # (60 s: a hang guard. Normally 2-5 s; in fast mode the test's own subscriber, sharing
    # the process and the GIL with the physics thread, once needed longer in a full CI run.)
    accel = closed_form_accel(*ARM_ARGS)
    checked, worst = 0, 0.0
    for a, b in intervals():
        x = rk4_reference(accel, a.x, 1.0 / physics_rate, per, torque=b.effort)[-1]
        worst = max(worst, float(np.max(np.abs(x - np.array(b.x)))))
        checked += 1
    assert worst < TOL, f"worst interval deviation {worst:.2e} over {checked} intervals"


def test_start_up_is_logged_in_one_line(ros_context, capfd):
    sim = SimulatorNode(context=ros_context, autostart=False, parameter_overrides=[
        Parameter("publish_rate", value=50.0), Parameter("wait_for_command", value=True)])
    try:
        captured = []

        def logged():  # (console output may lag a little)
            captured.append(capfd.readouterr().err)
            return "simulating 2R arm" in "".join(captured)

        wait_until(logged, 5.0, "the start-up log line")
        err = "".join(captured)
        line = next(ln for ln in err.splitlines() if "simulating 2R arm" in ln)
        assert "INFO" in line
        assert line.endswith("simulating 2R arm: rk4 at 1000 Hz, joint_states at 50 Hz, real time x1 "
                             "(wait_for_command=true, publish_clock=false)"), line
    finally:
        sim.destroy_node()


def test_publish_rate_below_one_hertz_is_refused():
    """A sample runs with the lock held: one per 1000 s would block commands for long."""
    from twor_sim.simulator_node import SPECS, build_config

    spec = next(p for p in SPECS if p.name == "publish_rate")
    assert spec.range[0] == 1.0
    values = {p.name: p.default for p in SPECS}
    assert build_config({**values, "publish_rate": 1.0}).timing.publish_rate == 1.0
    from twor_sim.validation import InvalidValue

    with pytest.raises(InvalidValue) as e:
        build_config({**values, "publish_rate": 0.5})
    assert e.value.as_parameter().startswith("parameter 'publish_rate' must be >= 1 ")


def test_a_failing_physics_thread_shuts_the_node_down(ros_context):
    """An unexpected error in the physics thread must not leave a node running without
    physics: it is logged (FATAL) and the node's context goes down."""
    sim = SimulatorNode(context=ros_context, autostart=False,
                        parameter_overrides=[Parameter("real_time_factor", value=QUICK)])
    try:
        calls = []

        def broken_step(n=1):
            calls.append(n)
            raise RuntimeError("injected failure")

        sim.simulator.step = broken_step
        assert not sim.failed
        sim.start()
        wait_until(lambda: not ros_context.ok(), 5.0, "the context to go down after the physics thread failed")
        assert sim.failed and calls
        wait_until(lambda: not any(t.name == "twor_sim_physics" for t in threading.enumerate()), 5.0,
                   "the physics thread to end")
    finally:
        sim.destroy_node()


def test_run_node_exits_with_status_1_when_the_physics_thread_fails():
    """node_runtime.run_node (the executables' main) on the default context: the failure ends
    the spin and the process's exit status is 1."""
    from twor_sim.node_runtime import run_node

    def make_node():
        node = SimulatorNode(autostart=False)

        def broken_step(n=1):
            raise RuntimeError("injected failure")

        node.simulator.step = broken_step
        node.start()
        return node

    t0 = time.monotonic()
    with pytest.raises(SystemExit) as excinfo:
        run_node(make_node, "simulator", args=[])
    assert excinfo.value.code == 1
    assert time.monotonic() - t0 < 5.0
    assert not rclpy.ok()


def test_changes_wake_the_physics_thread_at_once(ros_context, executor):
    """At real_time_factor 0.01 and 1 sample per simulated second the physics thread's
    next wake-up is 100 s away: a change of real_time_factor must act now, not then.
    While paused it sleeps until resumed (no polling)."""
    h = Harness(ros_context, executor, real_time_factor=0.01, publish_rate=1.0)
    ticks = []
    inner = h.sim._tick

    def counted():
        ticks.append(time.monotonic())
        return inner()

    h.sim._tick = counted
    t0 = time.monotonic()
    (result,) = h.set_params(Parameter("real_time_factor", value=QUICK))
    assert result.successful, result.reason
    h.until_step(2000, timeout=5.0)  # 2 s of simulated time: 0.1 s of wall time at x20
    assert time.monotonic() - t0 < 3.0
    paused_at = h.pause(True)
    n = len(ticks)
    h.spin_for(0.3)
    assert len(ticks) - n <= 1, "the physics thread polls while paused"
    assert h.steps() == paused_at
    t0 = time.monotonic()
    h.pause(False)
    h.until_step(paused_at + 1000, timeout=5.0)
    assert time.monotonic() - t0 < 3.0


def test_destroy_stops_the_physics_thread(ros_context):
    sim = SimulatorNode(context=ros_context, parameter_overrides=[Parameter("real_time_factor", value=FAST)])
    assert any(t.name == "twor_sim_physics" for t in threading.enumerate())
    t0 = time.monotonic()
    sim.destroy_node()
    assert time.monotonic() - t0 < 2.0
    assert not any(t.name == "twor_sim_physics" for t in threading.enumerate())


def test_destroy_is_prompt_even_inside_a_very_long_sample(ros_context):
    """physics_rate 1e6, publish_rate 1: one sample is a million steps (seconds of CPU) run
    with the lock held; destroying the node must not wait for it to end."""
    sim = SimulatorNode(context=ros_context, parameter_overrides=[
        Parameter("real_time_factor", value=FAST), Parameter("physics_rate", value=1e6),
        Parameter("publish_rate", value=1.0)])
    wait_until(sim.lock.locked, 10.0, "the physics thread inside its first sample",
               poll=lambda: time.sleep(0.001))
    assert sim.simulator.steps < 1_000_000  # (an int read without the lock)
    t0 = time.monotonic()
    sim.destroy_node()
    took = time.monotonic() - t0
    assert not any(t.name == "twor_sim_physics" for t in threading.enumerate())
    assert took < 1.0, f"destroy_node took {took:.2f} s"


@pytest.mark.slow
def test_a_stall_is_capped_dropped_and_reported(ros_context, executor):
    """Hold the simulator's lock for 1.5 s (a stalled process, as the physics thread sees
    it): afterwards it runs at most MAX_CATCH_UP of simulated time at once, warns, and
    goes on in real time instead of bursting through the backlog."""
    from rcl_interfaces.msg import Log

    from twor_sim.pacing import MAX_CATCH_UP

    h = Harness(ros_context, executor, real_time_factor=1.0)
    rosout = []
    h.node.create_subscription(Log, "/rosout", rosout.append, QoSProfile(depth=100))
    h.until_step(100)
    with h.sim.lock:
        stalled_at = h.sim.simulator.steps
        time.sleep(1.5)  # the stall itself (not a synchronisation)
    released = time.monotonic()
    h.spin_until(lambda: h.samples[-1].wall - released > 0.5, what="samples after the stall")
    h.spin_until(lambda: any("fell behind" in m.msg for m in rosout), what="the fell-behind warning")
    s = h.samples[-1]
    sim_since = (s.step - stalled_at) / 1000.0
    wall_since = s.wall - released
    # ≈ MAX_CATCH_UP right after the stall, then real time: not the full 1.5 s backlog.
    assert abs(sim_since - (MAX_CATCH_UP + wall_since)) < 0.1, (sim_since, wall_since)
    assert all(b.step > a.step for a, b in zip(h.samples, h.samples[1:]))


def test_run_time_initial_state_and_joint_names_apply_at_reset(ros_context, executor):
    h = Harness(ros_context, executor, real_time_factor=FAST, wait_for_command=True)
    h.until_step(100)
    results = h.set_params(Parameter("initial_positions", value=[1, -1]),
                           Parameter("joint_names", value=["a", "b"]))
    assert all(r.successful for r in results), [r.reason for r in results]
    step = h.steps()
    h.until_step(step + 100)
    assert all(s.x[:2] == (0.0, 0.0) for s in h.samples)  # the new initial state waits for a reset
    assert h.samples[-1].names == ("a", "b")  # the names change at once
    h.call(h.reset_cli, Trigger.Request())
    reset_step = h.resets_done[-1]
    h.until_step(reset_step + 100)
    assert all(s.x == (1.0, -1.0, 0.0, 0.0) for s in h.after(reset_step))
