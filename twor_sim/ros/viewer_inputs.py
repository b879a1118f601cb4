"""What the ``viewer`` node hears of its arm: ``joint_states`` (into the run's history), the
simulator's ``~/true_joint_states`` (beside a noisy measurement), a ``computed_torque``
controller's ``~/desired`` and ``/diagnostics`` (the status).

:class:`ViewerInputs` is a base class of :class:`~twor_sim.ros.viewer_node.ViewerNode`, not used
alone: :meth:`ViewerInputs._listen` subscribes once the page exists; the callbacks run in the
executor's thread and only keep the newest of each for the node's steady timer to draw. They
read the node's ``_cfg``, ``_history``, ``_selected`` and ``_sim_name``.
"""

from __future__ import annotations

import math
import time

from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from ..control.joints import Rejected, match_joints
from ..stamps import stamp_to_sec
from ..view.history import ViewerConfig, find_simulator_status

__all__ = ["ViewerInputs", "TRUTH_STALE"]

TRUTH_STALE = 1.0  # s (wall): no ~/true_joint_states for this long after joint_states: noise is off


def _diagnostics_type():
    """diagnostic_msgs' DiagnosticArray, or None where that package is not installed."""
    try:
        from diagnostic_msgs.msg import DiagnosticArray
    except ImportError:
        return None
    return DiagnosticArray


class ViewerInputs:
    """The viewer's subscriptions and what their callbacks keep."""

    def _listen(self, cfg: ViewerConfig, qos: QoSProfile) -> None:
        """Subscribe to the arm's topics (the last thing the node does at start-up)."""
        self.create_subscription(JointState, "joint_states", self._own(self._on_joint_state), qos)
        # The truth beside a noisy joint_states (the simulator publishes it only then).
        self.create_subscription(JointState, f"{cfg.simulator_node_name.rstrip('/')}/true_joint_states",
                                 self._own(self._on_true_state), qos)
        # computed_torque's ~/desired (θ_d), drawn beside θ; no other controller publishes it.
        self.create_subscription(JointState, f"{cfg.controller_node_name.rstrip('/')}/desired",
                                 self._own(self._on_desired), qos)
        diagnostic_array = _diagnostics_type()
        self._diagnostics_note = "" if diagnostic_array else "(no diagnostic_msgs: paused / held not shown)"
        if diagnostic_array is not None:
            self.create_subscription(diagnostic_array, "/diagnostics", self._on_diagnostics, 10)

    def _on_joint_state(self, msg: JointState) -> None:
        names = self._cfg.joint_names
        try:
            q, dq = match_joints(names, msg.name, msg.position, msg.velocity)
        except Rejected as e:
            self.get_logger().warning(f"rejected joint_states message: {e}", throttle_duration_sec=1.0)
            return
        dq = dq or (0.0, 0.0)
        if len(msg.effort) == len(msg.name):
            tau = tuple(float(msg.effort[list(msg.name).index(n)]) for n in names)
        else:
            tau = (math.nan, math.nan)
        t = stamp_to_sec(msg.header.stamp)
        if self._t0 is None or t < self._t0:
            self._t0 = t
        self._history.append(t - self._t0, q, dq, tau, wall=time.monotonic(), desired=self._desired)
        self._pose, self._pose_drawn, self._pose_wall = q, False, time.monotonic()

    def _on_true_state(self, msg: JointState) -> None:
        try:
            q, _ = match_joints(self._cfg.joint_names, msg.name, msg.position, msg.velocity)
        except Rejected as e:
            self.get_logger().warning(f"rejected ~/true_joint_states message: {e}", throttle_duration_sec=1.0)
            return
        self._truth, self._pose_drawn = (q, time.monotonic()), False

    @property
    def noisy(self) -> bool:
        """The simulator's sensors are noisy: its ``~/true_joint_states`` came with the newest
        ``joint_states`` (the page draws the truth as the arm, the measurement as a ghost)."""
        return self._truth is not None and self._pose_wall - self._truth[1] < TRUTH_STALE

    def _on_desired(self, msg: JointState) -> None:
        try:
            q, _ = match_joints(self._cfg.joint_names, msg.name, msg.position, msg.velocity)
        except Rejected as e:
            self.get_logger().warning(f"rejected ~/desired message: {e}", throttle_duration_sec=1.0)
            return
        self._desired, self._desired_drawn = q, False

    @property
    def desired(self) -> tuple[float, float] | None:
        """θ_d of the controller's latest ``~/desired`` (computed_torque), None before any."""
        return self._desired

    def _own(self, callback):
        """``callback`` for the node's own arm's topics, while no fleet arm is selected."""
        return lambda msg: callback(msg) if self._selected is None else None

    def _on_diagnostics(self, msg) -> None:
        statuses = [(s.name, s.message, [(kv.key, kv.value) for kv in s.values]) for s in msg.status]
        for s in msg.status:
            self._levels[s.name] = s.level[0] if isinstance(s.level, (bytes, bytearray)) else int(s.level)
        if self._selected is None:
            found = find_simulator_status(statuses, self._cfg.simulator_node_name)
        else:  # a fleet: that arm's simulator exactly (every arm's ends in /simulator)
            found = next((x for x in statuses if x[0] == self._sim_name), None)
        if found is not None:
            self._diagnostics = found
