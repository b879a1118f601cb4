"""Exact steps while paused (SampleLoop.exact: ExactSteps.run, start: what ~/step_simulation and
~/simulate_steps run), without ROS and without waiting: wall time is a fake clock in integer
nanoseconds. Oracles: a bare Simulator stepped the same number of steps in one call (the loop
adds nothing to the physics, bit for bit), the publish schedule's arithmetic (sample k after
step ceil(k · physics_rate / publish_rate)) and docs/interface.md's rules for the time modes
and command_delay when stepping goes on from between two sample boundaries."""

import math

import pytest

from twor_sim.sim.config import SimConfig
from twor_sim.sim.exact_steps import NotSteppable, RunEnd
from twor_sim.sim.sample_loop import STOP_CHECK_STEPS, SampleLoop
from twor_sim.sim.simulation import Simulator
from twor_sim.sim.time_modes import Halt, Timing

MS = 1_000_000
SECOND = 1000 * MS
START = (0.3, -0.5)


class Clock:
    def __init__(self, now: int = 0) -> None:
        self.now = now

    def __call__(self) -> int:
        return self.now


def make(config=None, clock=None, aligned=False, **timing):
    config = config or SimConfig(initial_positions=START)
    clock = clock or Clock()
    out, faults = [], []
    loop = SampleLoop(config, Timing(config.physics_rate, **{"publish_rate": 100.0, **timing}),
                      on_sample=out.append, on_fault=faults.append, clock=clock, aligned=aligned)
    return loop, clock, out, faults


def same_state(loop, bare) -> bool:
    s = loop.sim
    return (s.steps, s.positions, s.velocities, s.last_applied_effort) == (
        bare.steps, bare.positions, bare.velocities, bare.last_applied_effort)


