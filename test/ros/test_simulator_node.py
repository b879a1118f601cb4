"""The ``simulator`` node in-process: its own rclpy context, a test node beside it, one
executor, and assertions on the messages it publishes.

Motion is checked sample by sample against an independent reference: a textbook RK4
written below over the closed-form dynamics of shared/design/dynamics.md (and, once,
over Pinocchio's ABA), evaluated at the simulated time each JointState's stamp says
(stamp − start stamp). Nothing here imports twor_sim's dynamics or integrators.

Synchronisation is always "spin until a condition, with a deadline" (conftest.spin_until).
Where a test must know *when* (in simulated steps) the node took a command or a reset, it
reads it off the samples, as any subscriber could: commands, resets and parameter changes
act at sample boundaries, so the step is the boundary before the first sample that shows
the change (its ``effort``, or its state), and the sample at that boundary is seen to be
still unchanged (:meth:`Harness.boundary_before`). With the simulator paused around
parameter changes, the change step is simply the pause step (the node's public
``time_ns``). Parameter machinery common to all nodes (types, ranges, fixed parameters,
integer literals, descriptors) is tested once in test_ros_params.py; here what is the
simulator's own: its specs, its configuration and its rules' sentences.
"""

from __future__ import annotations

import math
import threading
import time
from fractions import Fraction

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402

from conftest import spin_until, wait_until  # noqa: E402
from oracles import PinocchioArm, closed_form_accel, rk4_reference  # noqa: E402
from twor_sim.model.dynamics import ArmParams  # noqa: E402  (a value holder; the physics is the oracles')
from twor_sim.ros.binding import ConfigurationError  # noqa: E402
from twor_sim.ros.simulator_node import SPECS as SIM_SPECS  # noqa: E402
from twor_sim.ros.simulator_node import SimulatorNode  # noqa: E402
from twor_sim.sim.physics_thread import PhysicsThread  # noqa: E402
from twor_sim.sim.simulation import Simulator  # noqa: E402
from twor_sim.stamps import stamp_to_ns  # noqa: E402

pytestmark = pytest.mark.ros

TOL = 1e-9  # rad, rad/s: node vs reference, sample by sample
FAST = 0.0  # real_time_factor: as fast as possible
# real_time_factor for runs that need most samples: fast mode outruns the test's
# subscription (on a loaded machine it may see 1 sample in 100); paced at 20x it keeps up.
QUICK = 20.0
# /rosout as rcl publishes it (reliable, transient local): a subscription that matches
# late still gets the lines logged before.
ROSOUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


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


class Harness:
    """A SimulatorNode plus a test node in one context and executor."""

    def __init__(self, ros_context, executor, *, autostart=True, on_sample=None, physics=None, **params):
        self.executor = executor
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        self.sim = SimulatorNode(context=ros_context, parameter_overrides=overrides, autostart=autostart,
                                 physics=physics)
        executor.add_node(self.sim)
        self.rate = self.sim.get_parameter("physics_rate").value
        self.steps_per_sample = Fraction(self.rate) / Fraction(self.sim.get_parameter("publish_rate").value)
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
        self.spin_until(lambda: self.cmd_pub.get_subscription_count() > 0
                        and self.js_sub.get_publisher_count() > 0,
                        what="discovery of the simulator's topics")

    def _on_js(self, msg: JointState) -> None:
        ns = stamp_to_ns(msg.header.stamp) - self.sim.start_time_ns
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
        """The simulator's step count now, from its (public) simulated time."""
        return round(self.sim.time_ns * self.rate / 1e9)

    def grid_before(self, step: int) -> int:
        """The sample boundary before the sample at ``step``: samples are published after
        steps ceil(k · physics_rate / publish_rate), k = 0, 1, ..."""
        k = math.floor(Fraction(step) / self.steps_per_sample)
        return math.ceil((k - 1) * self.steps_per_sample)

    def first_sample(self, predicate, since: int = 0, timeout=10.0, what="a sample") -> Sample:
        """The first sample received (from index ``since`` on) for which ``predicate`` holds,
        waiting for it."""
        found, seen = [], [since]

        def scan():
            for i in range(seen[0], len(self.samples)):
                if predicate(self.samples[i]):
                    found.append(self.samples[i])
                    return True
            seen[0] = len(self.samples)
            return False

        self.spin_until(scan, timeout, what=what)
        return found[0]

    def boundary_before(self, sample: Sample, exact: bool = True) -> int:
        """The step at which a change first shown by ``sample`` took effect: the sample
        boundary before it. With ``exact`` the sample at that boundary must have been
        received (and not show the change), or be the start: otherwise the change could
        have come earlier. Without, the step of the sample received before (a lower bound:
        every sample received after it shows the change)."""
        i = self.samples.index(sample)
        before = self.samples[i - 1].step if i > 0 else 0
        if not exact:
            return before
        boundary = self.grid_before(sample.step)
        assert before == boundary, f"the sample at step {boundary}, before the change, was lost ({before})"
        return boundary

    def send(self, data) -> None:
        self.cmd_pub.publish(Float64MultiArray(data=[float(v) for v in data]))

    def send_and_wait(self, data, applied=None, start=False, exact=True) -> int:
        """Publish a command (and with ``start``, start the physics thread) and wait until
        the samples show it applied (``effort`` equal to ``applied``, by default the command
        itself); returns the step it took effect at (:meth:`boundary_before`)."""
        since = len(self.samples)
        self.send(data)
        if start:
            self.sim.start()
        want = tuple(float(v) for v in (data if applied is None else applied))
        sample = self.first_sample(lambda s: s.effort == want, since, what=f"a sample with effort {want}")
        return self.boundary_before(sample, exact)

    def reset_and_wait(self, predicate, exact=True) -> int:
        """Call ~/reset; returns the step it took effect at, read off the first sample after
        it for which ``predicate`` (what the reset shows) holds."""
        since = len(self.samples)
        response = self.call(self.reset_cli, Trigger.Request())
        assert response.success and response.message
        sample = self.first_sample(predicate, since, what="a sample after the reset")
        return self.boundary_before(sample, exact)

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


