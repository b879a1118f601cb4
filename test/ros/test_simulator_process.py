"""The installed ``simulator_node`` console script, out of process.

Built and installed by a real ``colcon build`` (conftest.colcon_install), run as ``ros2
run`` would run it (<prefix>/lib/twor_sim/simulator_node with conftest.installed_env, so
the installed copy is used, not the repository), with ``--ros-args -p ...``. The test
receives its joint_states in-process (same ROS_DOMAIN_ID and LOCALHOST discovery, set by
conftest and inherited by the child), then stops it with SIGINT or SIGTERM.
"""

from __future__ import annotations

import signal

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from conftest import refusal, stop_cleanly  # noqa: E402
from recorders import JointStates, stamp_ns, wait_for  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.ros]

START_TIMEOUT = 30.0  # s: a cold Python + rclpy start on a loaded 2-core machine
EXIT_TIMEOUT = 10.0


@pytest.fixture
def launch(start_installed):
    """``launch(*params)`` starts the installed simulator_node with ``-p`` for each
    ``name:=value`` (conftest's ``start_installed``)."""
    return lambda *params: start_installed("simulator_node", *params)


class Listener:
    """The test's node: records joint_states (``msgs``), publishes effort_commands."""

    def __init__(self, ros_context, executor):
        self.node = Node("process_test_listener", context=ros_context)
        executor.add_node(self.node)
        self.executor = executor
        self.msgs = JointStates(self.node).messages
        self.cmd_pub = self.node.create_publisher(Float64MultiArray, "effort_commands", 10)

    def wait_for(self, predicate, proc, timeout, what):
        wait_for(self.executor, predicate, timeout, what, alive=(proc,))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("rtf", ["1.0", "0.0"], ids=["real_time", "fast"])
def test_installed_node_publishes_and_exits_cleanly(launch, ros_context, executor, sig, rtf):
    listener = Listener(ros_context, executor)
    # command_timeout counts simulated time: in fast mode 0.5 s of it passes in a few ms of
    # wall time, so a command sent once would be timed out before the listener sees it.
    proc = launch(f"real_time_factor:={rtf}", "joint_names:=[shoulder,elbow]",
                  "initial_positions:=[0.25,-0.5]", "wait_for_command:=true", "publish_rate:=50.0",
                  "command_timeout:=0.0")
    listener.wait_for(lambda: len(listener.msgs) >= 5, proc, START_TIMEOUT, "5 joint_states from the process")
    msgs = list(listener.msgs)
    assert all(list(m.name) == ["shoulder", "elbow"] for m in msgs)
    # Held still at the initial positions (wait_for_command), stamps 20 ms apart on the grid.
    assert all(list(m.position) == [0.25, -0.5] and list(m.velocity) == [0.0, 0.0] for m in msgs)
    stamps = [stamp_ns(m) for m in msgs]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert len({(b - a) % 20_000_000 for a, b in zip(stamps, stamps[1:])}) == 1
    # It takes commands from another process.
    listener.wait_for(lambda: listener.cmd_pub.get_subscription_count() > 0, proc, START_TIMEOUT,
                      "the process's effort_commands subscription")
    listener.cmd_pub.publish(Float64MultiArray(data=[0.5, -0.25]))
    listener.wait_for(lambda: list(listener.msgs[-1].effort) == [0.5, -0.25], proc, EXIT_TIMEOUT,
                      "the command to be applied")
    stop_cleanly(proc, sig, EXIT_TIMEOUT, "simulator_node")


@pytest.mark.parametrize("param, name, sentence", [
    ("masses:=[0.0,1.0]", "masses", None),
    ("publish_rate:=5000.0", "publish_rate", None),
    ("integrator:=euler", "integrator", None),
    ("gravity:=strong", "gravity", "parameter 'gravity' must be a double (got the string 'strong')"),
    ("physics_rate:=0.0", "physics_rate", None),
    # `[]` arrives with no type: an empty list, refused in a sentence (it used to crash)
    ("masses:=[]", "masses", "parameter 'masses' must have exactly 2 values (got 0: [])"),
    ("gravity:=[]", "gravity", "parameter 'gravity' must be a double (got an empty list)"),
    ("integrator:=[]", "integrator", "parameter 'integrator' must be a string (got an empty list)"),
    ("joint_names:=[]", "joint_names", "parameter 'joint_names' must be 2 distinct non-empty names (got [])"),
    ("gravity:=.nan", "gravity", "parameter 'gravity' must be finite and between -1000 and 1000 (got nan)"),
    ("wait_for_command:=maybe", "wait_for_command",
     "parameter 'wait_for_command' must be a bool (true or false) (got the string 'maybe')"),
])
def test_invalid_parameter_exits_nonzero_with_a_one_line_reason(launch, param, name, sentence):
    reason = refusal(launch(param), "simulator", START_TIMEOUT)
    assert f"'{name}'" in reason, reason
    if sentence is not None:
        assert reason == sentence


def test_integer_literals_start_fine(launch, ros_context, executor):
    """``-p gravity:=10 -p masses:=[1, 2]`` start the node, and the arm then moves exactly
    as the reference with g = 10 and m = (1, 2) says (publish_clock: stamps are simulated
    time from 0; wait_for_command holds it until the test releases it)."""
    import numpy as np

    from oracles import closed_form_accel, rk4_reference

    listener = Listener(ros_context, executor)
    proc = launch("gravity:=10", "masses:=[1, 2]", "lengths:=[1,1]", "real_time_factor:=0",
                  "initial_positions:=[0.5,0.0]", "publish_clock:=true", "wait_for_command:=true",
                  "command_timeout:=0")
    listener.wait_for(lambda: len(listener.msgs) >= 3 and listener.cmd_pub.get_subscription_count() > 0,
                      proc, START_TIMEOUT, "joint_states")
    held = [stamp_ns(m) // 1_000_000 for m in listener.msgs]
    assert all(list(m.position) == [0.5, 0.0] for m in listener.msgs)
    listener.cmd_pub.publish(Float64MultiArray(data=[0.0, 0.0]))
    listener.wait_for(lambda: listener.msgs[-1].position[0] != 0.5 and
                      stamp_ns(listener.msgs[-1]) // 1_000_000 > held[-1] + 2000,
                      proc, EXIT_TIMEOUT, "the arm to be released")
    stop_cleanly(proc, signal.SIGINT, EXIT_TIMEOUT, "simulator_node")
    samples = [(stamp_ns(m) // 1_000_000, np.array(list(m.position) + list(m.velocity)))
               for m in listener.msgs]
    assert all(ns % 1_000_000 == 0 for ns in (stamp_ns(m) for m in listener.msgs))
    moving = [(k, x) for k, x in samples if x[0] != 0.5 or x[2] != 0.0]
    first_moving = moving[0][0]
    ref = {g: rk4_reference(closed_form_accel(1.0, 2.0, 1.0, 1.0, g), (0.5, 0.0, 0.0, 0.0), 1e-3, 2000)
           for g in (10.0, 9.81)}
    # The release happened at a sample boundary between the last held and first moving sample.
    candidates = range(max(held[-1], first_moving - 1000), first_moving, 10)
    window = [(k, x) for k, x in moving if k <= first_moving + 900]
    best = {g: min(max(float(np.max(np.abs(x - r[k - s0]))) for k, x in window) for s0 in candidates)
            for g, r in ref.items()}
    assert best[10.0] < 1e-9, best
    assert best[9.81] > 1e-6, best  # g really is 10, not the default
