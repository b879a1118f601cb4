"""twor_sim.sim.joint_commands: a JointState command (by joint name, efforts only, as the
topic hardware interface of ros2_control sends it) becomes the torque pair in joint_names
order, or is refused with a reason that names what is wrong."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from twor_sim.sim.joint_commands import efforts_by_name
from twor_sim.sim.simulation import CommandRejected, SimConfig, Simulator

NAMES = ("shoulder", "elbow")
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@given(order=st.permutations(NAMES), efforts=st.lists(finite, min_size=2, max_size=2))
def test_efforts_are_taken_by_name_in_any_order(order, efforts):
    by_name = dict(zip(order, efforts))
    assert efforts_by_name(NAMES, list(order), [], [], efforts) == (by_name["shoulder"], by_name["elbow"])


def test_the_message_lists_as_rclpy_gives_them_are_accepted():
    """rclpy hands float64[] fields over as array.array('d')."""
    from array import array

    got = efforts_by_name(NAMES, ["elbow", "shoulder"], array("d"), array("d"), array("d", [1.5, -2.0]))
    assert got == (-2.0, 1.5) and all(type(v) is float for v in got)


@pytest.mark.parametrize("names, positions, velocities, efforts, words", [
    (["shoulder", "elbow"], [0.1, 0.2], [], [1.0, 1.0], ["positions", "driven by torque"]),
    (["shoulder", "elbow"], [], [0.0, 0.0], [1.0, 1.0], ["velocities", "driven by torque"]),
    (["shoulder", "elbow"], [0.1, 0.2], [0.0, 0.0], [], ["positions", "driven by torque"]),
    (["shoulder"], [], [], [1.0], ["missing joint 'elbow'"]),
    (["shoulder", "wrist"], [], [], [1.0, 2.0], ["unknown joint 'wrist'", "shoulder, elbow"]),
    (["shoulder", "elbow", "wrist"], [], [], [1.0, 2.0, 3.0], ["unknown joint 'wrist'"]),
    (["elbow", "shoulder", "elbow"], [], [], [1.0, 2.0, 3.0], ["joint 'elbow' twice"]),
    (["shoulder", "elbow"], [], [], [1.0], ["one effort per name", "2 names, got 1"]),
    (["shoulder", "elbow"], [], [], [], ["one effort per name"]),
    (["shoulder", "elbow"], [], [], [math.nan, 1.0], ["finite"]),
    (["shoulder", "elbow"], [], [], [1.0, math.inf], ["finite"]),
    (["shoulder", "elbow"], [], [], [1.0, -math.inf], ["finite"]),
    ("shoulder", [], [], [1.0, 2.0], ["list of joint names"]),
])
def test_bad_commands_are_refused_with_the_reason(names, positions, velocities, efforts, words):
    with pytest.raises(CommandRejected) as refused:
        efforts_by_name(NAMES, names, positions, velocities, efforts)
    for w in words:
        assert w in str(refused.value)


def test_the_torques_then_follow_the_effort_commands_rules():
    """The pair is what Simulator.set_command takes: clamped to the effort limits."""
    sim = Simulator(SimConfig(effort_limits=(2.0, 3.0)))
    assert sim.set_command(efforts_by_name(("joint1", "joint2"), ["joint2", "joint1"], [], [], [-5.0, 5.0])) \
        == (2.0, -3.0)


def test_all_nan_efforts_are_no_command_and_a_nan_beside_a_number_is_still_rejected():
    """ros2_control's unclaimed command interfaces are NaN: all NaN is "no command" (None),
    in any order and whatever NaN's sign; one NaN with a number is a fault."""
    from array import array

    from twor_sim.sim.joint_commands import NO_COMMAND

    assert NO_COMMAND is None
    nan = math.nan
    for efforts in ([nan, nan], [-nan, nan], array("d", [nan, nan])):
        assert efforts_by_name(NAMES, ["elbow", "shoulder"], [], [], efforts) is None
    for efforts in ([nan, 0.0], [0.0, nan], [nan, math.inf]):
        with pytest.raises(CommandRejected, match="finite"):
            efforts_by_name(NAMES, ["elbow", "shoulder"], [], [], efforts)
    # The shape is still checked first: NaNs do not excuse a missing joint or positions.
    with pytest.raises(CommandRejected, match="missing joint 'elbow'"):
        efforts_by_name(NAMES, ["shoulder"], [], [], [nan])
    with pytest.raises(CommandRejected, match="driven by torque"):
        efforts_by_name(NAMES, list(NAMES), [nan, nan], [], [nan, nan])
