"""Node ``twor_sim_demo_trajectory``: the built-in trajectory of ``make run ARGS="--controller
computed_torque"``.

From the first pose it measures, it plays a quintic move out to ``offset`` (rad) away and
back, at rest at both ends and pausing ``pause`` seconds there, again and again. Each cycle
goes out on ``joint_trajectory`` one cycle ahead, stamped with its start time in simulated
time, so the cycles join without a seam.
"""

from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..control.joints import Rejected, match_joints
from ..names import DEMO_TRAJECTORY
from ..stamps import NS_PER_SEC, ns_to_sec_nanosec, stamp_to_ns
from .params.binding import ParameterBinding
from .params.robot import ROBOT_SPECS, joint_names_from

__all__ = ["DemoTrajectoryNode", "demo_cycle"]


def demo_cycle(home, offset, move: float, pause: float):
    """One cycle's points as (time_from_start in ns, positions): home → home + offset →
    home, each point at rest, ``move`` seconds per move and ``pause`` at each end. The
    cycle lasts 2 (move + pause) seconds and ends at home, where the next one starts.

    >>> [(t / NS_PER_SEC, q) for t, q in demo_cycle((0.0, 0.0), (1.0, 0.5), 2.0, 0.5)]
    [(0.0, (0.0, 0.0)), (2.0, (1.0, 0.5)), (2.5, (1.0, 0.5)), (4.5, (0.0, 0.0)), (5.0, (0.0, 0.0))]
    """
    out_pose = (home[0] + offset[0], home[1] + offset[1])
    times = [0.0, move, move + pause, 2 * move + pause, 2 * (move + pause)]
    poses = [tuple(home), out_pose, out_pose, tuple(home), tuple(home)]
    return [(round(t * NS_PER_SEC), q) for t, q in zip(times, poses)]


class DemoTrajectoryNode(Node):
    """Publishes the demo cycles (module docstring), starting ``lead`` seconds after the
    first JointState."""

    def __init__(self, offset=(0.9, 0.8), move: float = 2.0, pause: float = 0.5, lead: float = 1.0,
                 **kwargs) -> None:
        super().__init__(DEMO_TRAJECTORY, **kwargs)
        self._binding = ParameterBinding(self, ROBOT_SPECS, joint_names_from)
        self._offset, self._move, self._pause, self._lead = offset, move, pause, lead
        self._home = None
        self._next_start_ns = None
        self._pub = self.create_publisher(JointTrajectory, "joint_trajectory", 10)
        self.create_subscription(JointState, "joint_states", self._on_js, 10)

    def _on_js(self, msg: JointState) -> None:
        t = stamp_to_ns(msg.header.stamp)
        if self._home is None:
            try:
                self._home, _ = match_joints(self._binding.config, msg.name, msg.position, msg.velocity)
            except Rejected:
                return
            self._next_start_ns = t + round(self._lead * NS_PER_SEC)
            self._publish(self._next_start_ns)
        elif t >= self._next_start_ns:  # that cycle has begun: queue the next one
            self._next_start_ns += round(2 * (self._move + self._pause) * NS_PER_SEC)
            self._publish(self._next_start_ns)

    def _publish(self, start_ns: int) -> None:
        msg = JointTrajectory()
        msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_sec_nanosec(start_ns)
        msg.joint_names = list(self._binding.config)
        for t, q in demo_cycle(self._home, self._offset, self._move, self._pause):
            pt = JointTrajectoryPoint(positions=list(q), velocities=[0.0, 0.0], accelerations=[0.0, 0.0])
            pt.time_from_start.sec, pt.time_from_start.nanosec = ns_to_sec_nanosec(t)
            msg.points.append(pt)
        self._pub.publish(msg)
