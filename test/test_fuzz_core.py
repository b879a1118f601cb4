"""Property-based fuzzing of the Simulator alone (no ROS): any sequence of commands (any
value), steps, reconfigurations and resets. Whatever happens, the state is finite and
plausible, time never goes back, a bad command raises with a reason and changes nothing,
and a fault means StateDiverged until reset."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from twor_sim.model.dynamics import ArmParams
from twor_sim.sim.simulation import MAX_SPEED, CommandRejected, SimConfig, Simulator, StateDiverged
from twor_sim.validation import InvalidValue

SPECIAL = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 1e300, 0.0]
ANY = st.one_of(st.sampled_from(SPECIAL), st.floats(allow_nan=True, allow_infinity=True), st.floats(-50, 50))
VALUES = st.one_of(st.lists(ANY, max_size=4), st.none(), st.text(max_size=3), ANY,
                   st.lists(st.one_of(st.booleans(), st.text(max_size=2), st.none()), min_size=2, max_size=2))
POSITIVE = st.one_of(st.floats(1e-3, 1e3), st.sampled_from([1e-9, 1e-6, 1e6, 1e9, math.inf, 0.0, -1.0]))

OPS = st.lists(st.one_of(
    st.tuples(st.just("command"), VALUES),
    st.tuples(st.just("step"), st.integers(0, 3000)),
    st.tuples(st.just("reset"), st.none()),
    st.tuples(st.just("limits"), st.tuples(POSITIVE, POSITIVE)),
    st.tuples(st.just("arm"), st.tuples(POSITIVE, POSITIVE, POSITIVE, POSITIVE, st.floats(-2e3, 2e3))),
    st.tuples(st.just("damping"), st.tuples(POSITIVE, POSITIVE)),
    st.tuples(st.just("integrator"), st.sampled_from(["rk4", "symplectic_euler", "euler"])),
), max_size=25)


def plausible(sim: Simulator) -> bool:
    x = (*sim.positions, *sim.velocities)
    return all(math.isfinite(v) for v in x) and max(abs(v) for v in x[2:]) <= MAX_SPEED


@settings(max_examples=300, deadline=None, database=None)
@given(ops=OPS)
def test_any_sequence_keeps_the_simulator_finite_and_consistent(ops):
    sim = Simulator(SimConfig(initial_positions=(0.3, -0.5), command_timeout=0.05))
    for op, arg in ops:
        before = (sim.positions, sim.velocities, sim.steps, sim.last_command, sim.config, sim.fault)
        if op == "command":
            try:
                sim.set_command(arg)
            except CommandRejected as e:
                assert str(e).strip()  # a reason
                assert (sim.positions, sim.velocities, sim.steps, sim.last_command, sim.config,
                        sim.fault) == before
        elif op == "step":
            faulted = sim.fault is not None
            try:
                sim.step(arg)
            except StateDiverged as e:
                assert sim.fault and sim.fault in str(e)
                assert sim.steps <= before[2] + arg
                if faulted:
                    assert sim.steps == before[2] and sim.positions == before[0]
            else:
                assert not faulted and sim.steps == before[2] + arg
        elif op == "reset":
            sim.reset()
            assert sim.fault is None and sim.positions == (0.3, -0.5)
        else:
            changes = {"limits": lambda a: dict(effort_limits=a),
                       "arm": lambda a: dict(params=ArmParams(*a)),
                       "damping": lambda a: dict(damping=a),
                       "integrator": lambda a: dict(integrator=a)}[op]
            try:
                sim.reconfigure(**changes(arg))
            except ValueError as e:  # InvalidValue (SimConfig, ArmParams): names the field
                assert isinstance(e, InvalidValue) and e.field and e.problem
                assert sim.config == before[4]
        assert plausible(sim), (op, arg)
        assert sim.steps >= before[2]


CONTROL_VALUE = st.one_of(st.sampled_from(SPECIAL + [-1e308, 1.7976931348623157e308]), ANY)


@settings(max_examples=500, deadline=None, database=None)
@given(names=st.lists(st.sampled_from(["joint1", "joint2", "x", ""]), max_size=4),
       pos=st.lists(CONTROL_VALUE, max_size=4), vel=st.lists(CONTROL_VALUE, max_size=4),
       kp=st.tuples(st.floats(0, 1e3), st.floats(0, 1e3)), kd=st.tuples(st.floats(0, 1e3), st.floats(0, 1e3)),
       ff=st.tuples(CONTROL_VALUE, CONTROL_VALUE))
def test_the_control_law_answers_finite_or_refuses_with_a_reason(names, pos, vel, kp, kd, ff):
    """Any JointState arrays and feed-forward: a finite command, or Rejected with a reason
    (never another exception: the node would die of it; 1e308 + 1e308 once did in cos)."""
    from twor_sim.control.gravity_compensation import (
        GravityCompensationConfig,
        gravity_compensation_effort,
        validate_feedforward,
    )
    from twor_sim.control.joints import Rejected, match_joints

    cfg = GravityCompensationConfig(ArmParams(1.0, 1.0, 1.0, 1.0), kp=kp, kd=kd, target_positions=(0.1, 0.2))
    try:
        q, dq = match_joints(cfg.joint_names, names, pos, vel)
        tau = gravity_compensation_effort(cfg, q, dq, validate_feedforward(ff))
    except Rejected as e:
        assert str(e).strip()
    else:
        assert all(math.isfinite(t) for t in tau)


@settings(max_examples=300, deadline=None, database=None)
@given(q=st.tuples(CONTROL_VALUE, CONTROL_VALUE), dq=st.tuples(CONTROL_VALUE, CONTROL_VALUE),
       desired=st.tuples(*[st.tuples(CONTROL_VALUE, CONTROL_VALUE)] * 3))
def test_computed_torque_answers_finite_or_refuses_with_a_reason(q, dq, desired):
    """The computed-torque law on any state (match_joints lets only finite ones through,
    but 1e308 + 1e308 overflows inside cos): finite and clamped, or Rejected."""
    from twor_sim.control.computed_torque import ComputedTorqueConfig, computed_torque
    from twor_sim.control.joints import Rejected
    from twor_sim.control.trajectory_follower import Desired

    if not all(math.isfinite(x) for x in (*q, *dq)):
        return  # (refused before: match_joints)
    cfg = ComputedTorqueConfig(ArmParams(1.0, 1.0, 1.0, 1.0))
    try:
        out = computed_torque(cfg, q, dq, Desired(*desired))
    except Rejected as e:
        assert str(e).strip()
    else:
        assert all(math.isfinite(t) and abs(t) <= 100.0 for t in out.effort)
