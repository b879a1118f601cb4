"""What the controller nodes (``gravity_compensation``, ``computed_torque``) share: their
parameters bound and validated at start-up, the ``effort_commands`` publisher (one command
per accepted JointState), and the count of what they sent and rejected, each rejection
logged as a throttled warning with its reason."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from rclpy.node import Node
from rclpy.qos import QoSProfile
from std_msgs.msg import Float64MultiArray

from .binding import ConfigurationError, ParameterBinding
from .params import ParamSpec
from .runtime import DEFAULT_QOS

__all__ = ["ControllerNode"]


class ControllerNode(Node):
    """Base of the controller nodes. ``kwargs`` go to :class:`rclpy.node.Node` (context,
    parameter_overrides, namespace, ...). Raises :class:`ConfigurationError` for invalid
    parameters, before creating any topic."""

    def __init__(self, node_name: str, specs: Sequence[ParamSpec], build: Callable[[dict], object],
                 qos: QoSProfile | None = None, **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        try:
            self._binding = ParameterBinding(self, specs, build, apply=self._apply)
        except ConfigurationError:
            super().destroy_node()  # never half-start: leave nothing in the ROS graph
            raise
        self._qos = qos or DEFAULT_QOS
        self._pub = self.create_publisher(Float64MultiArray, "effort_commands", self._qos)
        self._out = Float64MultiArray()
        self._commands_sent = 0
        self._rejected = 0
        self._last_rejection = ""

    @property
    def commands_sent(self) -> int:
        return self._commands_sent

    @property
    def rejected(self) -> int:
        """Number of messages rejected so far."""
        return self._rejected

    @property
    def last_rejection(self) -> str:
        """The reason of the most recent rejection ('' if none)."""
        return self._last_rejection

    def _reject(self, what: str, reason: str) -> None:
        self._rejected += 1
        self._last_rejection = reason
        self.get_logger().warning(f"rejected {what}: {reason}", throttle_duration_sec=1.0)

    def _send(self, effort: Sequence[float]) -> None:
        """Publish one command ``[τ1, τ2]``."""
        self._out.data = [float(effort[0]), float(effort[1])]
        self._pub.publish(self._out)
        self._commands_sent += 1

    def _apply(self, config) -> None:
        """A run-time parameter change, already validated as a whole."""
        raise NotImplementedError
