"""The ``simulator`` node's services and status (docs/interface.md, "Node simulator"):
``~/reset`` and ``~/set_paused``, what ``/diagnostics`` says and when (over
:class:`twor_sim.sim.health.HealthMonitor`), and the command status's log lines.

:class:`SimulatorServices` is a base class of
:class:`~twor_sim.ros.simulator_node.SimulatorNode`, not used alone (like
:class:`~twor_sim.ros.simulator_extras.SimulatorExtras`): it uses the node's ``_lock``,
``_sim``, ``_sensors``, ``_mode``, ``_cfg``, ``_paused``, ``_health``, ``_last_status``,
``_diag_pub`` and ``_wake()``; every method but the callbacks runs with the lock held.
"""

from __future__ import annotations

import time

from std_srvs.srv import SetBool, Trigger

from ..sim.health import command_status_log
from .diagnostics import diagnostic_array

__all__ = ["SimulatorServices"]


class SimulatorServices:
    """``~/reset``, ``~/set_paused`` and the status of a
    :class:`~twor_sim.ros.simulator_node.SimulatorNode`."""

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._lock.counted():
            was, now = self._halted(), time.monotonic_ns()
            self._sim.reset()
            self._sensors.reset()
            self._mode.reset(now)
            if was is not None and self._halted() is None:  # it was the fault: running again
                self._mode.resume(now, self._sim.steps)
            self._last_status = self._sim.command_status
            self._diagnose()
        self._wake()
        response.success = True
        response.message = "state reset to initial_positions / initial_velocities; commands cleared"
        self.get_logger().info(response.message)
        return response

    def _on_set_paused(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        with self._lock.counted():
            was = self._halted()
            self._paused = bool(request.data)
            if was is not None and self._halted() is None:
                self._mode.resume(time.monotonic_ns(), self._sim.steps)
            self._diagnose()
        self._wake()
        response.success = True
        response.message = "paused" if self._paused else "running"
        return response

    def _report_status(self) -> None:
        status = self._sim.command_status
        if status == self._last_status:
            return
        line = command_status_log(self._last_status, status, self._cfg.sim.command_timeout)
        self._last_status = status
        if line is not None and line[0] == "warning":  # throttled: a wall-clock controller in fast mode
            self.get_logger().warning(line[1], throttle_duration_sec=5.0)
        elif line is not None:
            self.get_logger().info(line[1], throttle_duration_sec=5.0)
        self._diagnose()

    def _diagnose(self, periodic: bool = False) -> None:
        """Publish the status on /diagnostics if it changed, or ``periodic`` (lock held)."""
        status = self._health.check(time.monotonic_ns(), self._sim, self._mode, self._cfg.timing,
                                    self._paused, periodic)
        if status is not None:
            self._diag_pub.publish(diagnostic_array(status, self.get_fully_qualified_name(),
                                                    self.get_clock().now().to_msg()))

    def _on_diagnostics_timer(self) -> None:
        with self._lock.counted():
            self._diagnose(periodic=True)