def switched(at: int, after, before=(0.0, 0.0)):
    """The torque of step k for a reference: ``before`` until step ``at``, then ``after``."""
    return lambda k: after if k >= at else before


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
    # Sent as the physics thread starts: in force from the sample boundary where it is taken.
    b = h.send_and_wait(tau, start=True)
    n = b + 2000
    ref = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1e-3, n, torque=switched(b, tau))
    ref_pin = rk4_reference(pinocchio_accel(*ARM_ARGS), X0, 1e-3, n, torque=switched(b, tau))
    assert np.max(np.abs(ref - ref_pin)) < 1e-10  # the two references agree
    passive = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1e-3, n)
    assert np.max(np.abs(ref - passive)) > 0.1  # and the torque matters
    h.until_step(n)
    samples = [s for s in h.samples if s.step <= n]
    err = max(deviation(samples, ref), deviation(samples, ref_pin))
    print(f"constant torque from step {b}: max deviation {err:.2e} over {len(samples)} samples")
    assert err < TOL
    assert all(s.effort == (tau if s.step > b else (0.0, 0.0)) for s in samples)
    assert all(s.names == ("shoulder", "elbow") for s in samples)


def test_a_command_taken_before_the_start_is_in_force_from_step_0(ros_context, executor):
    """Held (wait_for_command) until the first command, which the node logs when it takes
    it: taken before the physics thread starts, it acts from the very first step."""
    from rcl_interfaces.msg import Log

    tau, q0 = (2.0, -1.0), X0[:2]
    h = Harness(ros_context, executor, autostart=False, real_time_factor=QUICK, command_timeout=0.0,
                wait_for_command=True, initial_positions=list(q0), **ARM)
    rosout = []
    h.node.create_subscription(Log, "/rosout", rosout.append, ROSOUT_QOS)
    h.send(tau)
    h.spin_until(lambda: any("first effort command received" in m.msg for m in rosout),
                 what="the simulator to take the command (its log line)")
    h.sim.start()
    n = 1000
    h.until_step(n)
    ref = rk4_reference(closed_form_accel(*ARM_ARGS), (*q0, 0.0, 0.0), 1e-3, n, torque=tau)
    samples = [s for s in h.samples if 0 < s.step <= n]
    assert samples and all(s.effort == tau for s in samples)
    assert deviation(samples, ref) < TOL


@pytest.mark.parametrize("physics_rate, publish_rate", [(1000.0, 100.0), (3000.0, 300.0), (1000.0, 300.0)])
def test_stamps_differ_by_exactly_the_simulated_time(ros_context, executor, physics_rate, publish_rate):
    h = Harness(ros_context, executor, real_time_factor=QUICK, physics_rate=physics_rate,
                publish_rate=publish_rate)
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
    b = h.send_and_wait(command, applied=applied, start=True)
    n = b + 1000
    ref = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1e-3, n, torque=switched(b, applied))
    h.until_step(n)
    samples = [s for s in h.samples if s.step <= n]
    assert all(s.effort == (applied if s.step > b else (0.0, 0.0)) for s in samples)
    assert deviation(samples, ref) < TOL


