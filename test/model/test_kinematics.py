"""Forward kinematics and the trace buffer (the drawing's geometry), against Pinocchio's
forward kinematics and complex-number closed forms."""

import cmath

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from oracles import PinocchioArm
from twor_sim.model.dynamics import ArmParams
from twor_sim.model.kinematics import TraceBuffer, forward_kinematics

angles = st.floats(-10.0, 10.0, allow_nan=False)
lengths = st.floats(0.05, 5.0, allow_nan=False)


@settings(max_examples=50, deadline=None)
@given(q1=angles, q2=angles, l1=lengths, l2=lengths)
def test_mass_positions_match_pinocchio(q1, q2, l1, l2):
    elbow, tip = forward_kinematics([q1, q2], (l1, l2))
    pin_elbow, pin_tip = PinocchioArm(ArmParams(1.0, 1.0, l1, l2)).mass_positions([q1, q2])
    np.testing.assert_allclose(elbow, pin_elbow, atol=1e-12)
    np.testing.assert_allclose(tip, pin_tip, atol=1e-12)


def test_batch_matches_complex_closed_form_pose_by_pose():
    rng = np.random.default_rng(3)
    q = rng.uniform(-np.pi, np.pi, (200, 2))
    elbow, tip = forward_kinematics(q, (0.7, 1.3))
    assert elbow.shape == tip.shape == (200, 2)
    for (q1, q2), e, t in zip(q, elbow, tip):
        ze = 0.7 * cmath.exp(1j * q1)
        zt = ze + 1.3 * cmath.exp(1j * (q1 + q2))
        np.testing.assert_allclose(e, (ze.real, ze.imag), atol=1e-12)
        np.testing.assert_allclose(t, (zt.real, zt.imag), atol=1e-12)


def test_wrong_shape_is_refused():
    with pytest.raises(ValueError, match="q must have shape"):
        forward_kinematics([0.0, 0.0, 0.0], (1.0, 1.0))


def test_trace_keeps_only_the_window_and_restarts_when_time_goes_back():
    b = TraceBuffer(2.0)
    for k in range(101):  # t = 0 .. 5 s in 0.05 s
        b.append(k * 0.05, (k, -k))
    t = b.times()
    assert t[-1] == pytest.approx(5.0) and t[0] >= 3.0 - 1e-9 and t[0] - 0.05 < 3.0
    np.testing.assert_array_equal(b.values()[:, 0], np.round(t / 0.05))
    b.append(1.0, (0.0, 0.0))  # a reset: time went back
    assert b.times().tolist() == [1.0] and len(b) == 1
    b.clear()
    assert len(b) == 0 and b.values().shape == (0, 0)


def test_trace_window_must_be_positive():
    with pytest.raises(ValueError, match="window must be finite and > 0"):
        TraceBuffer(0.0)
