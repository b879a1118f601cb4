"""``arm.node``, the helper node of a simulated arm: it records every sample the simulator
publishes (never dropping one, :data:`RECORD_QOS`) and its truth, counts the controller's
answers in lockstep, and calls the simulator's ``~/reset`` and ``~/set_paused``. The user may
add publishers and subscriptions.
"""

from __future__ import annotations

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from ..ros.process.runtime import DEFAULT_QOS
from .recording import Recorder

__all__ = ["HelperNode", "RECORD_QOS"]

#: The arm's QoS (the simulator's topics, the recorder's subscription): reliable, deep enough to drop none.
RECORD_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


class HelperNode(Node):
    """``arm.node``: records the samples, counts the answers (lockstep), calls the
    simulator's services. The user may add publishers and subscriptions."""

    def __init__(self, recorder: Recorder, context, lockstep: bool, truth_topic: str) -> None:
        super().__init__("twor_sim_test", context=context, enable_rosout=False)
        self.samples = self.create_subscription(JointState, "joint_states", recorder.on_sample, RECORD_QOS)
        self.truth = self.create_subscription(JointState, truth_topic, recorder.on_truth, RECORD_QOS)
        if lockstep:
            self.create_subscription(Float64MultiArray, "effort_commands", recorder.on_command, DEFAULT_QOS)
        self.reset_client = self.create_client(Trigger, "/simulator/reset")
        self.pause_client = self.create_client(SetBool, "/simulator/set_paused")