def test_command_timeout_zeroes_the_torque_after_that_much_simulated_time(ros_context, executor):
    tau, timeout = (3.0, 1.0), 0.25
    h = Harness(ros_context, executor, autostart=False, real_time_factor=QUICK, command_timeout=timeout,
                initial_positions=list(X0[:2]), initial_velocities=list(X0[2:]), **ARM)
    b = h.send_and_wait(tau, start=True)
    cut = b + round(timeout * 1000)
    n = cut + 550
    ref = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1e-3, n,
                        torque=lambda k: tau if b <= k < cut else (0.0, 0.0))
    h.until_step(n)
    samples = [s for s in h.samples if s.step <= n]
    assert deviation(samples, ref) < TOL
    # effort = the torque applied in the step that ended at the sample: τ after the
    # boundary where it was taken, up to and including the sample `timeout` later, 0 after it.
    assert any(b < s.step <= cut for s in samples) and any(s.step > cut for s in samples)
    for s in samples:
        assert s.effort == (tau if b < s.step <= cut else (0.0, 0.0)), (s.step, s.effort)
    # A new valid command brings the torque back.
    step = h.send_and_wait((0.5, 0.5), exact=False)
    h.until_step(step + 500)
    assert any(s.effort == (0.5, 0.5) for s in h.after(step))


def test_timeout_disabled_keeps_the_command(ros_context, executor):
    h = Harness(ros_context, executor, real_time_factor=FAST, command_timeout=0.0)
    step = h.send_and_wait((0.1, 0.2), exact=False)
    h.until_step(step + 5000)  # 5 s of simulated time without a new command
    assert all(s.effort == (0.1, 0.2) for s in h.after(step))


BAD_COMMANDS = [[float("nan"), 0.0], [0.0, float("inf")], [float("-inf"), 1.0], [1.0, 2.0, 3.0], [1.0], []]


def test_bad_commands_leave_the_last_valid_one_applied(ros_context, executor):
    good = (0.7, -0.3)
    h = Harness(ros_context, executor, real_time_factor=FAST, command_timeout=0.0, **ARM)
    rosout = []
    from rcl_interfaces.msg import Log
    h.node.create_subscription(Log, "/rosout", rosout.append, ROSOUT_QOS)
    start = h.send_and_wait(good, exact=False)
    h.until_step(start + 10)
    sent_at = h.samples[-1].step
    for data in BAD_COMMANDS:
        h.send(data)
    # The node keeps publishing, still applying the last valid command ...
    h.until_step(sent_at + 1000)
    # ... and says what was wrong (the warning is throttled: at least the first one).
    h.spin_until(lambda: any("rejected effort command" in m.msg for m in rosout),
                 what="the warning on /rosout")
    warning = next(m for m in rosout if "rejected effort command" in m.msg)
    assert warning.name == "simulator" and "finite" in warning.msg
    # A valid command is still taken afterwards. Commands from one publisher are taken in
    # order, so every bad one was taken before it: up to its boundary, the good one applied.
    step = h.send_and_wait((-0.2, 0.1), exact=False)
    assert step >= sent_at + 1000
    assert all(s.effort == good for s in h.samples if start < s.step <= step)
    assert all(math.isfinite(v) for s in h.samples for v in s.x)
    h.until_step(step + 10)
    assert h.after(step)[0].effort == (-0.2, 0.1)


