"""twor_sim.control (no ROS): the control law against an independent G, joint matching by
name, feed-forward validation and staleness, configuration validation.

G(θ) comes from the Pinocchio model of the arm (test/oracles.py), never from
twor_sim.dynamics, so a wrong sign, index or mass in the law shows up here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from oracles import PinocchioArm, expected_effort
from twor_sim.validation import InvalidValue
from twor_sim.control import (ControlConfig, FeedforwardHold, Rejected, control_effort, match_joints,
                              validate_feedforward)
from twor_sim.dynamics import ArmParams, gravity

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
    """Zero gains, no feed-forward: exactly G(θ) as twor_sim.dynamics computes it (so the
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
        np.testing.assert_allclose(control_effort(cfg, tuple(q), tuple(dq), ff), expected, rtol=1e-13, atol=1e-12)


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
