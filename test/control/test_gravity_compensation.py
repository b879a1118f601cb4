"""twor_sim.control.gravity_compensation (no ROS): the PD + G law against independent oracles,
feed-forward validation and staleness, configuration validation.

G(θ) comes from the Pinocchio model of the arm (test/oracles.py: computeGeneralizedGravity),
never from twor_sim.model.dynamics, so a wrong sign, index or mass in the law shows up here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from oracles import PinocchioArm, expected_effort
from twor_sim.control.gravity_compensation import (
    GravityCompensationConfig,
    LatestFeedforward,
    gravity_compensation_effort,
    validate_feedforward,
)
from twor_sim.control.joints import Rejected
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
    cfg = GravityCompensationConfig(p)
    for q, dq in zip(*rng_states()):
        tau = gravity_compensation_effort(cfg, tuple(q), tuple(dq))
        np.testing.assert_allclose(tau, pin.gravity(q), rtol=0, atol=1e-12 * max(1.0, abs(p.g) * 10))


def test_pure_compensation_is_bitwise_the_dynamics_gravity():
    """Zero gains, no feed-forward: exactly G(θ) as twor_sim.model.dynamics computes it (so the
    simulator's θ̈ = M⁻¹(τ − G) is zero up to one rounding)."""
    cfg = GravityCompensationConfig(ODD)
    for q, dq in zip(*rng_states()):
        assert gravity_compensation_effort(cfg, tuple(q), tuple(dq)) == tuple(gravity(q, ODD))


@pytest.mark.parametrize("p", [P, ODD])
def test_pd_and_feedforward_terms(p):
    kp, kd, target, ff = (30.0, 12.0), (4.0, 1.5), (0.4, -1.2), (0.7, -0.3)
    cfg = GravityCompensationConfig(p, kp=kp, kd=kd, target_positions=target)
    for q, dq in zip(*rng_states()):
        expected = expected_effort(p, q, dq, kp, kd, target, ff)
        np.testing.assert_allclose(gravity_compensation_effort(cfg, tuple(q), tuple(dq), ff), expected,
                                   rtol=1e-13, atol=1e-12)


def test_no_target_means_no_position_term_even_with_kp():
    cfg = GravityCompensationConfig(P, kp=(100.0, 100.0))
    q = (0.3, -0.5)
    plain = GravityCompensationConfig(P)
    rest = (0.0, 0.0)
    assert gravity_compensation_effort(cfg, q, rest) == gravity_compensation_effort(plain, q, rest)


def test_missing_velocity_is_fine_without_kd_and_rejected_with_kd():
    q = (0.3, -0.5)
    assert gravity_compensation_effort(GravityCompensationConfig(P), q, None) == tuple(gravity(q, P))
    with pytest.raises(Rejected, match="no velocities.*kd"):
        gravity_compensation_effort(GravityCompensationConfig(P, kd=(1.0, 0.0)), q, None)


def test_non_finite_result_is_rejected():
    cfg = GravityCompensationConfig(P, kp=(1e308, 1e308), target_positions=(1e10, 0.0))
    with pytest.raises(Rejected, match="not finite"):
        gravity_compensation_effort(cfg, (-1e10, 0.0), (0.0, 0.0))


# --------------------------------------------------------------------------- feed-forward


@pytest.mark.parametrize("bad, reason", [
    ([], "got 0"), ([1.0], "got 1"), ([1.0, 2.0, 3.0], "got 3"),
    ([NAN, 0.0], "finite"), ([0.0, -INF], "finite"), (None, "list of 2"), (["a", 1.0], "numbers"),
])
def test_bad_feedforward_is_rejected(bad, reason):
    with pytest.raises(Rejected, match=reason):
        validate_feedforward(bad)


def test_latest_feedforward_ages_in_measurement_time():
    ff, timeout = LatestFeedforward(), 500_000_000
    assert ff.value_at(0, timeout) == (0.0, 0.0) and not ff.active
    ff.set((1.0, -2.0), now_ns=1_000_000_000)
    assert ff.value_at(1_000_000_000, timeout) == (1.0, -2.0)
    assert ff.value_at(1_500_000_000, timeout) == (1.0, -2.0)  # exactly at the timeout: in force
    assert ff.value_at(1_500_000_001, timeout) == (0.0, 0.0)  # older: dropped, and stays dropped
    assert not ff.active and ff.value_at(1_000_000_000, timeout) == (0.0, 0.0)
    ff.set((3.0, 4.0), now_ns=2_000_000_000)
    assert ff.value_at(2_400_000_000, timeout) == (3.0, 4.0)


def test_feedforward_before_any_measurement_is_fresh_at_the_first_one():
    ff = LatestFeedforward()
    ff.set((1.0, 1.0), now_ns=None)
    assert ff.value_at(7_000_000_000, 100) == (1.0, 1.0)
    assert ff.value_at(7_000_000_100, 100) == (1.0, 1.0)
    assert ff.value_at(7_000_000_101, 100) == (0.0, 0.0)


def test_feedforward_dropped_when_time_jumps_back_and_kept_forever_with_timeout_zero():
    ff = LatestFeedforward()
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
        GravityCompensationConfig(P, **kwargs)
    assert reason in e.value.as_parameter()


def test_config_normalises_values():
    cfg = GravityCompensationConfig(P, kp=[1, 2], target_positions=[], feedforward_timeout=1)
    assert cfg.kp == (1.0, 2.0) and cfg.target_positions is None and cfg.feedforward_timeout == 1.0
    assert math.isclose(GravityCompensationConfig(P, target_positions=[0, 1]).target_positions[1], 1.0)
    with pytest.raises(ValueError, match="ArmParams"):
        GravityCompensationConfig((1.0, 1.0, 1.0, 1.0))