def test_bad_commands_do_not_refresh_the_timeout(ros_context, executor):
    """Bad commands taken after a good one (at later sample boundaries) leave its timeout
    counting from the good one. In real time, so that they are surely taken within it."""
    from rcl_interfaces.msg import Log

    timeout = 500  # steps: command_timeout 0.5 s
    h = Harness(ros_context, executor, real_time_factor=1.0, command_timeout=timeout / 1000)
    rosout = []
    h.node.create_subscription(Log, "/rosout", rosout.append, ROSOUT_QOS)
    good = h.send_and_wait((1.0, 1.0))
    for data in BAD_COMMANDS:  # (sent once the good one shows: taken at a later boundary)
        h.send(data)
    h.spin_until(lambda: any("rejected effort command" in m.msg for m in rosout), what="the bad commands")
    h.until_step(good + timeout + 200)
    after = h.after(good)
    assert any(s.step <= good + timeout for s in after) and any(s.step > good + timeout for s in after)
    for s in after:
        assert s.effort == ((1.0, 1.0) if s.step <= good + timeout else (0.0, 0.0)), s.step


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
    pushed = h.send_and_wait((5.0, 5.0), exact=False)
    h.until_step(pushed + 700)
    reset_step = h.reset_and_wait(lambda s: s.effort == (0.0, 0.0))  # commands cleared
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
    held = (0.1, 0.2, 0.0, 0.0)
    since = len(h.samples)
    h.send((0.0, 0.0))  # (the effort it shows is 0 as when held: the release shows in the state)
    moving = h.first_sample(lambda s: s.x != held, since, what="the release")
    released = h.boundary_before(moving, exact=False)
    h.until_step(released + 500)
    assert h.samples[-1].x[:2] != (0.1, 0.2)  # released: it fell
    step = h.reset_and_wait(lambda s: s.x == held, exact=False)
    h.until_step(step + 2000)
    assert all(s.x == held for s in h.after(step))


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
# The machinery common to every node (types, ranges, fixed parameters, integer literals,
# empty and unset lists, descriptors, atomic changes) is tested once, in
# test_ros_params.py; here what is the simulator's own.

RANGES = {s.name: s.range for s in SIM_SPECS}
FIXED = "is fixed after start-up; restart the node with -p {0}:=<value>"


def out_of_range(name, got):
    """The refusal of a value outside a parameter's declared range (bounds from SPECS)."""
    lo, hi = RANGES[name]
    return f"parameter '{name}' must be finite and between {lo:.15g} and {hi:.15g} (got {got})"


def test_specs_are_the_interface_table():
    """Names, defaults, ranges and fixed parameters as interface.md lists them."""
    specs = {s.name: s for s in SIM_SPECS}
    assert {n: specs[n].default for n in specs} == {
        "masses": [1.0, 1.0], "lengths": [1.0, 1.0], "gravity": 9.81, "joint_names": ["joint1", "joint2"],
        "physics_rate": 1000.0, "publish_rate": 100.0, "integrator": "rk4", "initial_positions": [0.0, 0.0],
        "initial_velocities": [0.0, 0.0], "damping": [0.0, 0.0], "effort_limits": [100.0, 100.0],
        "command_timeout": 0.5, "wait_for_command": False, "real_time_factor": 1.0, "publish_clock": False,
        "lockstep": False, "lockstep_timeout": 1.0}
    assert {n for n, spec in specs.items() if spec.read_only} == \
        {"physics_rate", "wait_for_command", "publish_clock", "lockstep"}
    assert {n: spec.range for n, spec in specs.items() if spec.range} == {
        "gravity": (-1000.0, 1000.0), "physics_rate": (1.0, 1e6), "publish_rate": (1.0, 1e6),
        "command_timeout": (0.0, 1e9), "real_time_factor": (0.0, 1e6), "lockstep_timeout": (0.0, 1e9)}
    from twor_sim.model.integrators import INTEGRATORS

    assert specs["integrator"].description.endswith(" | ".join(INTEGRATORS))


def test_build_config_maps_every_parameter_to_the_configuration():
    """The node's configuration building (no ROS): each parameter to its field."""
    from twor_sim.ros.simulator_node import build_config

    values = {"masses": [1.5, 2.5], "lengths": [0.7, 0.3], "gravity": 3.5, "joint_names": ["a", "b"],
              "physics_rate": 2000.0, "publish_rate": 50.0, "integrator": "symplectic_euler",
              "initial_positions": [0.25, -0.5], "initial_velocities": [1.0, -2.0], "damping": [0.1, 0.2],
              "effort_limits": [5.0, float("inf")], "command_timeout": 2.0, "wait_for_command": True,
              "real_time_factor": 4.0, "publish_clock": True, "lockstep": True, "lockstep_timeout": 0.5}
    cfg = build_config(values)
    s, t, p = cfg.sim, cfg.timing, cfg.sim.params
    assert (p.m1, p.m2, p.l1, p.l2, p.g) == (1.5, 2.5, 0.7, 0.3, 3.5)
    assert (s.physics_rate, s.integrator, s.initial_positions, s.initial_velocities, s.damping,
            s.effort_limits, s.command_timeout, s.wait_for_command) == \
        (2000.0, "symplectic_euler", (0.25, -0.5), (1.0, -2.0), (0.1, 0.2), (5.0, float("inf")), 2.0, True)
    assert (t.physics_rate, t.publish_rate, t.real_time_factor, t.lockstep, t.lockstep_timeout) == \
        (2000.0, 50.0, 4.0, True, 0.5)
    assert (cfg.joint_names, cfg.publish_clock) == (("a", "b"), True)