@pytest.mark.parametrize("n", [1, 3, 10, 25, 1234])
def test_exact_steps_equal_a_bare_simulator_and_publish_each_boundary_reached(n):
    loop, clock, out, _ = make(real_time_factor=0.0)
    loop.publish()
    loop.set_paused(True)
    loop.command((1.5, -2.0))
    assert loop.exact.run(n) == n
    bare = Simulator(loop.config)
    bare.set_command((1.5, -2.0))
    bare.step(n)  # one call: the oracle
    assert same_state(loop, bare)
    assert [s.time_ns for s in out] == [k * 10 * MS for k in range(n // 10 + 1)]
    assert loop.halted == Halt.PAUSED and loop.paused
    for _ in range(5):  # still paused: time stands still
        clock.now += 400 * MS
        loop.tick()
    assert loop.sim.steps == n


def test_a_non_integer_ratio_publishes_exactly_the_schedules_boundaries():
    loop, clock, out, _ = make(SimConfig(physics_rate=1000.0, initial_positions=START), publish_rate=300.0,
                               real_time_factor=0.0)
    loop.publish()
    loop.set_paused(True)
    loop.exact.run(5)
    loop.exact.run(13)
    boundaries = [math.ceil(k * 1000 / 300) for k in range(7)]  # 0, 4, 7, 10, 14, 17, 20
    assert [s.time_ns // MS for s in out] == [b for b in boundaries if b <= 18]
    bare = Simulator(loop.config)
    bare.step(18)
    assert same_state(loop, bare)


def test_as_fast_as_possible_goes_on_from_between_two_boundaries_to_the_next():
    loop, clock, out, _ = make(real_time_factor=0.0)
    loop.publish()
    loop.set_paused(True)
    loop.exact.run(3)
    loop.set_paused(False)
    plan = loop.tick()
    assert plan.steps == 7 and out[-1].time_ns == 10 * MS
    loop.tick()
    assert out[-1].time_ns == 20 * MS
    bare = Simulator(loop.config)
    bare.step(20)
    assert same_state(loop, bare)


def test_real_time_resumed_between_boundaries_waits_for_the_next_one_counted_from_the_resume():
    loop, clock, out, _ = make(real_time_factor=1.0)
    loop.publish()
    loop.tick()  # anchored at wall 0
    clock.now = 10 * MS
    loop.tick()
    assert out[-1].time_ns == 10 * MS
    loop.set_paused(True)
    loop.exact.run(3)  # step 13: between the boundaries of 10 and 20 ms
    clock.now = 5 * SECOND
    loop.set_paused(False)
    plan = loop.tick()
    assert plan.steps == 0 and plan.dropped == 0 and plan.wake_ns == clock.now + 7 * MS
    clock.now += 7 * MS - 1
    assert loop.tick().steps == 0
    clock.now += 1
    assert loop.tick().steps == 7 and out[-1].time_ns == 20 * MS
    clock.now += 10 * MS
    assert loop.tick().steps == 10 and out[-1].time_ns == 30 * MS


def test_aligned_real_time_resumed_between_boundaries_keeps_them_on_the_shared_grid():
    grid = 10 * MS  # one sample of wall time at real_time_factor 1
    loop, clock, out, _ = make(real_time_factor=1.0, aligned=True, clock=Clock(3 * SECOND + 1234567))
    loop.publish()
    loop.set_paused(True)
    loop.exact.run(13)
    clock.now += 777_777
    loop.set_paused(False)
    wakes = []
    for _ in range(6):
        plan = loop.tick()
        assert plan.steps >= 0
        wakes.append(plan.wake_ns)
        clock.now = plan.wake_ns
    assert all(w % grid == 0 for w in wakes[1:]) and wakes[0] % grid == 0
    assert [s.time_ns // MS for s in out] == [0, 10, 20, 30, 40, 50, 60]


def test_lockstep_stepped_while_paused_then_resumed_between_boundaries_waits_for_the_answer():
    loop, clock, out, _ = make(real_time_factor=0.0, lockstep=True, lockstep_timeout=0.0)
    bare = Simulator(loop.config)
    loop.publish()
    clock.now += 150 * MS
    loop.command((1.0, 0.0))  # the first answer: grace, then the sample runs
    clock.now += 150 * MS
    loop.tick()
    bare.set_command((1.0, 0.0))
    bare.step(10)
    assert out[-1].time_ns == 10 * MS and same_state(loop, bare)
    loop.set_paused(True)
    loop.command((2.0, 0.5))  # the answer to the sample at 10 ms, taken while paused
    assert loop.sim.steps == 10  # paused: it runs nothing
    loop.exact.run(15)  # to step 25: the sample at 20 ms goes out on the way
    bare.set_command((2.0, 0.5))
    bare.step(15)
    assert [s.time_ns // MS for s in out[-2:]] == [10, 20] and same_state(loop, bare)
    loop.set_paused(False)
    for _ in range(3):
        clock.now += 50 * MS
        assert loop.tick().steps == 0  # the sample at 20 ms waits for its answer
    loop.command((-1.0, 3.0))  # the answer: the rest of the sample runs at once, to 30 ms
    bare.set_command((-1.0, 3.0))
    bare.step(5)
    assert out[-1].time_ns == 30 * MS and same_state(loop, bare)


def test_command_delay_counts_boundaries_from_a_command_taken_between_two():
    config = SimConfig(initial_positions=START, command_delay=2, command_timeout=0.0)
    loop, clock, out, _ = make(config, real_time_factor=0.0)
    loop.publish()
    loop.set_paused(True)
    loop.exact.run(14)  # between the boundaries at steps 10 and 20
    loop.command((4.0, -1.0))
    assert loop.sim.pending_commands == 1
    loop.exact.run(15)  # step 29: not yet
    assert loop.sim.applied_effort == (0.0, 0.0) and loop.sim.pending_commands == 1
    loop.exact.run(1)  # step 30: the second boundary after step 14
    assert loop.sim.applied_effort == (4.0, -1.0) and loop.sim.pending_commands == 0
    bare = Simulator(config, schedule=loop.timing.schedule)
    bare.step(14)
    bare.set_command((4.0, -1.0))
    bare.step(16)
    assert same_state(loop, bare)
    loop.set_paused(False)  # and on from there, every sample as usual
    loop.tick()
    bare.step(10)
    assert same_state(loop, bare) and out[-1].time_ns == 40 * MS


def test_a_step_run_goes_in_chunks_to_each_boundary_and_reports_its_progress():
    loop, clock, out, _ = make(real_time_factor=1.0)
    loop.publish()
    loop.set_paused(True)
    loop.exact.run(4)
    seen = []
    run = loop.exact.start(27, on_progress=lambda r: seen.append((r.done, r.ended)))
    assert loop.exact.in_flight is run and run.remaining == 27
    plans = []
    while loop.exact.in_flight is not None:
        plans.append(loop.tick())
    assert seen == [(6, None), (16, None), (26, None), (27, RunEnd.DONE)]
    assert all(p.wake_ns == clock.now for p in plans)  # looks again at once, even in real time
    assert [s.time_ns // MS for s in out] == [0, 10, 20, 30]
    bare = Simulator(loop.config)
    bare.step(31)
    assert same_state(loop, bare) and loop.paused
    n = len(out)
    clock.now += 3 * SECOND
    loop.tick()
    assert len(out) == n and loop.sim.steps == 31


def test_a_long_sample_of_a_step_run_goes_in_chunks_of_the_stop_check():
    config = SimConfig(physics_rate=100_000.0, initial_positions=START)
    loop, clock, out, _ = make(config, publish_rate=1.0, real_time_factor=0.0)
    loop.publish()
    loop.set_paused(True)
    seen = []
    loop.exact.start(25_000, on_progress=lambda r: seen.append(r.done))
    while loop.exact.in_flight is not None:
        loop.tick()
    assert seen == [STOP_CHECK_STEPS, 2 * STOP_CHECK_STEPS, 25_000]
    bare = Simulator(config)
    bare.step(25_000)
    assert same_state(loop, bare) and len(out) == 1


def test_refusals_change_nothing():
    loop, clock, out, faults = make(real_time_factor=0.0)
    loop.publish()
    with pytest.raises(NotSteppable, match="not paused") as e:
        loop.exact.run(1)
    assert e.value.reason == NotSteppable.RUNNING
    with pytest.raises(NotSteppable):
        loop.exact.start(1)
    loop.set_paused(True)
    for bad in (-1, 1.5, True, "3"):
        with pytest.raises(ValueError, match="steps must be an int"):
            loop.exact.run(bad)
    loop.exact.start(5)
    with pytest.raises(NotSteppable, match="already stepping") as e:
        loop.exact.run(1)
    assert e.value.reason == NotSteppable.BUSY
    with pytest.raises(NotSteppable):
        loop.exact.start(1)
    assert loop.sim.steps == 0 and len(out) == 1
    loop.tick()
    assert loop.sim.steps == 5 and loop.exact.in_flight is None


def test_a_fault_ends_a_run_and_keeps_the_last_good_state():
    config = SimConfig(physics_rate=1000.0, effort_limits=(math.inf, math.inf), command_timeout=0.0)
    loop, clock, out, faults = make(config, real_time_factor=0.0)
    loop.publish()
    loop.set_paused(True)
    loop.exact.run(12)
    loop.command((1e300, 1e300))
    run = loop.exact.start(30)
    while loop.exact.in_flight is not None:
        loop.tick()
    assert run.ended == RunEnd.FAULT and run.done == 0 and faults and loop.sim.steps == 12
    with pytest.raises(NotSteppable, match="diverged") as e:
        loop.exact.run(1)
    assert e.value.reason == NotSteppable.FAULT
    loop.reset()
    assert loop.exact.run(3) == 3


def test_unpause_cancel_stop_and_the_run_limit_end_a_run():
    loop, clock, out, _ = make(real_time_factor=0.0)
    loop.publish()
    loop.set_paused(True)
    ends = []
    run = loop.exact.start(100, on_progress=lambda r: r.ended and ends.append(r.ended))
    loop.tick()
    assert loop.exact.cancel() is run and run.ended == RunEnd.CANCELLED and run.done == 10
    assert loop.exact.cancel() is None and loop.paused
    run = loop.exact.start(100, on_progress=lambda r: r.ended and ends.append(r.ended))
    loop.tick()
    loop.set_paused(False)
    assert run.ended == RunEnd.UNPAUSED and run.done == 10 and loop.exact.in_flight is None
    loop.tick()  # runs on as usual
    assert loop.sim.steps == 30
    loop.set_paused(True)
    loop.run_until(45 * MS)  # the boundary at or after it: 50 ms
    run = loop.exact.start(100, on_progress=lambda r: r.ended and ends.append(r.ended))
    while loop.exact.in_flight is not None:
        loop.tick()
    assert run.ended == RunEnd.LIMIT and run.done == 20 and loop.sim.steps == 50
    loop.run_until(None)
    run = loop.exact.start(100, on_progress=lambda r: r.ended and ends.append(r.ended))
    loop.tick()
    loop.stop()
    assert run.ended == RunEnd.STOPPED and loop.stopped and loop.paused
    assert ends == [RunEnd.CANCELLED, RunEnd.UNPAUSED, RunEnd.LIMIT, RunEnd.STOPPED]


def test_stopped_is_reset_and_paused_until_time_moves_again():
    loop, clock, out, _ = make(real_time_factor=0.0)
    loop.publish()
    loop.command((5.0, 5.0))
    loop.tick()
    loop.tick()
    assert loop.sim.positions != START and not loop.stopped
    loop.stop()
    assert loop.stopped and loop.paused and loop.sim.positions == START
    assert loop.sim.time_ns == 20 * MS and loop.sim.last_command is None  # time is not reset
    clock.now += 5 * SECOND
    loop.tick()
    loop.reset()
    loop.set_paused(True)
    assert loop.stopped and loop.sim.steps == 20  # nothing moved
    assert loop.exact.start(0).ended == RunEnd.DONE and loop.stopped  # zero steps: nothing moved
    loop.exact.run(1)
    assert not loop.stopped
    loop.stop()
    loop.set_paused(False)
    assert not loop.stopped


def test_a_stop_request_ends_the_chunks_of_a_run():
    loop, clock, out, _ = make(real_time_factor=0.0)
    loop.publish()
    loop.set_paused(True)
    run = loop.exact.start(1000)
    loop.tick()
    loop.ask_stop()
    assert loop.tick().wake_ns is None and run.done == 10 and run.ended is None
