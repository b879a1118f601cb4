"""ROS 2 node ``gravity_compensation``: makes the arm weightless (``ros2 run twor_sim
gravity_compensation_node``). A shell over :mod:`twor_sim.control.gravity_compensation`
(the law, τ = G(θ) + Kp (θ* − θ) − Kd θ̇ + τ_ff) on
:class:`~twor_sim.ros.controller_node.ControllerNode` (one command per JointState), τ_ff from
``feedforward_efforts``. Topics, parameters and the rules for bad input: docs/interface.md.
"""

from __future__ import annotations

from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ..control.gravity_compensation import (
    GravityCompensationConfig,
    LatestFeedforward,
    gravity_compensation_effort,
    validate_feedforward,
)
from ..control.joints import Rejected, match_joints
from ..names import GRAVITY_COMPENSATION
from ..stamps import stamp_to_ns
from .controller_node import ControllerNode
from .params.controllers import GRAVITY_COMPENSATION_SPECS as SPECS
from .params.controllers import build_gravity_compensation_config as build_config
from .process.runtime import run_node

__all__ = ["GravityCompensationNode", "main", "SPECS", "build_config"]


class GravityCompensationNode(ControllerNode):
    """The ``gravity_compensation`` node; arguments and errors as :class:`ControllerNode`'s."""

    def __init__(self, *, node_name: str = GRAVITY_COMPENSATION, qos: QoSProfile | None = None,
                 **kwargs) -> None:
        super().__init__(node_name, SPECS, build_config, qos, **kwargs)
        self._cfg: GravityCompensationConfig = self._binding.config
        self._ff = LatestFeedforward()
        self._last_stamp_ns: int | None = None
        self.create_subscription(Float64MultiArray, "feedforward_efforts", self._on_feedforward, self._qos)
        self._answer_joint_states(self._on_joint_state)

    @property
    def config(self) -> GravityCompensationConfig:
        return self._cfg

    def _on_joint_state(self, msg: JointState) -> None:
        with self._lock:
            cfg = self._cfg
            stamp_ns = stamp_to_ns(msg.header.stamp)
            self._last_stamp_ns = stamp_ns
            try:
                q, dq = match_joints(cfg.joint_names, msg.name, msg.position, msg.velocity)
                was_active = self._ff.active
                ff = self._ff.value_at(stamp_ns, cfg.feedforward_timeout_ns)
                if was_active and not self._ff.active:
                    self.get_logger().info(
                        f"feed-forward older than {cfg.feedforward_timeout:g} s: dropped to zero")
                tau = gravity_compensation_effort(cfg, q, dq, ff)
            except Rejected as e:
                self._reject("joint_states message (no command sent)", str(e))
                return
            self._send(tau)

    def _on_feedforward(self, msg: Float64MultiArray) -> None:
        try:
            value = validate_feedforward(msg.data)
        except Rejected as e:
            with self._lock:
                self._reject("feed-forward (keeping the previous one)", str(e))
            return
        with self._lock:
            self._ff.set(value, self._last_stamp_ns)

    def _apply(self, cfg: GravityCompensationConfig) -> None:
        """A run-time parameter change, already validated as a whole."""
        with self._lock:
            self._cfg = cfg
        arm = cfg.params
        self.get_logger().info(
            f"model m={[arm.m1, arm.m2]} L={[arm.l1, arm.l2]} g={arm.g:g}, "
            f"kp={list(cfg.kp)} kd={list(cfg.kd)} target={list(cfg.target_positions or [])}")


def main(args=None) -> None:
    run_node(GravityCompensationNode, GRAVITY_COMPENSATION, args)


if __name__ == "__main__":
    main()