def graph_has_node(h_node, name):
    return name in h_node.get_node_names()


# The simulator's own rules, each refused with a sentence naming the parameter.
STARTUP_REFUSALS = [
    ("masses", [0.0, 1.0], "parameter 'masses' must be > 0 (got [0.0, 1.0])"),
    ("masses", [1.0], "parameter 'masses' must have exactly 2 values (got 1: [1.0])"),
    ("masses", [1.0, float("nan")], "parameter 'masses' must be finite (got [1.0, nan])"),
    ("lengths", [-1.0, 1.0], "parameter 'lengths' must be > 0 (got [-1.0, 1.0])"),
    ("physics_rate", 0.0, out_of_range("physics_rate", "0")),
    ("physics_rate", float("inf"), out_of_range("physics_rate", "inf")),
    ("publish_rate", 2000.0, "parameter 'publish_rate' must be >= 1 and <= physics_rate (1000) (got 2000)"),
    ("publish_rate", 0.0, out_of_range("publish_rate", "0")),
    ("integrator", "euler", "parameter 'integrator' must be one of rk4, symplectic_euler (got 'euler')"),
    ("initial_positions", [float("inf"), 0.0],
     "parameter 'initial_positions' must be finite (got [inf, 0.0])"),
    ("initial_positions", None, "parameter 'initial_positions' must have exactly 2 values (got 0: [])"),
    ("initial_positions", [True, False],
     "parameter 'initial_positions' must be a list of doubles (got the bool list [true, false])"),
    ("initial_velocities", [0.0], "parameter 'initial_velocities' must have exactly 2 values (got 1: [0.0])"),
    ("damping", [-0.1, 0.0], "parameter 'damping' must be >= 0 (got [-0.1, 0.0])"),
    ("effort_limits", [0.0, 1.0], "parameter 'effort_limits' must be > 0 (got [0.0, 1.0])"),
    ("command_timeout", -1, out_of_range("command_timeout", "-1")),
    ("real_time_factor", -1.0, out_of_range("real_time_factor", "-1")),
    ("real_time_factor", float("-inf"), out_of_range("real_time_factor", "-inf")),
    ("joint_names", ["a", "a"],
     "parameter 'joint_names' must be 2 distinct non-empty names (got ['a', 'a'])"),
    ("joint_names", ["a", ""], "parameter 'joint_names' must be 2 distinct non-empty names (got ['a', ''])"),
    ("wait_for_command", "yes",
     "parameter 'wait_for_command' must be a bool (true or false) (got the string 'yes')"),
    ("publish_clock", 1, "parameter 'publish_clock' must be a bool (true or false) (got the integer 1)"),
]


def assert_sentence(reason, expected):
    assert reason == expected
    assert "\n" not in reason and "Traceback" not in reason


@pytest.mark.parametrize("name, value, expected", STARTUP_REFUSALS)
def test_invalid_parameters_are_refused_at_startup(ros_context, name, value, expected):
    watcher = Node("watcher", context=ros_context)
    try:
        with pytest.raises(ConfigurationError) as excinfo:
            SimulatorNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])
        assert_sentence(str(excinfo.value), expected)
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


def test_the_shipped_configuration_starts_the_node_and_loads_again_at_run_time():
    """config/twor_sim.yaml: every value reaches the node with its type; loading it again at
    run time (`ros2 param load`, fixed parameters included, at the values they have) is
    accepted."""
    import yaml

    from conftest import REPO

    path = REPO / "config/twor_sim.yaml"
    doc = yaml.safe_load(path.read_text())
    values = {**doc["/**"]["ros__parameters"], **doc["/**/simulator"]["ros__parameters"]}
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["--ros-args", "--params-file", str(path)])
    try:
        sim = SimulatorNode(context=ctx, autostart=False)
        for name, value in values.items():
            got = sim.get_parameter(name).value
            assert (list(got) if isinstance(value, list) else got) == value, name
        results = sim.set_parameters([Parameter(name, value=value) for name, value in values.items()])
        assert all(r.successful for r in results), [r.reason for r in results]
        sim.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_integer_literals_are_accepted_for_doubles_at_startup(ros_context, executor):
    h = Harness(ros_context, executor, autostart=False, real_time_factor=20, command_timeout=0,
                gravity=10, masses=[1, 2], lengths=[1, 1], physics_rate=500, publish_rate=50,
                initial_positions=[0, 1], damping=[0, 0])
    for name, value in [("gravity", 10.0), ("masses", [1.0, 2.0]), ("physics_rate", 500.0),
                        ("real_time_factor", 20.0), ("command_timeout", 0.0),
                        ("initial_positions", [0.0, 1.0])]:
        p = h.sim.get_parameter(name)
        assert p.type_ in (Parameter.Type.DOUBLE, Parameter.Type.DOUBLE_ARRAY), name
        assert list(np.atleast_1d(p.value)) == list(np.atleast_1d(value)), name
    # ... and the node runs with them: 1 s at 500 Hz, g = 10 (so its model is m = (1, 2), L = (1, 1)).
    ref = rk4_reference(closed_form_accel(1.0, 2.0, 1.0, 1.0, 10.0), (0.0, 1.0, 0.0, 0.0), 1.0 / 500, 500)
    h.sim.start()
    h.until_step(500)
    assert deviation([s for s in h.samples if s.step <= 500], ref) < TOL


