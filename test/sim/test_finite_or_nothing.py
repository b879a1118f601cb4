"""Finite or nothing: the Simulator never keeps a non-finite or absurd state.

A step whose result is not finite, or moves faster than MAX_SPEED, is refused whole: state
and time stay at the last good values, the fault names the command and parameters, and
nothing steps until reset(). Extreme but valid parameters either simulate with finite
results or are refused by SimConfig with a sentence naming a parameter. No ROS here.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from oracles import closed_form_accel, rk4_reference
from twor_sim.model.dynamics import ArmParams
from twor_sim.model.integrators import make_stepper, run_steps
from twor_sim.sim.pacing import PublishSchedule
from twor_sim.sim.simulation import (
    MAX_SPEED,
    CommandStatus,
    SimConfig,
    Simulator,
    StateDiverged,
)
from twor_sim.validation import InvalidValue

X0 = (0.3, -0.5)
UNLIMITED = (math.inf, math.inf)


def state(sim: Simulator) -> tuple:
    return (*sim.positions, *sim.velocities, sim.steps, sim.time_ns, sim.last_applied_effort)


def finite_and_plausible(sim: Simulator) -> bool:
    q1, q2, v1, v2 = (*sim.positions, *sim.velocities)
    return all(math.isfinite(x) for x in (q1, q2, v1, v2)) and max(abs(v1), abs(v2)) <= MAX_SPEED


@pytest.mark.parametrize("integrator", ["rk4", "symplectic_euler"])
@pytest.mark.parametrize("torque", [1e300, -1e308, 1e200, 1e12], ids=["1e300", "-1e308", "1e200", "1e12"])
def test_an_overflowing_command_is_refused_and_the_last_good_state_kept(integrator, torque):
    sim = Simulator(SimConfig(initial_positions=X0, effort_limits=UNLIMITED, command_timeout=0.0,
                              integrator=integrator))
    sim.set_command((1.0, 0.0))
    sim.step(50)
    good = state(sim)
    sim.set_command((torque, 0.0))
    with pytest.raises(StateDiverged) as err:
        sim.step(10)
    assert state(sim) == good  # the chunk was refused whole: state, time, last torque
    assert finite_and_plausible(sim)
    reason = str(err.value)
    assert sim.fault == reason
    # The reason names what led there: the command, the limits and the model.
    for words in [f"command [{torque:.6g}, 0]", "effort_limits [inf, inf]", "masses [1, 1]",
                  "lengths [1, 1]", "gravity 9.81", f"integrator {integrator}", "physics_rate 1000",
                  "t = 0.050000 s"]:
        assert words in reason, (words, reason)
    # No more stepping until reset, whatever the command.
    sim.set_command((0.0, 0.0))
    for n in (1, 100):
        with pytest.raises(StateDiverged, match="not stepping until reset"):
            sim.step(n)
        assert state(sim)[:4] == good[:4] and sim.steps == good[4]
    with pytest.raises(StateDiverged):
        sim.step(0)


def test_reset_clears_the_fault_and_the_arm_moves_as_the_reference_again():
    sim = Simulator(SimConfig(initial_positions=X0, effort_limits=UNLIMITED, command_timeout=0.0))
    sim.step(7)
    sim.set_command((1e300, 1e300))
    with pytest.raises(StateDiverged):
        sim.step(1)
    t_fault = sim.time_ns
    sim.reset()
    assert sim.fault is None and sim.command_status == CommandStatus.NONE
    assert sim.positions == X0 and sim.velocities == (0.0, 0.0)
    assert sim.time_ns == t_fault  # time keeps running (stamps stay monotonic)
    sim.set_command((2.0, -1.0))
    sim.step(500)
    ref = rk4_reference(closed_form_accel(1.0, 1.0, 1.0, 1.0, 9.81), (*X0, 0.0, 0.0), 1e-3, 500,
                        torque=(2.0, -1.0))
    assert np.max(np.abs(np.array([*sim.positions, *sim.velocities]) - ref[-1])) < 1e-9


def test_a_speed_past_the_limit_is_refused_even_when_finite():
    """|θ̇| > MAX_SPEED is not physics: a finite but absurd state is refused too. The
    weightless stretched arm spins at exactly MAX_SPEED (kept); τ = M (a, 0) speeds up
    joint 1 alone, and the first step past the limit is refused though finite."""
    p = ArmParams(1.0, 1.0, 1.0, 1.0, g=0.0)
    cfg = SimConfig(params=p, initial_velocities=(MAX_SPEED, 0.0), effort_limits=UNLIMITED,
                    command_timeout=0.0)
    sim = Simulator(cfg)
    sim.step(100)
    assert sim.velocities == (MAX_SPEED, 0.0) and sim.fault is None
    tau = (5e3, 2e3)  # M(θ2 = 0) = [[5, 2], [2, 1]]: θ̈ = (1000, 0)
    nxt = make_stepper("rk4", p, cfg.dt)(*sim.positions, *sim.velocities, *tau)
    assert all(math.isfinite(x) for x in nxt) and nxt[2] == pytest.approx(MAX_SPEED + 1.0)
    good = state(sim)
    sim.set_command(tau)
    with pytest.raises(StateDiverged, match=r"more than 1e\+06 rad/s or not finite"):
        sim.step(1)
    assert state(sim) == good


def test_a_step_call_is_all_or_nothing():
    """step(20) crosses a command timeout at 10 steps: the first chunk (under the command)
    is fine, the second (zero torque) diverges (a stepper that returns NaN at its 15th
    call). Nothing of the call is kept: state, time and command status (not timed out)
    are those before it, and the fault reports the whole call."""
    sim = Simulator(SimConfig(initial_positions=X0, command_timeout=0.01))
    sim.set_command((1.0, 0.5))
    before = (*state(sim), sim.command_status, sim.applied_effort, sim.last_command)
    run, calls = sim._run_steps, []

    def inner(*args):  # one step
        return run(1, *args)

    def failing(*args):
        calls.append(args)
        return (math.nan,) * 4 if len(calls) == 15 else inner(*args)

    sim._run_steps = run_steps(failing)
    with pytest.raises(StateDiverged, match=r"in the 20 step\(s\) after t = 0.000000 s"):
        sim.step(20)
    assert len(calls) == 20 and calls[9][4:] == (1.0, 0.5) and calls[10][4:] == (0.0, 0.0)
    assert (*state(sim), sim.command_status, sim.applied_effort, sim.last_command) == before
    assert sim.command_status == CommandStatus.ACTIVE
    sim.reset()
    sim._run_steps = run
    sim.step(20)  # and after the reset it runs
    assert sim.steps == 20 and finite_and_plausible(sim)


def test_initial_velocities_past_the_speed_limit_are_refused():
    with pytest.raises(InvalidValue, match=r"initial_velocities must be at most 1e\+06 rad/s"):
        SimConfig(initial_velocities=(2e6, 0.0))
    SimConfig(initial_velocities=(1e6, -1e6))  # the limit itself is fine


# ------------------------------------------------------------ extreme parameters

LENGTHS = [1e-6, 1.0, 1e6]
MASSES = [1e-9, 1.0]
GRAVITY = [0.0, 9.81, -1e6, 1e6]
RATES = [1.0, 1000.0, 1e6]


def _extreme_configs():
    for l1, l2, m1, m2, g, rate, integrator, b in itertools.product(
            LENGTHS, LENGTHS, MASSES, MASSES, GRAVITY, RATES, ["rk4", "symplectic_euler"], [0.0, 1.0]):
        yield dict(params=ArmParams(m1, m2, l1, l2, g), physics_rate=rate, integrator=integrator,
                   damping=(b, b), initial_positions=X0, command_timeout=0.0)


def test_every_extreme_configuration_is_refused_with_a_sentence_or_simulates_finitely():
    """Lengths 1e-6 .. 1e6, masses 1e-9, gravity ±1e6, rates 1 .. 1e6, with and without
    damping (1728 combinations): SimConfig refuses with a sentence naming a parameter, or
    2000 steps of free motion stay finite and plausible; under a torque of 1 N·m they stay
    finite or the step is refused with StateDiverged (the kept state finite)."""
    accepted = refused = diverged = 0
    for kwargs in _extreme_configs():
        try:
            cfg = SimConfig(**kwargs)
        except InvalidValue as e:
            refused += 1
            assert e.field in ("physics_rate", "masses", "lengths")
            assert str(e).startswith(f"{e.field} must be "), str(e)
            continue
        accepted += 1
        sim = Simulator(cfg)
        sim.step(2000)  # free motion never diverges in an accepted configuration
        assert finite_and_plausible(sim), kwargs
        sim.set_command((1.0, -1.0))
        try:
            sim.step(2000)
        except StateDiverged:
            diverged += 1  # e.g. 1 N·m on a 1e-6 m arm of 1e-9 kg: refused, said why
        assert finite_and_plausible(sim), kwargs
    assert accepted > 100 and refused > 100, (accepted, refused, diverged)


@pytest.mark.parametrize("kwargs, field, words", [
    (dict(params=ArmParams(1.0, 1.0, 1e-6, 1e-6)), "physics_rate", "must be at least"),
    (dict(params=ArmParams(1.0, 1.0, 1.0, 1.0, g=1e6)), "physics_rate", "gravity 1e+06"),
    (dict(physics_rate=1.0), "physics_rate", "(got 1)"),
    (dict(params=ArmParams(1.0, 1.0, 1e-6, 1e6)), "lengths", "numerically singular"),
    (dict(params=ArmParams(1e-9, 1.0, 1.0, 1.0)), "masses", "numerically singular"),
    (dict(damping=(1e4, 0.0)), "physics_rate", "damping [10000, 0]"),
])
def test_an_unstable_or_singular_configuration_is_refused_naming_the_parameter(kwargs, field, words):
    with pytest.raises(InvalidValue) as err:
        SimConfig(**kwargs)
    assert err.value.field == field and words in str(err.value), str(err.value)
    assert err.value.as_parameter().startswith(f"parameter '{field}' must be")


@pytest.mark.parametrize("kwargs", [
    dict(params=ArmParams(1.0, 1.0, 1e6, 1e6), physics_rate=1.0),  # a huge slow arm at 1 Hz
    dict(params=ArmParams(1e-9, 1e-9, 1.0, 1.0)),  # featherweight: same motion under gravity
    dict(params=ArmParams(1.0, 1.0, 1e-6, 1e-6), physics_rate=1e6),  # tiny, stepped finely enough
    dict(params=ArmParams(1.0, 1.0, 1.0, 1.0, g=1e6), physics_rate=1e6),
], ids=["long-1Hz", "light", "short-1MHz", "g1e6-1MHz"])
def test_extreme_but_valid_configurations_match_the_reference(kwargs):
    cfg = SimConfig(initial_positions=X0, command_timeout=0.0, **kwargs)
    p = cfg.params
    n = 2000
    sim = Simulator(cfg)
    sim.step(n)
    ref = rk4_reference(closed_form_accel(p.m1, p.m2, p.l1, p.l2, p.g), (*X0, 0.0, 0.0), cfg.dt, n)
    scale = 1.0 + float(np.max(np.abs(ref[-1])))
    assert np.max(np.abs(np.array([*sim.positions, *sim.velocities]) - ref[-1])) < 1e-9 * scale



def test_a_fault_after_a_sample_boundary_goes_back_to_it_so_time_stays_on_a_boundary():
    """Simulator.run across sample boundaries (the loop: each one published): a fault in a
    later segment restores the state and time of the last boundary reached, not of the
    call's start nor of the failing segment's."""
    sim = Simulator(SimConfig(initial_positions=X0, effort_limits=UNLIMITED, command_timeout=0.0),
                    schedule=PublishSchedule(1000.0, 25.0))  # a boundary every 40 steps
    sim.set_command((1.0, 0.0))
    seen = []

    def on_boundary():
        seen.append(state(sim))
        if len(seen) == 1:
            sim.set_command((1e300, 0.0))  # the next segment diverges

    with pytest.raises(StateDiverged):
        sim.run(70, on_boundary)
    boundary = seen[0]
    assert boundary[4] == 40 and state(sim) == boundary and sim.time_ns == boundary[5]
    sim.reset()  # (a call without boundaries is all or nothing on its own)
    sim.step(5)
    here = state(sim)
    sim.set_command((1e300, 0.0))
    with pytest.raises(StateDiverged):
        sim.step(5)
    assert state(sim) == here
