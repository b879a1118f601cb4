"""The ``simulator`` node's motion, commands, resets and pauses, sample by sample against
an independent reference: a textbook RK4 over the closed-form dynamics (and, once, over
Pinocchio's ABA) of test/oracles.py, evaluated at the simulated time each JointState's
stamp says (stamp − start stamp).

It runs the simulator in-process with the shared harness of simulator_harness.py (its
own rclpy context, a test node beside it, one executor; synchronisation with deadlines).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from oracles import closed_form_accel, rk4_reference  # noqa: E402
from simulator_harness import (  # noqa: E402
    ARM,
    ARM_ARGS,
    FAST,
    QUICK,
    ROSOUT_QOS,
    TOL,
    X0,
    Harness,
    deviation,
    pinocchio_accel,
    switched,
)

pytestmark = pytest.mark.ros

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
    # Most of the 2000 steps after the switch (at 100 Hz, 200 samples;
    # a loaded machine may lose a few on the way, as above).
    after = [s for s in samples if s.step > b]
    assert len(after) >= 100 and after[-1].step >= n - 100, (len(after), after[-1].step if after else None)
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
    # From the first samples (step 10: the torque acted from step 0) to the end of the run:
    # most of its 100 samples.
    assert len(samples) >= 50 and samples[0].step <= 50 and samples[-1].step >= n - 100, \
        [s.step for s in samples]
    assert all(s.effort == tau for s in samples)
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
