"""ROS 2 node ``computed_torque``: follows a joint trajectory with the whole model
(``ros2 run twor_sim computed_torque_node``). A shell over
:class:`~twor_sim.control.computed_torque.ComputedTorqueController` (the law) on
:class:`~twor_sim.ros.controller_node.ControllerNode` (one command per JointState), with a
``~/desired`` JointState beside each command and ``joint_trajectory`` in. Topics, parameters
and the rules for bad input: docs/interface.md.
"""

from __future__ import annotations

from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ..control.computed_torque import ComputedTorqueConfig, ComputedTorqueController
from ..control.joints import Rejected, match_joints
from ..control.trajectory import InvalidTrajectory, Trajectory
from ..names import COMPUTED_TORQUE
from ..stamps import stamp_to_ns
from .controller_node import ControllerNode
from .params.controllers import COMPUTED_TORQUE_SPECS as SPECS
from .params.controllers import build_computed_torque_config as build_config
from .process.runtime import run_node
from .process.subscription_thread import NO_PUBLISHER_EVENTS

__all__ = ["ComputedTorqueNode", "main", "SPECS", "build_config", "trajectory_from_msg"]


def trajectory_from_msg(msg: JointTrajectory, joint_names) -> Trajectory:
    """The message as a validated :class:`~twor_sim.control.trajectory.Trajectory` (raises
    :class:`~twor_sim.control.trajectory.InvalidTrajectory`)."""
    points = msg.points
    return Trajectory.build(
        joint_names, list(msg.joint_names), [stamp_to_ns(p.time_from_start) for p in points],
        [list(p.positions) for p in points], [list(p.velocities) for p in points],
        [list(p.accelerations) for p in points], [list(p.effort) for p in points],
        start_ns=stamp_to_ns(msg.header.stamp))


class ComputedTorqueNode(ControllerNode):
    """The ``computed_torque`` node; arguments and errors as :class:`ControllerNode`'s."""

    def __init__(self, *, node_name: str = COMPUTED_TORQUE, qos: QoSProfile | None = None,
                 **kwargs) -> None:
        super().__init__(node_name, SPECS, build_config, qos, **kwargs)
        self._ctl = ComputedTorqueController(self._binding.config)
        self._trajectories = 0
        qos = self._qos
        self._desired_pub = self.create_publisher(JointState, "~/desired", qos,
                                                  event_callbacks=NO_PUBLISHER_EVENTS)
        self.create_subscription(JointTrajectory, "joint_trajectory", self._on_trajectory, qos)
        # refilled in place per answer
        self._desired = JointState(name=list(self._ctl.config.joint_names), position=[0.0, 0.0],
                                   velocity=[0.0, 0.0], effort=[0.0, 0.0])
        self._answer_joint_states(self._on_joint_state)

    @property
    def config(self) -> ComputedTorqueConfig:
        return self._ctl.config

    @property
    def trajectories_accepted(self) -> int:
        return self._trajectories

    def _on_joint_state(self, msg: JointState) -> None:
        with self._lock:
            ctl = self._ctl
            try:
                q, dq = match_joints(ctl.config.joint_names, msg.name, msg.position, msg.velocity)
                out, desired = ctl.step(stamp_to_ns(msg.header.stamp), q, dq)
            except Rejected as e:
                self._reject("joint_states message (no command sent)", str(e))
                return
            self._send(out.effort)
            d = self._desired
            d.header.stamp = msg.header.stamp
            position, velocity, effort = d.position, d.velocity, d.effort  # in place: no setters
            position[0], position[1] = desired.positions[0], desired.positions[1]
            velocity[0], velocity[1] = desired.velocities[0], desired.velocities[1]
            effort[0], effort[1] = out.feedforward[0], out.feedforward[1]
            self._desired_pub.publish(d)

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        with self._lock:
            try:
                trajectory = trajectory_from_msg(msg, self._ctl.config.joint_names)
                self._ctl.submit(trajectory)
            except InvalidTrajectory as e:
                self._reject("joint_trajectory (the current trajectory goes on)", str(e))
                return
            self._trajectories += 1
        start = ("the next joint_states" if trajectory.start_ns == 0
                 else f"t={trajectory.start_ns * 1e-9:.3f} s")
        self.get_logger().info(f"following a trajectory of {len(trajectory.points)} points from {start}, "
                               f"{trajectory.duration_ns * 1e-9:g} s long", throttle_duration_sec=1.0)

    def _apply(self, cfg: ComputedTorqueConfig) -> None:
        """A run-time parameter change, already validated as a whole."""
        with self._lock:
            self._ctl.reconfigure(cfg)
            self._desired.name = list(cfg.joint_names)
        c = cfg
        self.get_logger().info(
            f"model m={[c.params.m1, c.params.m2]} L={[c.params.l1, c.params.l2]} g={c.params.g:g}, "
            f"kp={list(c.kp)} kd={list(c.kd)} ki={list(c.ki)} effort_limits={list(c.effort_limits)}")


def main(args=None) -> None:
    run_node(ComputedTorqueNode, COMPUTED_TORQUE, args)


if __name__ == "__main__":
    main()
