"""twor_sim.control.joints (no ROS): joints matched by name in a JointState's arrays, whatever
their order and whatever else the message carries; what cannot be used is rejected with a reason."""

from __future__ import annotations

import pytest

from twor_sim.control.joints import Rejected, match_joints

NAN, INF = float("nan"), float("inf")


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
