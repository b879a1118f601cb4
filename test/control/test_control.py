"""twor_sim.control.laws (no ROS): the control laws against independent oracles, joint matching by
name, feed-forward validation and staleness, configuration validation, the computed-torque
controller's memory (trajectory, integral).

G(θ) and the inverse dynamics come from the Pinocchio model of the arm (test/oracles.py:
computeGeneralizedGravity, RNEA), never from twor_sim.model.dynamics, so a wrong sign, index or
mass in a law shows up here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from oracles import PinocchioArm, expected_effort
from twor_sim.control.laws import (
    ComputedTorqueConfig,
    ComputedTorqueController,
    ControlConfig,
    ErrorIntegral,
    FeedforwardHold,
    Rejected,
    computed_torque,
    control_effort,
    match_joints,
    validate_feedforward,
)
from twor_sim.control.trajectory import Desired, InvalidTrajectory, Trajectory
from twor_sim.model.dynamics import ArmParams, gravity
from twor_sim.validation import InvalidValue

P = ArmParams(1.0, 1.0, 1.0, 1.0)
ODD = ArmParams(0.7, 2.3, 1.4, 0.6, g=-4.2)  # distinct values: swapped masses/lengths show up
NAN, INF = float("nan"), float("inf")


def rng_states(n=30, seed=7):
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (n, 2)), rng.uniform(-3.0, 3.0, (n, 2))


# ------------------------------------------------------------------------- control law


@pytest.mark.parametrize("p", [P, ODD])
def test_pure_compensation_is_the_oracle_gravity(p):
    pin = PinocchioArm(p)
    cfg = ControlConfig(p)
    for q, dq in zip(*rng_states()):
        tau = control_effort(cfg, tuple(q), tuple(dq))
        np.testing.assert_allclose(tau, pin.gravity(q), rtol=0, atol=1e-12 * max(1.0, abs(p.g) * 10))


def test_pure_compensation_is_bitwise_the_dynamics_gravity():
    """Zero gains, no feed-forward: exactly G(θ) as twor_sim.model.dynamics computes it (so the
    simulator's θ̈ = M⁻¹(τ − G) is zero up to one rounding)."""
    cfg = ControlConfig(ODD)
    for q, dq in zip(*rng_states()):
        assert control_effort(cfg, tuple(q), tuple(dq)) == tuple(gravity(q, ODD))


@pytest.mark.parametrize("p", [P, ODD])
def test_pd_and_feedforward_terms(p):
    kp, kd, target, ff = (30.0, 12.0), (4.0, 1.5), (0.4, -1.2), (0.7, -0.3)
    cfg = ControlConfig(p, kp=kp, kd=kd, target_positions=target)
    for q, dq in zip(*rng_states()):
        expected = expected_effort(p, q, dq, kp, kd, target, ff)
        np.testing.assert_allclose(control_effort(cfg, tuple(q), tuple(dq), ff), expected,
                                   rtol=1e-13, atol=1e-12)


def test_no_target_means_no_position_term_even_with_kp():
    cfg = ControlConfig(P, kp=(100.0, 100.0))
    q = (0.3, -0.5)
    assert control_effort(cfg, q, (0.0, 0.0)) == control_effort(ControlConfig(P), q, (0.0, 0.0))


def test_missing_velocity_is_fine_without_kd_and_rejected_with_kd():
    q = (0.3, -0.5)
    assert control_effort(ControlConfig(P), q, None) == tuple(gravity(q, P))
    with pytest.raises(Rejected, match="no velocities.*kd"):
        control_effort(ControlConfig(P, kd=(1.0, 0.0)), q, None)


def test_non_finite_result_is_rejected():
    cfg = ControlConfig(P, kp=(1e308, 1e308), target_positions=(1e10, 0.0))
    with pytest.raises(Rejected, match="not finite"):
        control_effort(cfg, (-1e10, 0.0), (0.0, 0.0))


# ------------------------------------------------------------------------ joint matching


def test_match_by_name_in_any_order_with_extra_joints():
    names = ["gripper", "joint2", "joint1"]
    q, dq = match_joints(("joint1", "joint2"), names, [9.0, -0.5, 0.3], [8.0, 2.0, 1.0])
    assert q == (0.3, -0.5) and dq == (1.0, 2.0)


def test_match_with_custom_names_and_empty_velocity():
    q, dq = match_joints(("elbow", "shoulder"), ["shoulder", "elbow"], [1.0, 2.0], [])
    assert q == (2.0, 1.0) and dq is None


@pytest.mark.parametrize("names, pos, vel, reason", [
    (["joint1"], [0.0], [0.0], "joint 'joint2' is missing"),
    ([], [], [], "joint 'joint1' is missing"),
    (["joint1", "joint2", "joint2"], [0.0, 0.0, 0.0], [], "joint 'joint2' appears 2 times"),
    (["joint1", "joint2"], [0.0], [0.0, 0.0], "2 names but 1 positions"),
    (["joint1", "joint2"], [0.0, 0.0], [0.0], "2 names but 1 velocities"),
    (["joint1", "joint2"], [0.0, NAN], [0.0, 0.0], "position of joint 'joint2' is nan"),
    (["joint1", "joint2"], [INF, 0.0], [], "position of joint 'joint1' is inf"),
    (["joint1", "joint2"], [0.0, 0.0], [NAN, 0.0], "velocity of joint 'joint1' is nan"),
])
def test_bad_joint_states_are_rejected_with_a_reason(names, pos, vel, reason):
    with pytest.raises(Rejected) as e:
        match_joints(("joint1", "joint2"), names, pos, vel)
    assert reason in str(e.value)


def test_nan_in_an_unused_joint_is_ignored():
    q, dq = match_joints(("joint1", "joint2"), ["joint1", "joint2", "x"], [0.1, 0.2, NAN], [0.0, 0.0, NAN])
    assert q == (0.1, 0.2) and dq == (0.0, 0.0)


# --------------------------------------------------------------------------- feed-forward


@pytest.mark.parametrize("bad, reason", [
    ([], "got 0"), ([1.0], "got 1"), ([1.0, 2.0, 3.0], "got 3"),
    ([NAN, 0.0], "finite"), ([0.0, -INF], "finite"), (None, "list of 2"), (["a", 1.0], "numbers"),
])
def test_bad_feedforward_is_rejected(bad, reason):
    with pytest.raises(Rejected, match=reason):
        validate_feedforward(bad)


def test_feedforward_hold_ages_in_measurement_time():
    ff, timeout = FeedforwardHold(), 500_000_000
    assert ff.value_at(0, timeout) == (0.0, 0.0) and not ff.active
    ff.set((1.0, -2.0), now_ns=1_000_000_000)
    assert ff.value_at(1_000_000_000, timeout) == (1.0, -2.0)
    assert ff.value_at(1_500_000_000, timeout) == (1.0, -2.0)  # exactly at the timeout: in force
    assert ff.value_at(1_500_000_001, timeout) == (0.0, 0.0)  # older: dropped, and stays dropped
    assert not ff.active and ff.value_at(1_000_000_000, timeout) == (0.0, 0.0)
    ff.set((3.0, 4.0), now_ns=2_000_000_000)
    assert ff.value_at(2_400_000_000, timeout) == (3.0, 4.0)


def test_feedforward_before_any_measurement_is_fresh_at_the_first_one():
    ff = FeedforwardHold()
    ff.set((1.0, 1.0), now_ns=None)
    assert ff.value_at(7_000_000_000, 100) == (1.0, 1.0)
    assert ff.value_at(7_000_000_100, 100) == (1.0, 1.0)
    assert ff.value_at(7_000_000_101, 100) == (0.0, 0.0)


def test_feedforward_dropped_when_time_jumps_back_and_kept_forever_with_timeout_zero():
    ff = FeedforwardHold()
    ff.set((1.0, 1.0), now_ns=5_000)
    assert ff.value_at(4_999, 0) == (0.0, 0.0)  # a new time base: dropped even with no timeout
    ff.set((2.0, 2.0), now_ns=5_000)
    assert ff.value_at(10**18, 0) == (2.0, 2.0)


# --------------------------------------------------------------------------- configuration


@pytest.mark.parametrize("kwargs, reason", [
    (dict(kp=(-1.0, 0.0)), "'kp' must be >= 0"),
    (dict(kd=(0.0, NAN)), "'kd' must be finite"),
    (dict(kp=(1.0,)), "'kp' must have exactly 2 values"),
    (dict(target_positions=(0.1, 0.2, 0.3)), "'target_positions' must have exactly 2 values"),
    (dict(target_positions=(INF, 0.0)), "'target_positions' must be finite"),
    (dict(feedforward_timeout=-1.0), "'feedforward_timeout' must be finite and >= 0"),
    (dict(joint_names=("a", "a")), "'joint_names' must be 2 distinct"),
    (dict(joint_names=("a", "")), "'joint_names' must be 2 distinct"),
])
def test_config_validation_names_the_parameter(kwargs, reason):
    with pytest.raises(InvalidValue) as e:  # a ValueError the node phrases as its parameter's
        ControlConfig(P, **kwargs)
    assert reason in e.value.as_parameter()


def test_config_normalises_values():
    cfg = ControlConfig(P, kp=[1, 2], target_positions=[], feedforward_timeout=1)
    assert cfg.kp == (1.0, 2.0) and cfg.target_positions is None and cfg.feedforward_timeout == 1.0
    assert math.isclose(ControlConfig(P, target_positions=[0, 1]).target_positions[1], 1.0)
    with pytest.raises(ValueError, match="ArmParams"):
        ControlConfig((1.0, 1.0, 1.0, 1.0))


# ------------------------------------------------------------------- computed torque


def random_desired(rng):
    return Desired(*(tuple(float(x) for x in rng.uniform(-2.0, 2.0, 2)) for _ in range(3)))


@pytest.mark.parametrize("p", [P, ODD])
def test_computed_torque_is_rnea_of_the_reference_acceleration(p):
    """τ = RNEA(θ, θ̇, a_ref) with a_ref = θ̈_d + Kp e + Ki ∫e + Kd ė, and the feed-forward
    RNEA(θ, θ̇, θ̈_d), on random states, gains and desired states (no limits)."""
    pin = PinocchioArm(p)
    rng = np.random.default_rng(11)
    for q, dq in zip(*rng_states(40, seed=3)):
        kp, kd, ki = (tuple(float(x) for x in rng.uniform(0.0, 150.0, 2)) for _ in range(3))
        cfg = ComputedTorqueConfig(p, kp=kp, kd=kd, ki=ki, effort_limits=(INF, INF))
        des = random_desired(rng)
        integral = tuple(float(x) for x in rng.uniform(-0.1, 0.1, 2))
        out = computed_torque(cfg, tuple(q), tuple(dq), des, integral)
        e, de = np.subtract(des.positions, q), np.subtract(des.velocities, dq)
        a_ref = np.add(des.accelerations, kp * e + np.multiply(ki, integral) + kd * de)
        scale = max(1.0, float(np.max(np.abs(pin.inverse_dynamics(q, dq, a_ref)))))
        np.testing.assert_allclose(out.effort, pin.inverse_dynamics(q, dq, a_ref), rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(out.feedforward, pin.inverse_dynamics(q, dq, des.accelerations),
                                   rtol=0, atol=1e-12 * scale)
        assert not out.saturated


def test_computed_torque_with_zero_error_is_the_inverse_dynamics_of_the_trajectory():
    pin = PinocchioArm(ODD)
    cfg = ComputedTorqueConfig(ODD, effort_limits=(INF, INF))
    for q, dq in zip(*rng_states(10, seed=4)):
        des = Desired(tuple(q), tuple(dq), (0.7, -1.3))
        out = computed_torque(cfg, tuple(q), tuple(dq), des)
        np.testing.assert_allclose(out.effort, pin.inverse_dynamics(q, dq, des.accelerations), atol=1e-12)
        assert out.effort == out.feedforward


def test_computed_torque_is_clamped_to_the_effort_limits():
    cfg = ComputedTorqueConfig(P, effort_limits=(5.0, 2.0))
    rest = Desired((0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    out = computed_torque(cfg, (1.5, -1.5), (0.0, 0.0), rest)  # kp 100 on 1.5 rad: far beyond 5 N·m
    free = ComputedTorqueConfig(P, effort_limits=(INF, INF))
    unclamped = computed_torque(free, (1.5, -1.5), (0.0, 0.0), rest)
    assert out.saturated and out.effort == tuple(np.clip(unclamped.effort, [-5.0, -2.0], [5.0, 2.0]))
    assert abs(unclamped.effort[0]) > 5.0 and abs(out.effort[0]) == 5.0  # joint 1 clamped
    assert abs(unclamped.effort[1]) < 2.0 and out.effort[1] == unclamped.effort[1]  # joint 2 not
    assert out.feedforward == unclamped.feedforward


def test_computed_torque_rejects_a_non_finite_result():
    cfg = ComputedTorqueConfig(P)
    with pytest.raises(Rejected, match="not finite"):
        computed_torque(cfg, (0.0, 0.0), (1e200, 1e200), Desired((0.0, 0.0), (0.0, 0.0), (0.0, 0.0)))


@pytest.mark.parametrize("kwargs, reason", [
    (dict(kp=(-1.0, 0.0)), "'kp' must be >= 0"),
    (dict(kd=(0.0, NAN)), "'kd' must be finite"),
    (dict(ki=(1.0,)), "'ki' must have exactly 2 values"),
    (dict(effort_limits=(0.0, 1.0)), "'effort_limits' must be > 0"),
    (dict(effort_limits=(NAN, 1.0)), "'effort_limits' must be finite"),
    (dict(joint_names=("a", "a")), "'joint_names' must be 2 distinct"),
])
def test_computed_torque_config_names_the_parameter(kwargs, reason):
    with pytest.raises(InvalidValue) as e:
        ComputedTorqueConfig(P, **kwargs)
    assert reason in e.value.as_parameter()


def test_computed_torque_config_defaults_are_the_interface():
    cfg = ComputedTorqueConfig(P, effort_limits=[INF, 5])
    assert (cfg.kp, cfg.kd, cfg.ki) == ((100.0, 100.0), (20.0, 20.0), (0.0, 0.0))
    assert cfg.effort_limits == (INF, 5.0) and ComputedTorqueConfig(P).effort_limits == (100.0, 100.0)


def test_error_integral_sums_error_times_sample_interval():
    integral = ErrorIntegral()
    assert integral.propose((1.0, 1.0), 7) == (0.0, 0.0)  # the first sample has no interval
    integral.accept((0.0, 0.0), 0)
    total = np.zeros(2)
    t = 0
    rng = np.random.default_rng(2)
    for _ in range(20):
        dt_ns = int(rng.integers(1, 50_000_000))
        t += dt_ns
        e = tuple(float(x) for x in rng.uniform(-1, 1, 2))
        total += np.multiply(e, dt_ns * 1e-9)
        integral.accept(integral.propose(e, t), t)
    np.testing.assert_allclose(integral.value, total, rtol=1e-12)
    assert integral.propose((1.0, 1.0), t - 1) == (0.0, 0.0)  # time went back: a new time base


def test_controller_holds_the_first_pose_then_follows_and_removes_a_steady_error_with_ki():
    """Start-up holds the first measured pose (τ = G there); with ki the integral grows by
    e Δt per sample, and stops growing while the command saturates (no wind-up)."""
    cfg = ComputedTorqueConfig(ODD, ki=(10.0, 10.0), effort_limits=(INF, INF))
    ctl = ComputedTorqueController(cfg)
    q0 = (0.3, -0.5)
    out, des = ctl.step(0, q0, (0.0, 0.0))
    assert des == Desired(q0, (0.0, 0.0), (0.0, 0.0))
    np.testing.assert_allclose(out.effort, PinocchioArm(ODD).gravity(q0), atol=1e-12)
    out, des = ctl.step(10_000_000, (0.2, -0.5), (0.0, 0.0))  # 0.1 rad below the held pose
    assert des.positions == q0
    assert ctl.integral.value == pytest.approx((0.1 * 0.01, 0.0))
    sat = ComputedTorqueController(ComputedTorqueConfig(ODD, ki=(10.0, 10.0), effort_limits=(0.1, 0.1)))
    sat.step(0, q0, (0.0, 0.0))
    out, _ = sat.step(10_000_000, (0.2, -0.5), (0.0, 0.0))
    assert out.saturated and sat.integral.value == (0.0, 0.0)


def test_controller_follows_submitted_trajectories_and_restarts_on_a_new_time_base():
    ctl = ComputedTorqueController(ComputedTorqueConfig(P))
    ctl.step(5_000_000_000, (0.0, 0.0), (0.0, 0.0))
    with pytest.raises(InvalidTrajectory, match="ends in the past"):
        ctl.submit(Trajectory.build(P_NAMES, P_NAMES, [0], [[1.0, 1.0]], start_ns=1_000_000_000))
    ctl.submit(Trajectory.build(P_NAMES, P_NAMES, [0], [[1.0, 1.0]]))  # stamp 0: at the next sample
    _, des = ctl.step(5_010_000_000, (0.0, 0.0), (0.0, 0.0))
    assert des.positions == (1.0, 1.0)
    _, des = ctl.step(0, (0.4, 0.4), (0.0, 0.0))  # time went back: start-up again, hold this pose
    assert des.positions == (0.4, 0.4)
    with pytest.raises(Rejected, match="no velocities"):
        ctl.step(10_000_000, (0.4, 0.4), None)


P_NAMES = ("joint1", "joint2")


def test_controller_reconfigured_keeps_its_trajectory_unless_the_joint_names_change():
    ctl = ComputedTorqueController(ComputedTorqueConfig(P))
    ctl.step(0, (0.0, 0.0), (0.0, 0.0))
    ctl.submit(Trajectory.build(P_NAMES, P_NAMES, [0], [[1.0, 1.0]]))
    assert ctl.step(10, (0.0, 0.0), (0.0, 0.0))[1].positions == (1.0, 1.0)
    ctl.reconfigure(ComputedTorqueConfig(P, kp=(4.0, 4.0)))  # new gains: the trajectory goes on
    assert ctl.config.kp == (4.0, 4.0) and ctl.step(20, (0.0, 0.0), (0.0, 0.0))[1].positions == (1.0, 1.0)
    ctl.reconfigure(ComputedTorqueConfig(P, joint_names=("a", "b")))  # other joints: start-up again
    assert ctl.step(30, (0.5, 0.5), (0.0, 0.0))[1].positions == (0.5, 0.5)
