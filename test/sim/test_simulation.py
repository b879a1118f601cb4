"""twor_sim.sim.simulation.Simulator: time, commands, limits, timeout, hold, reset, reconfigure,
SimConfig validation, and the motion against an independent reference integration."""

from __future__ import annotations

import math
from dataclasses import FrozenInstanceError, replace
from fractions import Fraction

import numpy as np
import pytest

from oracles import PinocchioArm, rk4_reference, sympy_arm
from twor_sim.model.dynamics import ArmParams, energy
from twor_sim.model.integrators import INTEGRATORS, make_stepper
from twor_sim.sim.simulation import CommandRejected, CommandStatus, SimConfig, Simulator

PARAMS = ArmParams(1.3, 0.7, 0.9, 1.4, g=9.81)


def snapshot(sim: Simulator) -> dict:
    """Everything observable about a simulator, for "nothing changed" checks."""
    return dict(
        positions=sim.positions, velocities=sim.velocities, applied=sim.applied_effort,
        last_applied=sim.last_applied_effort,
        last_command=sim.last_command, status=sim.command_status, steps=sim.steps,
        time_ns=sim.time_ns, config=sim.config,
    )


def assert_same_future(a: Simulator, b: Simulator, n: int = 700) -> None:
    """Two simulators evolve identically, bit for bit, step by step (statuses too)."""
    for _ in range(n):
        a.step()
        b.step()
        assert snapshot(a) == snapshot(b)


# ---------------------------------------------------------------------------- time


def expected_ns(steps: int, rate: float) -> int:
    return round(Fraction(steps) * 10**9 / Fraction(rate))