@pytest.mark.parametrize("param, expected", [
    (Parameter("masses", value=[0.0, 1.0]), "parameter 'masses' must be > 0 (got [0.0, 1.0])"),
    (Parameter("lengths", value=[1.0, 2.0, 3.0]),
     "parameter 'lengths' must have exactly 2 values (got 3: [1.0, 2.0, 3.0])"),
    (Parameter("publish_rate", value=5000.0),
     "parameter 'publish_rate' must be >= 1 and <= physics_rate (1000) (got 5000)"),
    (Parameter("publish_rate", value=0.0), out_of_range("publish_rate", "0")),
    (Parameter("integrator", value="euler"),
     "parameter 'integrator' must be one of rk4, symplectic_euler (got 'euler')"),
    (Parameter("damping", value=[-1.0, 0.0]), "parameter 'damping' must be >= 0 (got [-1.0, 0.0])"),
    (Parameter("effort_limits", value=[1.0, -1.0]),
     "parameter 'effort_limits' must be > 0 (got [1.0, -1.0])"),
    (Parameter("command_timeout", value=float("nan")), out_of_range("command_timeout", "nan")),
    (Parameter("command_timeout", value=-1), out_of_range("command_timeout", "-1")),
    (Parameter("real_time_factor", value=-2.0), out_of_range("real_time_factor", "-2")),
    (Parameter("joint_names", value=["j", "j"]),
     "parameter 'joint_names' must be 2 distinct non-empty names (got ['j', 'j'])"),
    (Parameter("initial_positions", value=[float("nan"), 0.0]),
     "parameter 'initial_positions' must be finite (got [nan, 0.0])"),
    # fixed after start-up
    (Parameter("physics_rate", value=500.0), "parameter 'physics_rate' " + FIXED.format("physics_rate")),
    (Parameter("wait_for_command", value=True),
     "parameter 'wait_for_command' " + FIXED.format("wait_for_command")),
    (Parameter("publish_clock", value=True), "parameter 'publish_clock' " + FIXED.format("publish_clock")),
])
def test_invalid_parameters_are_refused_at_run_time(ros_context, param, expected):
    sim = SimulatorNode(context=ros_context, autostart=False)
    try:
        before = {n: sim.get_parameter(n).value for n in ("masses", param.name)}
        (result,) = sim.set_parameters([param])
        assert not result.successful
        assert_sentence(result.reason, expected)
        result = sim.set_parameters_atomically([Parameter("gravity", value=1.5), param])
        assert not result.successful
        assert_sentence(result.reason, expected)
        for n, value in before.items():
            assert np.array_equal(np.atleast_1d(sim.get_parameter(n).value), np.atleast_1d(value)), n
        assert sim.get_parameter("gravity").value == 9.81
    finally:
        sim.destroy_node()


def test_descriptors_say_what_is_fixed_and_the_ranges(ros_context):
    sim = SimulatorNode(context=ros_context, autostart=False)
    try:
        lo, hi = RANGES["physics_rate"]
        d = sim.describe_parameter("physics_rate")
        assert [(r.from_value, r.to_value) for r in d.floating_point_range] == [(lo, hi)]
        assert d.additional_constraints.endswith("; fixed after start-up")
        assert sim.describe_parameter("publish_clock").additional_constraints == \
            "must be a bool (true or false); fixed after start-up"
        assert sim.describe_parameter("integrator").additional_constraints == "must be a string"
    finally:
        sim.destroy_node()


