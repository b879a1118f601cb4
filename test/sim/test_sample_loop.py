"""The core sample loop (twor_sim.sim.sample_loop) without ROS and without waiting: wall time
is a fake clock in integer nanoseconds. The oracle for the physics is a bare Simulator
stepped by hand sample by sample (the loop must add nothing to it); for time, the publish
schedule's arithmetic (sample k at k / publish_rate) and docs/interface.md's rules for
pause, run limit, faults and lockstep answers."""

import math

import pytest

from twor_sim.sim.config import SimConfig
from twor_sim.sim.sample_loop import STOP_CHECK_STEPS, Sample, SampleLoop
from twor_sim.sim.sensors import Sensors
from twor_sim.sim.simulation import CommandRejected, Simulator
from twor_sim.sim.time_modes import Halt, Timing

MS = 1_000_000
SECOND = 1000 * MS


class Clock:
    def __init__(self) -> None:
        self.now = 0

    def __call__(self) -> int:
        return self.now


def make(config=None, clock=None, **timing):
    config = config or SimConfig(initial_positions=(0.3, -0.5))
    clock = clock or Clock()
    out, copies, faults = [], [], []
    loop = SampleLoop(config, Timing(config.physics_rate, **{"publish_rate": 100.0, **timing}),
                      on_sample=out.append, on_republish=lambda: copies.append(clock.now),
                      on_fault=faults.append, clock=clock)
    return loop, clock, out, copies, faults


def test_lockstep_answers_run_exactly_one_sample_each_equal_to_a_bare_simulator():
    loop, clock, out, _, _ = make(real_time_factor=0.0, lockstep=True, lockstep_timeout=0.0)
    loop.publish()
    bare = Simulator(loop.config)
    assert out[0] == Sample(0, bare.positions, bare.velocities, bare.positions, bare.velocities,
                            (0.0, 0.0), "none")
    clock.now += 200 * MS
    assert loop.tick().republish  # sync: a copy of the waiting sample every 0.1 s
    for k in range(1, 40):
        command = (math.sin(k), 2.0 * math.cos(k))
        clock.now += 150 * MS  # past the grace period of the first answer
        woke = loop.command(command)
        if k == 1:  # the first answer opens the grace period: the loop runs at its next wake-up
            assert woke
            clock.now += 150 * MS
            loop.tick()
        bare.set_command(command)
        bare.step(10)
        assert out[-1].time_ns == k * 10 * MS
        assert out[-1].positions == bare.positions and out[-1].velocities == bare.velocities
        assert out[-1].effort == bare.last_applied_effort
    assert len(out) == 40  # one sample per answer, nothing in between


