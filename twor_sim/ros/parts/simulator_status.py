"""What the ``simulator`` node says about itself: ``/diagnostics`` (one status named after the
node, hardware_id ``twor_sim``) and the log lines of the command status and of the loop's
trouble (docs/interface.md, node ``simulator``)."""

from __future__ import annotations

import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import QoSProfile
from std_msgs.msg import Header

from ...sim.sample_loop import SampleLoop
from ...sim.status import Status, StatusMonitor, command_status_log, plan_warnings
from ...sim.time_modes import Plan
from ..process.subscription_thread import NO_PUBLISHER_EVENTS

__all__ = ["SimulatorStatus", "WARN_EVERY_NS", "HARDWARE_ID", "diagnostic_array"]

#: At most one warning of the loop's trouble (fell behind, no answer) this often.
WARN_EVERY_NS = 5_000_000_000
#: The ``hardware_id`` of every status the package publishes on /diagnostics.
HARDWARE_ID = "twor_sim"


def diagnostic_array(status: Status, name: str, stamp: Time) -> DiagnosticArray:
    """``status`` as a DiagnosticArray; ``name`` is the node's fully qualified name."""
    return DiagnosticArray(header=Header(stamp=stamp), status=[DiagnosticStatus(
        level=bytes([status.level]), name=name, message=status.message, hardware_id=HARDWARE_ID,
        values=[KeyValue(key=k, value=v) for k, v in status.values])])


class SimulatorStatus:
    """The status of ``loop``, said by ``node``. Every method but :meth:`warn` runs while the
    node's lock is held (the loop is read)."""

    def __init__(self, node: Node, loop: SampleLoop, qos: QoSProfile) -> None:
        self._node, self._loop, self._sim = node, loop, loop.sim
        self._pub = node.create_publisher(DiagnosticArray, "/diagnostics", qos,
                                          event_callbacks=NO_PUBLISHER_EVENTS)
        self._monitor = StatusMonitor()
        self._last_status = loop.sim.command_status
        self._quiet_until_ns = 0

    def command_changed(self) -> None:
        """Log a change of the command status (a hold released, a timeout) and diagnose."""
        status = self._loop.sim.command_status
        if status == self._last_status:
            return
        line = command_status_log(self._last_status, status, self._loop.config.command_timeout)
        self._last_status = status
        if line is not None and line[0] == "warning":  # throttled: a wall-clock controller in fast mode
            self._node.get_logger().warning(line[1], throttle_duration_sec=5.0)
        elif line is not None:
            self._node.get_logger().info(line[1], throttle_duration_sec=5.0)
        self.diagnose()

    def after_reset(self) -> None:
        self._last_status = self._loop.sim.command_status
        self.diagnose()

    def after_plan(self, plan: Plan) -> bool:
        """After a wake-up's plan: whether it went wrong (then :meth:`warn` it, lock released)."""
        if self._sim.command_status != self._last_status:
            self.command_changed()
        if plan.dropped or plan.timed_out:
            self._monitor.dropped(time.monotonic_ns(), plan.dropped)
            self.diagnose()
            return True
        return False

    def warn(self, plan: Plan) -> None:
        """The plan's warnings, at most once per :data:`WARN_EVERY_NS` (a throttle of our own:
        rclpy's inspects the caller's frame on every call, on a thread already behind)."""
        now = time.monotonic_ns()
        if now < self._quiet_until_ns:
            return
        self._quiet_until_ns = now + WARN_EVERY_NS
        timing = self._loop.timing
        for warning in plan_warnings(plan, self._loop.config.physics_rate, timing.lockstep_timeout):
            self._node.get_logger().warning(warning)

    def fault(self, message: str) -> None:
        """A sample diverged: the loop holds until ``~/reset``."""
        self._node.get_logger().error(f"{message}; paused until ~/reset")
        self.diagnose()

    def diagnose(self, periodic: bool = False) -> None:
        """Publish the status on /diagnostics if it changed, or ``periodic``."""
        loop = self._loop
        status = self._monitor.check(time.monotonic_ns(), loop.sim, loop.mode, loop.timing, loop.paused,
                                    periodic)
        if status is not None:
            node = self._node
            self._pub.publish(diagnostic_array(status, node.get_fully_qualified_name(),
                                               node.get_clock().now().to_msg()))