def test_run_time_changes_of_gravity_damping_and_limits_take_effect(ros_context, executor):
    tau = (1.0, -1.0)
    h = Harness(ros_context, executor, autostart=False, real_time_factor=QUICK, command_timeout=0.0,
                initial_positions=list(X0[:2]), initial_velocities=list(X0[2:]), **ARM)
    b = h.send_and_wait(tau, start=True)
    h.until_step(b + 400)
    change = h.pause(True)
    results = h.set_params(Parameter("gravity", value=3), Parameter("damping", value=[0.4, 0.2]),
                           Parameter("effort_limits", value=[0.5, 0.25]))
    assert all(r.successful for r in results), [r.reason for r in results]
    assert h.steps() == change
    h.pause(False)
    n = change + 800
    h.until_step(n)
    phase1 = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1e-3, change, torque=switched(b, tau))
    phase2 = rk4_reference(closed_form_accel(1.0, 2.0, 0.8, 0.6, 3.0), phase1[-1], 1e-3, n - change,
                           torque=(0.5, -0.25), damping=(0.4, 0.2))
    ref = np.vstack([phase1, phase2[1:]])
    unchanged = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1e-3, n, torque=switched(b, tau))
    assert np.max(np.abs(ref[-1] - unchanged[-1])) > 0.05  # the change matters
    samples = [s for s in h.samples if s.step <= n]
    assert deviation(samples, ref) < TOL
    for s in samples:
        assert s.effort == ((0.0, 0.0) if s.step <= b else tau if s.step <= change else (0.5, -0.25)), s.step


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
        Clock, "/clock", lambda m: h.clock.append(stamp_to_ns(m.clock)),
        QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
    user = Node("sim_time_user", context=ros_context,
                parameter_overrides=[Parameter("use_sim_time", value=True)])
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
    h.spin_until(lambda: h.clock[-1] == t and h.samples[-1].ns == t
                 and user.get_clock().now().nanoseconds == t,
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
    # loose: receive-time jitter on a loaded 2-core machine; `make bench` measures it
    assert abs(ratio - 1.0) < 0.05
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
    from twor_sim.ros.simulator_node import SPECS, build_config

    spec = next(p for p in SPECS if p.name == "publish_rate")
    assert spec.range[0] == 1.0
    values = {p.name: p.default for p in SPECS}
    assert build_config({**values, "publish_rate": 1.0}).timing.publish_rate == 1.0
    from twor_sim.validation import InvalidValue

    with pytest.raises(InvalidValue) as e:
        build_config({**values, "publish_rate": 0.5})
    assert e.value.as_parameter().startswith("parameter 'publish_rate' must be >= 1 ")


class InstrumentedSimulator(Simulator):
    """The Simulator with test hooks (a failure to raise, a stall, a sign of the first
    step), put in place of the class the node module builds (fixture ``instrumented``), so
    that the node need not expose its Simulator to be tested under faults."""

    def __init__(self, config) -> None:
        super().__init__(config)
        self.failure: Exception | None = None
        self.stall_s = 0.0
        self.stalled_at: int | None = None
        self.entered = threading.Event()
        self.step_calls = 0

    def step(self, n: int = 1) -> None:
        self.entered.set()
        self.step_calls += 1
        if self.failure is not None:
            raise self.failure
        if self.stall_s:  # the process stalls (inside a sample, with the node's lock held)
            self.stalled_at, seconds, self.stall_s = self.steps, self.stall_s, 0.0
            time.sleep(seconds)
        super().step(n)


@pytest.fixture
def instrumented(monkeypatch):
    """Nodes built during the test simulate with InstrumentedSimulator; returns the list of
    the simulators built, in order."""
    import twor_sim.ros.simulator_node as module

    built: list[InstrumentedSimulator] = []

    def make(config):
        sim = InstrumentedSimulator(config)
        built.append(sim)
        return sim

    monkeypatch.setattr(module, "Simulator", make)
    return built


def test_a_failing_physics_thread_shuts_the_node_down(ros_context, instrumented):
    """An unexpected error in the physics thread must not leave a node running without
    physics: it is logged (FATAL) and the node's context goes down."""
    sim = SimulatorNode(context=ros_context, autostart=False,
                        parameter_overrides=[Parameter("real_time_factor", value=QUICK)])
    try:
        (simulator,) = instrumented
        simulator.failure = RuntimeError("injected failure")
        assert not sim.failed
        sim.start()
        wait_until(lambda: not ros_context.ok(), 5.0,
                   "the context to go down after the physics thread failed")
        assert sim.failed and simulator.step_calls
        wait_until(lambda: not any(t.name == "twor_sim_physics" for t in threading.enumerate()), 5.0,
                   "the physics thread to end")
    finally:
        sim.destroy_node()


def test_run_node_exits_with_status_1_when_the_physics_thread_fails(instrumented):
    """node_runtime.run_node (the executables' main) on the default context: the failure ends
    the spin and the process's exit status is 1."""
    from twor_sim.ros.runtime import run_node

    def make_node():
        node = SimulatorNode(autostart=False)
        instrumented[-1].failure = RuntimeError("injected failure")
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
    physics = CountingPhysics()  # (given to the node: the test starts and stops it)
    physics.start()
    try:
        h = Harness(ros_context, executor, real_time_factor=0.01, publish_rate=1.0, physics=physics)
        ticks = physics.looks
        t0 = time.monotonic()
        (result,) = h.set_params(Parameter("real_time_factor", value=QUICK))
        assert result.successful, result.reason
        h.until_step(2000, timeout=5.0)  # 2 s of simulated time: 0.1 s of wall time at x20
        assert time.monotonic() - t0 < 3.0
        assert ticks  # (the count below counts something)
        paused_at = h.pause(True)
        n = len(ticks)
        h.spin_for(0.3)
        assert len(ticks) - n <= 1, "the physics thread polls while paused"
        assert h.steps() == paused_at
        t0 = time.monotonic()
        h.pause(False)
        h.until_step(paused_at + 1000, timeout=5.0)
        assert time.monotonic() - t0 < 3.0
    finally:
        physics.stop()


class CountingPhysics(PhysicsThread):
    """A PhysicsThread that records the wall time of every look it gives a simulator."""

    def __init__(self) -> None:
        super().__init__()
        self.looks: list[float] = []

    def add(self, tick, fail, waiting=lambda: False):
        def counted():
            self.looks.append(time.monotonic())
            return tick()

        return super().add(counted, fail, waiting)


def test_destroy_stops_the_physics_thread(ros_context):
    sim = SimulatorNode(context=ros_context, parameter_overrides=[Parameter("real_time_factor", value=FAST)])
    assert any(t.name == "twor_sim_physics" for t in threading.enumerate())
    t0 = time.monotonic()
    sim.destroy_node()
    assert time.monotonic() - t0 < 2.0
    assert not any(t.name == "twor_sim_physics" for t in threading.enumerate())


def test_destroy_is_prompt_even_inside_a_very_long_sample(ros_context, instrumented):
    """physics_rate 1e6, publish_rate 1: one sample is a million steps (seconds of CPU) run
    with the lock held; destroying the node must not wait for it to end."""
    sim = SimulatorNode(context=ros_context, parameter_overrides=[
        Parameter("real_time_factor", value=FAST), Parameter("physics_rate", value=1e6),
        Parameter("publish_rate", value=1.0)])
    (simulator,) = instrumented
    wait_until(simulator.entered.is_set, 10.0, "the physics thread inside its first sample",
               poll=lambda: time.sleep(0.001))
    assert simulator.steps < 1_000_000  # (an int read without the lock)
    t0 = time.monotonic()
    sim.destroy_node()
    took = time.monotonic() - t0
    assert not any(t.name == "twor_sim_physics" for t in threading.enumerate())
    assert took < 1.0, f"destroy_node took {took:.2f} s"


@pytest.mark.slow
def test_a_stall_is_capped_dropped_and_reported(ros_context, executor, instrumented):
    """Stall 1.5 s inside a step, the node's lock held (a stalled process, as the physics
    thread sees it): afterwards it runs at most MAX_CATCH_UP of simulated time at once,
    warns, and goes on in real time instead of bursting through the backlog."""
    from rcl_interfaces.msg import Log

    from twor_sim.sim.pacing import MAX_CATCH_UP

    h = Harness(ros_context, executor, real_time_factor=1.0)
    rosout = []
    h.node.create_subscription(Log, "/rosout", rosout.append, ROSOUT_QOS)
    h.until_step(100)
    (simulator,) = instrumented
    simulator.stall_s = 1.5  # the stall itself (not a synchronisation)
    wait_until(lambda: simulator.stalled_at is not None, 5.0, "the stall to begin")
    stalled_at = simulator.stalled_at
    wait_until(lambda: simulator.stall_s == 0.0 and h.steps() > stalled_at, 10.0, "the stall to end",
               poll=lambda: time.sleep(0.001))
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
    reset_step = h.reset_and_wait(lambda s: s.x == (1.0, -1.0, 0.0, 0.0), exact=False)
    h.until_step(reset_step + 100)
    assert all(s.x == (1.0, -1.0, 0.0, 0.0) for s in h.after(reset_step))