def test_fast_mode_publishes_every_boundary_and_the_schedule_of_a_non_integer_ratio():
    loop, clock, out, _, _ = make(SimConfig(physics_rate=1000.0), publish_rate=300.0, real_time_factor=0.0)
    loop.publish()
    for _ in range(30):
        loop.tick()
    # sample k after step ceil(k * 1000 / 300): 0, 4, 7, 10, 14, ...
    assert [s.time_ns // MS for s in out[:6]] == [0, 4, 7, 10, 14, 17]
    assert len(out) == 31


def test_a_diverging_sample_is_not_kept_and_halts_until_reset():
    config = SimConfig(physics_rate=1000.0, effort_limits=(math.inf, math.inf), command_timeout=0.0)
    loop, clock, out, copies, faults = make(config, real_time_factor=0.0)
    loop.publish()
    loop.tick()
    before = out[-1]
    loop.command((1e300, 1e300))
    loop.tick()
    assert faults and "diverged" in faults[0]
    assert loop.sim.time_ns == before.time_ns and out[-1] == before  # nothing of the sample kept
    assert loop.halted == Halt.FAULT
    n = len(out)
    clock.now += 3 * SECOND
    loop.tick()
    assert len(out) == n  # halted: no new sample
    loop.reset()
    assert loop.halted is None and loop.sim.fault is None
    loop.tick()
    assert len(out) == n + 1 and out[-1].time_ns == before.time_ns + 10 * MS


def test_a_long_sample_runs_in_chunks_and_a_fault_in_a_later_chunk_goes_back_to_its_boundary():
    config = SimConfig(physics_rate=100_000.0, effort_limits=(math.inf, math.inf), command_timeout=0.0)
    loop, clock, out, _, faults = make(config, publish_rate=4.0, real_time_factor=0.0)
    per_sample = 25_000
    assert per_sample > STOP_CHECK_STEPS
    calls = []  # the step count at each look for a stop request: between two chunks

    def spy():
        calls.append(loop.sim.steps)
        if len(calls) == 3:  # before the second sample's second chunk
            loop.sim.set_command((1e300, 1e300))
        return False

    loop.stop_requested = spy
    loop.publish()
    loop.tick()
    assert calls == [10_000, 20_000] and out[-1].time_ns == 250 * MS  # chunks 10,000, 10,000, 5,000
    loop.tick()
    assert faults and loop.sim.time_ns == 250 * MS  # back to the boundary, not to the chunk's start


def test_a_stop_request_ends_a_long_sample_at_its_next_chunk():
    config = SimConfig(physics_rate=100_000.0)
    loop, clock, out, _, _ = make(config, publish_rate=1.0, real_time_factor=0.0)
    calls = []
    asked = loop.stop_requested

    def spy():  # the first look after a stop asked while the first chunk ran
        calls.append(loop.sim.steps)
        loop.ask_stop()
        return asked()

    loop.stop_requested = spy
    loop.publish()
    loop.tick()
    assert calls == [STOP_CHECK_STEPS] and len(out) == 1 and loop.sim.steps == STOP_CHECK_STEPS
    assert loop.tick().steps == 0 and calls == [STOP_CHECK_STEPS]  # stopped: nothing more


def test_run_until_holds_on_the_boundary_at_or_after_the_limit_and_republishes_nothing():
    loop, clock, out, copies, _ = make(real_time_factor=0.0)
    loop.publish()
    assert loop.run_until(25 * MS + 1) == 30 * MS
    for _ in range(10):
        clock.now += SECOND
        loop.tick()
    assert out[-1].time_ns == 30 * MS and loop.halted == Halt.LIMIT and copies == []
    assert loop.run_until(None) is None and loop.halted is None
    loop.tick()
    assert out[-1].time_ns == 40 * MS


def test_paused_time_stands_still_republishes_once_a_second_and_does_not_catch_up():
    loop, clock, out, copies, _ = make(real_time_factor=1.0)
    loop.publish()
    loop.tick()  # the pacing is anchored at the first wake-up
    clock.now = 100 * MS
    loop.tick()
    assert out[-1].time_ns == 100 * MS
    loop.set_paused(True)
    for _ in range(30):
        clock.now += 100 * MS
        loop.tick()
    assert out[-1].time_ns == 100 * MS and len(copies) == 2  # at 1 s and 2 s into the pause
    loop.set_paused(False)
    clock.now += 50 * MS
    loop.tick()
    assert out[-1].time_ns == 150 * MS  # 50 ms of wall time since the pause ended, not 3.05 s


def test_measured_samples_carry_the_sensors_noise_and_reset_restarts_it():
    config = SimConfig(initial_positions=(0.3, -0.5), position_noise=(0.01, 0.02), noise_seed=7)
    loop, clock, out, _, _ = make(config, real_time_factor=0.0)
    first = loop.publish()
    oracle = Sensors(config.sensors)
    assert (first.measured_positions, first.measured_velocities) == oracle.measure(first.positions,
                                                                                  first.velocities)
    assert first.measured_positions != first.positions
    loop.reset()
    assert loop.publish().measured_positions == first.measured_positions


def test_step_sample_runs_one_sample_whatever_the_mode_and_a_bad_command_changes_nothing():
    loop, clock, out, _, _ = make(real_time_factor=1.0, lockstep=True)
    loop.publish()
    with pytest.raises(CommandRejected):
        loop.sim.set_command((math.nan, 0.0))
    s = loop.step_sample()
    assert s is out[-1] and s.time_ns == 10 * MS


def test_a_new_publish_rate_takes_effect_at_the_next_boundary():
    loop, clock, out, _, _ = make(real_time_factor=0.0)
    loop.publish()
    loop.tick()
    loop.reconfigure(loop.config, Timing(1000.0, publish_rate=50.0, real_time_factor=0.0))
    loop.tick()
    loop.tick()
    assert [s.time_ns // MS for s in out] == [0, 10, 20, 40]
