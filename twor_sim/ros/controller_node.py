"""The base of the controller nodes (``gravity_compensation``, ``computed_torque``).

It binds and validates their parameters, publishes ``effort_commands`` (one command per
accepted JointState), counts what they sent and rejected (each rejection a throttled
warning with its reason), and takes ``joint_states`` on a subscription thread; the other
topics and the parameters stay on the executor, and every callback holds the node's
``_lock``. If that thread fails, the node logs it (FATAL) and shuts its context down.
"""

from __future__ import annotations

import threading
import traceback
from collections.abc import Callable, Sequence

from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from .params.binding import ConfigurationError, ParameterBinding
from .params.specs import ParamSpec
from .process.runtime import DEFAULT_QOS, register_stop
from .process.subscription_thread import NO_PUBLISHER_EVENTS, SubscriptionThread, ThreadedSubscriptions

__all__ = ["ControllerNode"]


class ControllerNode(Node):
    """Base of the controller nodes. ``kwargs`` go to :class:`rclpy.node.Node` (context,
    parameter_overrides, namespace, ...). Raises :class:`ConfigurationError` for invalid
    parameters, before creating any topic. ``subscription_thread``: a
    :class:`~twor_sim.ros.process.subscription_thread.SubscriptionThread` shared with other nodes that takes
    ``joint_states`` (its owner starts and stops it); by default a thread of the node's own."""

    def __init__(self, node_name: str, specs: Sequence[ParamSpec], build: Callable[[dict], object],
                 qos: QoSProfile | None = None, subscription_thread: SubscriptionThread | None = None,
                 **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self._subs = None
        self._lock = threading.Lock()  # the subscription thread's callbacks vs the executor's
        self._failed = False
        try:
            self._binding = ParameterBinding(self, specs, build, apply=self._apply)
        except ConfigurationError:
            super().destroy_node()  # never half-start: leave nothing in the ROS graph
            raise
        self._qos = qos or DEFAULT_QOS
        self._pub = self.create_publisher(Float64MultiArray, "effort_commands", self._qos,
                                          event_callbacks=NO_PUBLISHER_EVENTS)
        self._out = Float64MultiArray(data=[0.0, 0.0])  # refilled in place per command
        self._subs = ThreadedSubscriptions(self, "twor_sim_joint_states", on_error=self._fail,
                                           thread=subscription_thread)
        register_stop(self, self._subs.stop, ask=self._subs.ask_stop)  # the runtime's stop order
        self._commands_sent = 0
        self._rejected = 0
        self._last_rejection = ""

    @property
    def failed(self) -> bool:
        """True once the subscription thread has died of an unexpected error (context shut down)."""
        return self._failed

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
        data = self._out.data
        data[0], data[1] = effort[0], effort[1]
        self._pub.publish(self._out)
        self._commands_sent += 1

    def _answer_joint_states(self, callback: Callable[[object], None]) -> None:
        """Take ``joint_states`` on the subscription thread and start it (the subclass's last step)."""
        self._subs.subscribe(JointState, "joint_states", callback, self._qos)
        self._subs.start()

    def _fail(self, error: BaseException) -> None:
        if not self.context.ok():
            return  # shutting down: a consequence of that
        self._failed = True
        self.get_logger().fatal(f"subscription thread failed: {error!r}; shutting down\n"
                                f"{traceback.format_exc()}")
        self.context.try_shutdown()

    def destroy_node(self) -> None:
        if self._subs is not None:
            self._subs.stop()
        super().destroy_node()

    def _apply(self, config) -> None:
        """A run-time parameter change, already validated as a whole."""
        raise NotImplementedError
