"""The simulator's one line at joint_states' first match (twor_sim.ros.parts.first_match), with
a stand-in publisher and clock, and from a real simulator_node process."""

import subprocess
import sys

from conftest import REPO, stop_cleanly, wait_until
from twor_sim.ros.parts.first_match import FirstMatch


class _Publisher:
    def __init__(self, counts):
        self.counts = list(counts)

    def get_subscription_count(self):
        return self.counts.pop(0)


def test_says_once_how_long_after_the_first_sample_and_how_many_went_to_no_one():
    lines, times = [], iter([10.0, 10.01, 10.02, 12.5, 99.0])
    watch = FirstMatch(_Publisher([0, 0, 0, 1, 1]), "/joint_states", lines.append, clock=lambda: next(times))
    for _ in range(3):
        watch = watch.published()
        assert watch is not None and not lines
    assert watch.published() is None  # matched at 12.5: said, and done
    assert lines == ["/joint_states: first subscriber matched 2.500 s after the first sample (3 samples "
                     "went to no one; a subscriber started earlier missed them: docs/networking.md, "
                     "'The late match')"]


def test_a_subscriber_there_at_the_first_sample_gets_zero_and_no_warning_words():
    lines = []
    watch = FirstMatch(_Publisher([2]), "/arm0/joint_states", lines.append, clock=lambda: 5.0)
    assert watch.published() is None
    assert lines == ["/arm0/joint_states: first subscriber matched 0.000 s after the first sample"]


def test_simulator_node_logs_its_first_match_once(tmp_path):
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    env = {**__import__("os").environ, "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "twor_sim.ros.simulator_node"], env=env, cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = Node("first_match_probe", context=ctx)
        got = []
        node.create_subscription(JointState, "/joint_states", got.append, 10)
        from rclpy.executors import SingleThreadedExecutor

        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        wait_until(lambda: len(got) >= 5, 60.0, "5 samples from simulator_node",
                   poll=lambda: ex.spin_once(timeout_sec=0.05))
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    _, err = stop_cleanly(proc, name="simulator_node")
    said = [line for line in err.splitlines() if "first subscriber matched" in line]
    assert len(said) == 1, err
    assert "[INFO]" in said[0] and "/joint_states: first subscriber matched" in said[0], err
