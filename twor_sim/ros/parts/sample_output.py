"""What the simulator publishes about its arm: each sample on ``joint_states`` (with
``/clock`` and, while the sensors are imperfect, ``~/true_joint_states`` beside it), and the
arm's URDF on ``robot_description`` (docs/interface.md, node ``simulator``).

One message of each kind is refilled in place per sample (no allocation, no setter checks
on the hot path); a republished copy is the same message again. The publishers create no
QoS event handlers (:data:`~twor_sim.ros.process.subscription_thread.NO_PUBLISHER_EVENTS`).
"""

from __future__ import annotations

from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from ...model.urdf import arm_urdf
from ...sim.sample_loop import Sample
from ...stamps import ns_to_sec_nanosec, stamp_to_ns
from ..process.subscription_thread import NO_PUBLISHER_EVENTS
from .first_match import FirstMatch

__all__ = ["SampleOutput", "DESCRIPTION_QOS"]

#: robot_description as robot_state_publisher offers it: late joiners get the latest.
DESCRIPTION_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)


class SampleOutput:
    """The simulator's outgoing samples and description, on ``node``'s publishers."""

    def __init__(self, node: Node, qos: QoSProfile, joint_names, publish_clock: bool) -> None:
        events = NO_PUBLISHER_EVENTS
        self._js_pub = node.create_publisher(JointState, "joint_states", qos, event_callbacks=events)
        self._true_pub = node.create_publisher(JointState, "~/true_joint_states", qos, event_callbacks=events)
        self._clock_pub = (node.create_publisher(Clock, "/clock", qos, event_callbacks=events)
                           if publish_clock else None)
        self._description_pub = node.create_publisher(String, "robot_description", DESCRIPTION_QOS,
                                                      event_callbacks=events)
        self._description: str | None = None
        # Until joint_states' first subscriber: one info line then, with how late (FirstMatch).
        self._first_match: FirstMatch | None = FirstMatch(self._js_pub, self._js_pub.topic_name,
                                                          node.get_logger().info)
        self._msg = JointState(position=[0.0, 0.0], velocity=[0.0, 0.0], effort=[0.0, 0.0])
        self._true_msg: JointState | None = None  # the truth, while the sensors are imperfect
        self._clock_msg = Clock()
        self._stamp = self._clock_msg.clock = self._msg.header.stamp = Time()  # one Time for both
        self._arrays = self._msg.position, self._msg.velocity, self._msg.effort  # filled in place
        self.rename(joint_names)

    def rename(self, joint_names) -> None:
        """The joints' names from now on (a run-time ``joint_names`` change)."""
        self._msg.name = list(joint_names)
        if self._true_msg is not None:
            self._true_msg.name = list(joint_names)

    def publish(self, sample: Sample, stamp_ns: int, with_truth: bool) -> None:
        """A new sample, stamped ``stamp_ns``: the state as measured, the torque of the steps
        that led to it, and (``with_truth``: the sensors are imperfect) the truth beside it."""
        stamp = self._stamp
        stamp.sec, stamp.nanosec = ns_to_sec_nanosec(stamp_ns)
        position, velocity, effort = self._arrays
        effort[0], effort[1] = sample.effort
        position[0], position[1] = sample.measured_positions
        velocity[0], velocity[1] = sample.measured_velocities
        if with_truth:
            true = self._true_msg = self._true_msg or JointState(name=list(self._msg.name))
            true.header.stamp = stamp
            true.position, true.velocity = list(sample.positions), list(sample.velocities)
            true.effort = list(effort)
        else:
            self._true_msg = None
        self.republish()

    def republish(self) -> None:
        """The last sample again, unchanged."""
        self._js_pub.publish(self._msg)
        if self._first_match is not None:
            self._first_match = self._first_match.published()
        if self._true_msg is not None and self._true_pub.get_subscription_count():  # (no one: no cost)
            self._true_pub.publish(self._true_msg)
        if self._clock_pub is not None:
            self._clock_pub.publish(self._clock_msg)

    def last(self) -> tuple[int, tuple, tuple, tuple]:
        """(stamp ns, position, velocity, effort) of the last sample published."""
        m = self._msg
        return stamp_to_ns(m.header.stamp), tuple(m.position), tuple(m.velocity), tuple(m.effort)

    def describe(self, params, joint_names, effort_limits, position_limits=None) -> None:
        """``robot_description``: the URDF of this arm, published if it changed."""
        xml = arm_urdf(params, joint_names, effort_limits=effort_limits, position_limits=position_limits)
        if xml != self._description:
            self._description = xml
            self._description_pub.publish(String(data=xml))