def test_time_is_exact_integer_nanoseconds_from_the_step_count():
    sim = Simulator(SimConfig(physics_rate=3000.0))
    assert sim.time_ns == 0 and sim.steps == 0
    for k in range(1, 9001):
        sim.step()
        assert sim.time_ns == expected_ns(k, 3000.0)
        if k % 3000 == 0:
            assert sim.time_ns == (k // 3000) * 10**9  # whole seconds exactly
    assert isinstance(sim.time_ns, int)
    assert sim.time == sim.time_ns * 1e-9
    # A float accumulator would not be exact here: ∑ 1/3000 ≠ 3.
    acc = 0.0
    for _ in range(9000):
        acc += 1.0 / 3000.0
    assert acc != 3.0


def test_time_stays_exact_after_billions_of_steps():
    """With the brakes on (wait_for_command, no command) a step is O(1), so time can be
    run far ahead cheaply: 3e9 steps at 3000 Hz is exactly 1e6 s."""
    sim = Simulator(SimConfig(physics_rate=3000.0, wait_for_command=True))
    sim.step(3_000_000_000)
    assert sim.steps == 3_000_000_000
    assert sim.time_ns == 10**15
    sim.step(1)
    assert sim.time_ns == 10**15 + 333_333
    sim.step(2)
    assert sim.time_ns == 10**15 + 1_000_000
    # 10¹² steps more: 1/3000 s each, exactly (a float product would be off by ~20 ns).
    sim.step(10**12)
    assert sim.time_ns == 10**15 + 1_000_000 + 333_333_333_333_333_333


@pytest.mark.parametrize("rate", [1000.0, 3000.0, 333.0, 1e3 / 3.0, 12345.678])
def test_time_matches_exact_rational_steps_for_any_rate(rate):
    sim = Simulator(SimConfig(physics_rate=rate, wait_for_command=True))
    total = 0
    for n in [1, 2, 7, 1000, 999_999, 10**9, 2 * 10**9, 10**12, 3 * 10**13]:
        sim.step(n)
        total += n
        assert sim.steps == total
        assert sim.time_ns == expected_ns(total, rate)
        assert sim.steps_to_ns(total) == sim.time_ns


def test_step_count_validation_and_zero_steps():
    sim = Simulator()
    before = snapshot(sim)
    sim.step(0)
    assert snapshot(sim) == before
    with pytest.raises(ValueError):
        sim.step(-1)
    assert snapshot(sim) == before


def test_one_big_step_call_equals_many_single_steps():
    cfg = SimConfig(params=PARAMS, initial_positions=(0.3, -0.5), command_timeout=0.2)
    a, b = Simulator(cfg), Simulator(cfg)
    for sim in (a, b):
        sim.step(50)
        sim.set_command((2.0, -1.0))
    a.step(1000)  # crosses the timeout boundary inside one call
    for _ in range(1000):
        b.step()
    assert snapshot(a) == snapshot(b)
    assert a.command_status == CommandStatus.TIMED_OUT


# -------------------------------------------------------------------- commands


def _active_sim(**cfg) -> Simulator:
    cfg.setdefault("params", PARAMS)
    cfg.setdefault("initial_positions", (0.3, -0.5))
    cfg.setdefault("effort_limits", (5.0, 5.0))
    sim = Simulator(SimConfig(**cfg))
    sim.step(123)
    sim.set_command((7.0, -1.5))  # clamped to (5, −1.5)
    sim.step(77)
    return sim


BAD_COMMANDS = [
    pytest.param([1.0], id="one"),
    pytest.param([1.0, 2.0, 3.0], id="three"),
    pytest.param([], id="empty"),
    pytest.param((), id="empty-tuple"),
    pytest.param(np.zeros(3), id="ndarray3"),
    pytest.param(np.zeros((2, 2)), id="ndarray2x2"),
    pytest.param([math.nan, 0.0], id="nan1"),
    pytest.param([0.0, math.nan], id="nan2"),
    pytest.param([math.inf, 0.0], id="inf"),
    pytest.param([0.0, -math.inf], id="-inf"),
    pytest.param(np.array([1.0, np.nan]), id="ndarray-nan"),
    pytest.param(None, id="None"),
    pytest.param(1.0, id="float"),
    pytest.param(["a", 1.0], id="str-elem"),
    pytest.param([None, 1.0], id="None-elem"),
    pytest.param([[1.0], [2.0]], id="nested"),
    pytest.param([1j, 0.0], id="complex"),
    pytest.param("ab", id="str-ab"),
    pytest.param("12", id="str-digits"),
    pytest.param(["1", "2"], id="numeric-strings"),
    pytest.param({"a": 1.0, "b": 2.0}, id="dict"),
    pytest.param([True, False], id="bools"),
]


@pytest.mark.parametrize("bad", BAD_COMMANDS)
def test_bad_command_is_rejected_and_changes_nothing(bad):
    sim = _active_sim()
    twin = _active_sim()
    before = snapshot(sim)
    with pytest.raises(CommandRejected):
        sim.set_command(bad)
    assert snapshot(sim) == before
    assert sim.last_command == (7.0, -1.5) and sim.applied_effort == (5.0, -1.5)
    # The timeout clock was not touched either: both time out at the same step, and the
    # whole future is identical to a twin that never saw the bad command.
    assert_same_future(sim, twin, n=500)
    assert sim.command_status == CommandStatus.TIMED_OUT


@pytest.mark.parametrize("bad", [[math.nan, 1.0], [1.0], None])
def test_bad_command_while_held_or_timed_out_changes_nothing(bad):
    held = Simulator(SimConfig(params=PARAMS, initial_positions=(0.3, -0.5), wait_for_command=True))
    held.step(10)
    before = snapshot(held)
    with pytest.raises(CommandRejected):
        held.set_command(bad)
    assert snapshot(held) == before and held.command_status == CommandStatus.HELD

    timed_out = _active_sim()
    timed_out.step(1000)
    assert timed_out.command_status == CommandStatus.TIMED_OUT
    before = snapshot(timed_out)
    with pytest.raises(CommandRejected):
        timed_out.set_command(bad)
    assert snapshot(timed_out) == before


def test_command_rejected_is_a_value_error_with_a_reason():
    sim = Simulator()
    with pytest.raises(ValueError, match="2"):
        sim.set_command([1.0])
    with pytest.raises(CommandRejected, match="finite"):
        sim.set_command([math.nan, 0.0])


def test_valid_command_types_are_accepted():
    import array

    sim = Simulator()
    for cmd in ([1.0, 2.0], (1, 2), np.array([1.0, 2.0]), array.array("d", [1.0, 2.0]),
                [np.float32(1.0), np.int64(2)]):
        assert sim.set_command(cmd) == (1.0, 2.0)
        assert sim.last_command == (1.0, 2.0)
        assert all(type(v) is float for v in sim.last_command + sim.applied_effort)


# -------------------------------------------------------------------- clamping


def test_applied_torque_is_clamped_to_effort_limits():
    cfg = SimConfig(params=PARAMS, initial_positions=(0.3, -0.5), effort_limits=(2.0, 3.0),
                    command_timeout=0.0)
    sim = Simulator(cfg)
    assert sim.set_command((10.0, -10.0)) == (2.0, -3.0)
    assert sim.applied_effort == (2.0, -3.0)
    assert sim.last_command == (10.0, -10.0)  # as received
    for cmd in [(1.5, -2.5), (2.0, -3.0), (-2.0, 3.0), (0.0, 0.0)]:
        assert sim.set_command(cmd) == cmd  # within (or at) the limits: unchanged
    assert sim.set_command((-1e300, 1e300)) == (-2.0, 3.0)
    # The motion is driven by the clamped torque: same as commanding the limits directly.
    sim.set_command((10.0, -10.0))
    twin = Simulator(cfg)
    twin.set_command((2.0, -3.0))
    for _ in range(500):
        sim.step()
        twin.step()
        assert (sim.positions, sim.velocities, sim.applied_effort) == (twin.positions, twin.velocities,
                                                                       twin.applied_effort)
    assert sim.positions != cfg.initial_positions


def test_infinite_effort_limits_do_not_clamp():
    sim = Simulator(SimConfig(effort_limits=(math.inf, math.inf)))
    assert sim.set_command((1e6, -1e6)) == (1e6, -1e6)


# --------------------------------------------------------------------- timeout


def _timeout_steps(rate: float, timeout: float) -> int:
    """ceil(timeout · rate) with both read as the decimals they are written as."""
    return math.ceil(Fraction(repr(timeout)) * Fraction(repr(rate)))


@pytest.mark.parametrize("rate,timeout", [(1000.0, 0.5), (3000.0, 0.001), (1000.0, 0.1), (1000.0, 0.3),
                                          (1000.0, 0.0125), (250.0, 0.7), (3000.0, 1.0),
                                          (100.0, 0.07), (3000.0, 0.017)])  # products 7.000…01, 51.000…01
def test_command_timeout_boundary_is_exact(rate, timeout):
    k = _timeout_steps(rate, timeout)
    sim = Simulator(SimConfig(params=PARAMS, physics_rate=rate, command_timeout=timeout,
                              initial_positions=(0.3, -0.5)))
    sim.step(17)
    sim.set_command((1.0, -0.5))
    for i in range(k - 1):
        sim.step()
        assert sim.command_status == CommandStatus.ACTIVE, i
        assert sim.applied_effort == (1.0, -0.5)
    sim.step()  # the k-th step since the command: its torque has been applied k times
    assert sim.command_status == CommandStatus.TIMED_OUT
    assert sim.applied_effort == (0.0, 0.0)
    assert sim.last_command == (1.0, -0.5)
    # A new command restores the torque, with a full new window.
    sim.step(5)
    assert sim.set_command((0.25, 0.5)) == (0.25, 0.5)
    assert sim.command_status == CommandStatus.ACTIVE
    sim.step(k - 1)
    assert sim.command_status == CommandStatus.ACTIVE and sim.applied_effort == (0.25, 0.5)
    sim.step(1)
    assert sim.command_status == CommandStatus.TIMED_OUT and sim.applied_effort == (0.0, 0.0)


@pytest.mark.parametrize("before", [0, 123])
def test_last_applied_effort_is_the_torque_of_the_last_step_taken(before):
    """A timeout that fires at the end of step(n): all n steps used the command, so
    last_applied_effort is the command, while applied_effort (the next step's) is 0."""
    sim = Simulator(SimConfig(params=PARAMS, command_timeout=0.5, effort_limits=(2.0, 5.0),
                              initial_positions=(0.3, -0.5)))
    assert sim.last_applied_effort == (0.0, 0.0)  # no step yet
    sim.step(before)
    assert sim.last_applied_effort == (0.0, 0.0)  # no command: zero torque
    sim.set_command((3.0, -1.0))
    assert sim.applied_effort == (2.0, -1.0)  # clamped, for the next step
    assert sim.last_applied_effort == (0.0, 0.0)  # the last step taken had none
    sim.step(500)  # exactly the timeout: it fires at the end of this call
    assert sim.command_status == CommandStatus.TIMED_OUT
    assert sim.last_applied_effort == (2.0, -1.0)
    assert sim.applied_effort == (0.0, 0.0)
    # The same history step by step: the 500th step still used the command.
    twin = Simulator(SimConfig(params=PARAMS, command_timeout=0.5, effort_limits=(2.0, 5.0),
                               initial_positions=(0.3, -0.5)))
    twin.step(before)
    twin.set_command((3.0, -1.0))
    for _ in range(500):
        twin.step()
        assert twin.last_applied_effort == (2.0, -1.0)
    assert snapshot(twin) == snapshot(sim)
    sim.step(1)  # the first step after the timeout
    assert sim.last_applied_effort == (0.0, 0.0) == sim.applied_effort
    sim.step(0)  # no step: nothing to report
    assert sim.last_applied_effort == (0.0, 0.0)


def test_last_applied_effort_while_held_and_across_reset_and_reconfigure():
    sim = Simulator(SimConfig(params=PARAMS, command_timeout=0.0, wait_for_command=True))
    sim.step(10)
    assert sim.last_applied_effort == (0.0, 0.0) == sim.applied_effort  # brakes on
    sim.set_command((1.5, -0.5))
    sim.step(3)
    assert sim.last_applied_effort == (1.5, -0.5)
    # Both describe different things: the next step's torque changes, the last one's not.
    sim.reconfigure(effort_limits=(1.0, 1.0))
    assert sim.applied_effort == (1.0, -0.5) and sim.last_applied_effort == (1.5, -0.5)
    sim.reset()
    assert sim.applied_effort == (0.0, 0.0) and sim.last_applied_effort == (1.5, -0.5)
    sim.step(1)
    assert sim.last_applied_effort == (0.0, 0.0)  # held again after the reset


def test_timeout_torque_history_matches_the_stepper():
    """The torque is applied for exactly timeout·rate steps, then zero: reproduce the
    trajectory with the stepper directly (bitwise)."""
    cfg = SimConfig(params=PARAMS, initial_positions=(0.3, -0.5), command_timeout=0.5, damping=(0.05, 0.0))
    sim = Simulator(cfg)
    sim.set_command((3.0, -1.0))
    sim.step(900)
    step = make_stepper("rk4", PARAMS, 1e-3, (0.05, 0.0))
    s = (0.3, -0.5, 0.0, 0.0)
    for k in range(900):
        s = step(*s, *((3.0, -1.0) if k < 500 else (0.0, 0.0)))
    assert (*sim.positions, *sim.velocities) == s
    # One step more (or less) of torque would be visible.
    s_off = (0.3, -0.5, 0.0, 0.0)
    for k in range(900):
        s_off = step(*s_off, *((3.0, -1.0) if k < 501 else (0.0, 0.0)))
    assert abs(s_off[0] - s[0]) > 1e-7


def test_newer_command_restarts_the_timeout_clock():
    sim = Simulator(SimConfig(command_timeout=0.5))
    sim.set_command((1.0, 0.0))
    sim.step(300)
    sim.set_command((2.0, 0.0))
    sim.step(499)
    assert sim.command_status == CommandStatus.ACTIVE and sim.applied_effort == (2.0, 0.0)
    sim.step(1)
    assert sim.command_status == CommandStatus.TIMED_OUT


def test_zero_timeout_disables_it():
    sim = Simulator(SimConfig(params=PARAMS, command_timeout=0.0, initial_positions=(0.3, -0.5)))
    sim.set_command((0.5, 0.25))
    sim.step(20_000)
    assert sim.command_status == CommandStatus.ACTIVE
    assert sim.applied_effort == (0.5, 0.25)


def test_no_command_means_zero_torque():
    cfg = SimConfig(params=PARAMS, initial_positions=(0.3, -0.5))
    sim = Simulator(cfg)
    assert sim.command_status == CommandStatus.NONE and sim.last_command is None
    assert sim.applied_effort == (0.0, 0.0)
    sim.step(300)
    ref = Simulator(cfg)
    ref.set_command((0.0, 0.0))
    ref.step(300)
    assert (sim.positions, sim.velocities) == (ref.positions, ref.velocities)
    assert sim.velocities != (0.0, 0.0)  # and it does fall


# ------------------------------------------------------------- wait_for_command


def test_wait_for_command_holds_the_arm_exactly_still_until_the_first_valid_command():
    cfg = SimConfig(params=PARAMS, initial_positions=(0.3, -0.5), initial_velocities=(1.0, -2.0),
                    wait_for_command=True, command_timeout=0.0)
    sim = Simulator(cfg)
    assert sim.command_status == CommandStatus.HELD
    assert sim.positions == (0.3, -0.5) and sim.velocities == (0.0, 0.0)
    assert sim.applied_effort == (0.0, 0.0) and sim.last_command is None
    for n in (1, 10, 989):
        sim.step(n)
        assert sim.positions == (0.3, -0.5) and sim.velocities == (0.0, 0.0)
        assert sim.command_status == CommandStatus.HELD
    assert sim.time_ns == 10**9  # time runs while held
    with pytest.raises(CommandRejected):
        sim.set_command([math.nan, 0.0])
    sim.step(5)
    assert sim.positions == (0.3, -0.5) and sim.command_status == CommandStatus.HELD
    # The first valid command releases the brakes; motion starts from rest.
    sim.set_command((1.0, 0.5))
    assert sim.command_status == CommandStatus.ACTIVE
    traj = []
    for _ in range(500):
        sim.step()
        traj.append((*sim.positions, *sim.velocities))
    ref = rk4_reference(sympy_arm().accel(PARAMS), (0.3, -0.5, 0.0, 0.0), 1e-3, 500, (1.0, 0.5))
    assert np.abs(np.array(traj) - ref[1:]).max() < 1e-9
    assert abs(sim.positions[0] - 0.3) > 1e-2


def test_turning_wait_for_command_on_before_any_command_brakes_a_moving_arm():
    sim = Simulator(SimConfig(params=PARAMS, initial_positions=(0.3, -0.5)))
    sim.step(200)  # falling freely, no command yet
    assert sim.velocities != (0.0, 0.0)
    sim.reconfigure(wait_for_command=True)
    assert sim.command_status == CommandStatus.HELD
    q = sim.positions
    sim.step(300)
    assert sim.positions == q and sim.velocities == (0.0, 0.0)


def test_after_a_timeout_the_arm_is_not_held_again():
    sim = Simulator(SimConfig(params=PARAMS, initial_positions=(0.3, -0.5), wait_for_command=True,
                              command_timeout=0.1))
    sim.set_command((0.0, 0.0))
    sim.step(200)
    assert sim.command_status == CommandStatus.TIMED_OUT
    v = sim.velocities
    sim.step(100)
    assert sim.velocities != v and sim.velocities != (0.0, 0.0)  # falls freely, no brakes


# -------------------------------------------------------------------------- reset


@pytest.mark.parametrize("wait", [False, True])
def test_reset_restores_initial_state_clears_command_and_keeps_time(wait):
    cfg = SimConfig(params=PARAMS, initial_positions=(0.2, 0.1), initial_velocities=(0.5, 0.0),
                    wait_for_command=wait)
    sim = Simulator(cfg)
    sim.step(50)
    sim.set_command((2.0, 1.0))
    sim.step(300)
    t = sim.time_ns
    steps = sim.steps
    assert t > 0 and sim.positions != (0.2, 0.1)
    sim.reset()
    assert sim.positions == (0.2, 0.1)
    assert sim.velocities == ((0.0, 0.0) if wait else (0.5, 0.0))
    assert sim.last_command is None
    assert sim.applied_effort == (0.0, 0.0)
    assert sim.command_status == (CommandStatus.HELD if wait else CommandStatus.NONE)
    assert sim.time_ns == t and sim.steps == steps  # time does not jump back
    sim.step(100)
    assert sim.time_ns == expected_ns(steps + 100, 1000.0) > t
    if wait:  # the hold re-engaged
        assert sim.positions == (0.2, 0.1) and sim.velocities == (0.0, 0.0)
    # After reset the arm evolves like a freshly built one.
    fresh = Simulator(cfg)
    fresh.step(100)
    assert (sim.positions, sim.velocities) == (fresh.positions, fresh.velocities)


def test_command_after_reset_has_a_fresh_timeout_window():
    sim = Simulator(SimConfig(command_timeout=0.5))
    sim.set_command((1.0, 1.0))
    sim.step(400)
    sim.reset()
    sim.step(50)
    sim.set_command((1.0, 1.0))
    sim.step(499)
    assert sim.command_status == CommandStatus.ACTIVE
    sim.step(1)
    assert sim.command_status == CommandStatus.TIMED_OUT


def test_reset_uses_reconfigured_initial_state():
    sim = Simulator(SimConfig(initial_positions=(0.0, 0.0)))
    sim.step(10)
    sim.reconfigure(initial_positions=(1.0, -1.0), initial_velocities=(0.5, 0.5))
    assert sim.positions != (1.0, -1.0)  # takes effect at the next reset
    sim.reset()
    assert sim.positions == (1.0, -1.0) and sim.velocities == (0.5, 0.5)


# -------------------------------------------------------------------- reconfigure


def test_reconfigure_valid_changes_take_effect():
    cfg = SimConfig(params=PARAMS, initial_positions=(0.3, -0.5), effort_limits=(5.0, 5.0),
                    command_timeout=0.0)
    sim = Simulator(cfg)
    sim.set_command((4.0, -4.0))
    sim.step(100)
    sim.reconfigure(effort_limits=(1.0, 2.0))  # re-clamps the command in force at once
    assert sim.applied_effort == (1.0, -2.0) and sim.last_command == (4.0, -4.0)
    sim.reconfigure(damping=(0.5, 0.25), integrator="symplectic_euler")
    assert sim.config.damping == (0.5, 0.25) and sim.config.integrator == "symplectic_euler"
    s = (*sim.positions, *sim.velocities)
    sim.step(200)
    step = make_stepper("symplectic_euler", PARAMS, 1e-3, (0.5, 0.25))
    for _ in range(200):
        s = step(*s, 1.0, -2.0)
    assert (*sim.positions, *sim.velocities) == s
    sim.reconfigure(physics_rate=1000.0)  # unchanged rate: fine
    sim.reconfigure(command_timeout=0.1)  # already older than 0.1 s: times out now
    assert sim.command_status == CommandStatus.TIMED_OUT and sim.applied_effort == (0.0, 0.0)
    new_params = ArmParams(2.0, 1.0, 0.5, 0.5)
    sim.reconfigure(params=new_params, integrator="rk4")
    s = (*sim.positions, *sim.velocities)
    sim.step(10)
    step = make_stepper("rk4", new_params, 1e-3, (0.5, 0.25))
    for _ in range(10):
        s = step(*s, 0.0, 0.0)
    assert (*sim.positions, *sim.velocities) == s


@pytest.mark.parametrize("changes", [
    dict(damping=(-1.0, 0.0)),
    dict(damping=(math.nan, 0.0)),
    dict(integrator="euler"),
    dict(effort_limits=(0.0, 1.0)),
    dict(command_timeout=-1.0),
    dict(command_timeout=math.inf),
    dict(initial_positions=(math.nan, 0.0)),
    dict(initial_velocities=(1.0,)),
    dict(params="heavy"),
    dict(physics_rate=500.0),
    dict(physics_rate=math.nan),
    dict(damping=(0.3, 0.3), integrator="bogus"),  # one valid, one invalid: neither applies
    dict(effort_limits=(1.0, 1.0), command_timeout=-0.5),
    dict(no_such_field=1.0),
])
def test_reconfigure_invalid_changes_nothing(changes):
    sim = _active_sim(command_timeout=0.5)
    twin = _active_sim(command_timeout=0.5)
    before = snapshot(sim)
    with pytest.raises((ValueError, TypeError)):
        sim.reconfigure(**changes)
    assert snapshot(sim) == before
    assert_same_future(sim, twin, n=400)


def test_physics_rate_change_is_refused_with_a_reason():
    sim = Simulator()
    with pytest.raises(ValueError, match="physics_rate"):
        sim.reconfigure(physics_rate=2000.0)
    assert sim.config.physics_rate == 1000.0
    with pytest.raises(ValueError, match="physics_rate cannot change at run time"):
        sim.reconfigure(SimConfig(physics_rate=2000.0))
    assert sim.config.physics_rate == 1000.0


def test_reconfigure_with_a_whole_config_equals_the_keyword_form():
    a, b = _active_sim(command_timeout=0.5), _active_sim(command_timeout=0.5)
    new = replace(a.config, params=ArmParams(2.0, 1.0, 0.5, 0.5), damping=(0.2, 0.1),
                  effort_limits=(1.0, 1.0), integrator="symplectic_euler", initial_positions=(1.0, 0.0))
    a.reconfigure(new)
    b.reconfigure(params=new.params, damping=new.damping, effort_limits=new.effort_limits,
                  integrator=new.integrator, initial_positions=new.initial_positions)
    assert a.config == b.config == new
    assert snapshot(a) == snapshot(b)
    assert_same_future(a, b, n=300)


@pytest.mark.parametrize("args, kwargs", [
    ((SimConfig(),), dict(damping=(0.1, 0.1))),  # both forms at once
    (("rk4",), {}),  # not a SimConfig
    ((dict(integrator="rk4"),), {}),
])
def test_reconfigure_refuses_anything_but_a_config_or_fields(args, kwargs):
    sim, twin = _active_sim(), _active_sim()
    before = snapshot(sim)
    with pytest.raises(TypeError):
        sim.reconfigure(*args, **kwargs)
    assert snapshot(sim) == before
    assert_same_future(sim, twin, n=100)


# ----------------------------------------------------------------------- SimConfig

BAD_CONFIG = [
    ("physics_rate", 0.0), ("physics_rate", -1000.0), ("physics_rate", math.nan), ("physics_rate", math.inf),
    ("integrator", "euler"), ("integrator", ""), ("integrator", None),
    ("initial_positions", (1.0,)), ("initial_positions", (1.0, 2.0, 3.0)),
    ("initial_positions", (math.nan, 0.0)),
    ("initial_positions", (0.0, math.inf)), ("initial_positions", None), ("initial_positions", ("a", "b")),
    ("initial_velocities", (0.0, -math.inf)), ("initial_velocities", ()),
    ("damping", (-0.1, 0.0)), ("damping", (0.0, math.nan)), ("damping", (math.inf, 0.0)), ("damping", (1.0,)),
    ("effort_limits", (0.0, 1.0)), ("effort_limits", (1.0, -1.0)), ("effort_limits", (math.nan, 1.0)),
    ("effort_limits", (1.0, 2.0, 3.0)),
    ("command_timeout", -0.1), ("command_timeout", math.nan), ("command_timeout", math.inf),
    ("params", None), ("params", (1.0, 1.0, 1.0, 1.0)),
]
BAD_CONFIG += [
    ("physics_rate", "fast"), ("physics_rate", None), ("physics_rate", True), ("command_timeout", "long"),
    ("command_timeout", None), ("initial_positions", "12"), ("wait_for_command", "no"),
]


@pytest.mark.parametrize("field,value", BAD_CONFIG)
def test_simconfig_rejects_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        SimConfig(**{field: value})


def test_simconfig_defaults_normalisation_and_frozen():
    c = SimConfig()
    assert (c.physics_rate, c.integrator, c.command_timeout, c.wait_for_command) == (
        1000.0, "rk4", 0.5, False)
    assert c.dt == 1e-3
    assert set(INTEGRATORS) >= {c.integrator}
    c = SimConfig(physics_rate=500, initial_positions=[1, 2], damping=np.array([0.1, 0.2]),
                  effort_limits=(math.inf, 3))
    assert c.physics_rate == 500.0 and type(c.physics_rate) is float
    assert c.initial_positions == (1.0, 2.0) and type(c.initial_positions) is tuple
    assert c.damping == (0.1, 0.2) and c.effort_limits == (math.inf, 3.0)
    assert SimConfig(command_timeout=0.0).command_timeout == 0.0
    with pytest.raises(FrozenInstanceError):
        c.physics_rate = 10.0


# ------------------------------------------------- motion vs independent reference


@pytest.fixture(scope="module")
def motion_case():
    cfg = SimConfig(params=PARAMS, physics_rate=1000.0, initial_positions=(0.3, -0.5),
                    initial_velocities=(0.4, -0.2), damping=(0.05, 0.02), effort_limits=(5.0, 2.0),
                    command_timeout=0.75)
    sim = Simulator(cfg)
    sim.set_command((7.0, -1.0))  # clamped to (5, −1); times out after 750 steps
    traj = []
    for _ in range(2000):
        sim.step()
        traj.append((*sim.positions, *sim.velocities))

    def torque(k):
        return (5.0, -1.0) if k < 750 else (0.0, 0.0)

    return cfg, sim, np.array(traj), torque


def test_simulator_motion_matches_textbook_rk4_over_sympy_dynamics(motion_case):
    cfg, _, traj, torque = motion_case
    ref = rk4_reference(sympy_arm().accel(PARAMS), (0.3, -0.5, 0.4, -0.2), 1e-3, 2000, torque, cfg.damping)
    assert np.abs(traj[:, :2] - ref[1:, :2]).max() < 1e-10  # rad
    assert np.abs(traj[:, 2:] - ref[1:, 2:]).max() < 1e-9  # rad/s
    assert np.ptp(traj[:, 0]) > 0.5  # a real motion, not a comparison of two resting arms


def test_simulator_motion_matches_textbook_rk4_over_pinocchio_aba(motion_case):
    cfg, _, traj, torque = motion_case
    ref = rk4_reference(PinocchioArm(PARAMS).accel(), (0.3, -0.5, 0.4, -0.2), 1e-3, 2000, torque, cfg.damping)
    assert np.abs(traj[:, :2] - ref[1:, :2]).max() < 1e-10
    assert np.abs(traj[:, 2:] - ref[1:, 2:]).max() < 1e-9


def test_symplectic_simulator_tracks_the_reference_to_first_order():
    errors = []
    for rate in (1000.0, 2000.0):
        sim = Simulator(SimConfig(params=PARAMS, physics_rate=rate, integrator="symplectic_euler",
                                  initial_positions=(0.3, -0.5), command_timeout=0.0))
        sim.set_command((1.0, 0.5))
        sim.step(round(rate))  # 1 s
        ref = rk4_reference(sympy_arm().accel(PARAMS), (0.3, -0.5, 0.0, 0.0), 1e-3, 1000, (1.0, 0.5))[-1]
        errors.append(np.abs(np.array(sim.positions) - ref[:2]).max())
    assert errors[0] < 0.05
    assert 1.6 < errors[0] / errors[1] < 2.4


def test_energy_method_matches_oracle(motion_case):
    _, sim, _, _ = motion_case
    T, V = sim.energy()
    oT, oV = PinocchioArm(PARAMS).energy(np.array(sim.positions), np.array(sim.velocities))
    assert math.isclose(T, oT, rel_tol=1e-12, abs_tol=1e-12)
    assert math.isclose(V, oV, rel_tol=1e-12, abs_tol=1e-12)
    assert (T, V) == energy(sim.positions, sim.velocities, PARAMS)
