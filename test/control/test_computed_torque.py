"""twor_sim.control.computed_torque (no ROS): the computed-torque law against independent oracles,
its configuration, and the controller's memory (trajectory, integral).

The inverse dynamics come from the Pinocchio model of the arm (test/oracles.py: RNEA), never
from twor_sim.model.dynamics, so a wrong sign, index or mass in the law shows up here.
"""

from __future__ import annotations

import numpy as np
import pytest

from oracles import PinocchioArm
from twor_sim.control.computed_torque import (
    ComputedTorqueConfig,
    ComputedTorqueController,
    ErrorIntegral,
    computed_torque,
)
from twor_sim.control.joints import Rejected
from twor_sim.control.trajectory import InvalidTrajectory, Trajectory
from twor_sim.control.trajectory_follower import Desired
from twor_sim.model.dynamics import ArmParams
from twor_sim.validation import InvalidValue

P = ArmParams(1.0, 1.0, 1.0, 1.0)
ODD = ArmParams(0.7, 2.3, 1.4, 0.6, g=-4.2)  # distinct values: swapped masses/lengths show up
NAN, INF = float("nan"), float("inf")


def rng_states(n=30, seed=7):
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (n, 2)), rng.uniform(-3.0, 3.0, (n, 2))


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
