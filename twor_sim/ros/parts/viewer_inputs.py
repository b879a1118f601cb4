"""What the ``viewer`` node hears of the arm it shows: ``joint_states``, the simulator's
``~/true_joint_states``, a ``computed_torque`` controller's ``~/desired`` and ``/diagnostics``.
The callbacks run in the executor's thread and only keep the newest of each.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from ...control.joints import Rejected, match_joints
from ...stamps import stamp_to_sec
from ...view.history import RunHistory, ViewerConfig, find_simulator_status

__all__ = ["ViewerInputs", "TRUTH_STALE"]

#: Wall seconds without ~/true_joint_states (joint_states still coming) after which noise is taken as off.
TRUTH_STALE = 1.0


def _diagnostics_type():
    """diagnostic_msgs' DiagnosticArray, or None where that package is not installed."""
    try:
        from diagnostic_msgs.msg import DiagnosticArray
    except ImportError:
        return None
    return DiagnosticArray


class ViewerInputs:
    """The newest of what ``node`` hears of the arm shown: ``pose`` (θ of the newest sample,
    into ``history``), ``truth`` ((θ, wall s) of the newest ``~/true_joint_states``),
    ``desired`` (θ_d), ``diagnostics`` (the shown simulator's status), ``levels`` (every
    simulator's /diagnostics level, by node name). ``config()`` is the viewer's configuration
    in force."""

    def __init__(self, node: Node, config: Callable[[], ViewerConfig], history: RunHistory) -> None:
        self._node, self._config, self._history = node, config, history
        self.pose: tuple[float, float] | None = None
        self.pose_wall = 0.0  # wall time of the newest joint_states
        self.pose_drawn = True  # ... already drawn for the pages open now
        self.truth: tuple[tuple[float, float], float] | None = None
        self.desired: tuple[float, float] | None = None
        self.desired_drawn = True
        self.diagnostics = None
        self.diagnostics_note = ""
        self.levels: dict[str, int] = {}
        self.arm: str | None = None  # a fleet's arm shown (namespace), None: the node's own
        self._simulator = config().simulator_node_name
        self._t0: float | None = None

    def listen(self, qos: QoSProfile) -> None:
        """Subscribe to the node's own arm's topics (the last thing the node does at start-up)."""
        node, cfg = self._node, self._config()
        node.create_subscription(JointState, "joint_states", self._own(self.on_joint_state), qos)
        # The truth beside a noisy joint_states (the simulator publishes it only then).
        node.create_subscription(JointState, f"{cfg.simulator_node_name.rstrip('/')}/true_joint_states",
                                 self._own(self.on_true_state), qos)
        # computed_torque's ~/desired (θ_d), drawn beside θ; no other controller publishes it.
        node.create_subscription(JointState, f"{cfg.controller_node_name.rstrip('/')}/desired",
                                 self._own(self.on_desired), qos)
        diagnostic_array = _diagnostics_type()
        self.diagnostics_note = "" if diagnostic_array else "(no diagnostic_msgs: paused / held not shown)"
        if diagnostic_array is not None:
            node.create_subscription(diagnostic_array, "/diagnostics", self._on_diagnostics, 10)

    def show_arm(self, ns: str, simulator: str) -> None:
        """From now on the arm shown is a fleet's arm ``ns`` (its simulator node ``simulator``):
        what was kept of the previous one is forgotten."""
        self.arm, self._simulator = ns, simulator
        self._history.clear()
        self._t0 = self.pose = self.desired = self.truth = self.diagnostics = None

    @property
    def noisy(self) -> bool:
        """The simulator's sensors are noisy: its ``~/true_joint_states`` came with the newest
        ``joint_states`` (the page draws the truth as the arm, the measurement as a ghost)."""
        return self.truth is not None and self.pose_wall - self.truth[1] < TRUTH_STALE

    def on_joint_state(self, msg: JointState) -> None:
        names = self._config().joint_names
        try:
            q, dq = match_joints(names, msg.name, msg.position, msg.velocity)
        except Rejected as e:
            self._node.get_logger().warning(f"rejected joint_states message: {e}", throttle_duration_sec=1.0)
            return
        dq = dq or (0.0, 0.0)
        if len(msg.effort) == len(msg.name):
            tau = tuple(float(msg.effort[list(msg.name).index(n)]) for n in names)
        else:
            tau = (math.nan, math.nan)
        t = stamp_to_sec(msg.header.stamp)
        if self._t0 is None or t < self._t0:
            self._t0 = t
        self._history.append(t - self._t0, q, dq, tau, wall=time.monotonic(), desired=self.desired)
        self.pose, self.pose_drawn, self.pose_wall = q, False, time.monotonic()

    def on_true_state(self, msg: JointState) -> None:
        try:
            q, _ = match_joints(self._config().joint_names, msg.name, msg.position, msg.velocity)
        except Rejected as e:
            self._node.get_logger().warning(f"rejected ~/true_joint_states message: {e}",
                                            throttle_duration_sec=1.0)
            return
        self.truth, self.pose_drawn = (q, time.monotonic()), False

    def on_desired(self, msg: JointState) -> None:
        try:
            q, _ = match_joints(self._config().joint_names, msg.name, msg.position, msg.velocity)
        except Rejected as e:
            self._node.get_logger().warning(f"rejected ~/desired message: {e}", throttle_duration_sec=1.0)
            return
        self.desired, self.desired_drawn = q, False

    def _own(self, callback):
        """``callback`` for the node's own arm's topics, while no fleet arm is shown."""
        return lambda msg: callback(msg) if self.arm is None else None

    def _on_diagnostics(self, msg) -> None:
        statuses = [(s.name, s.message, [(kv.key, kv.value) for kv in s.values]) for s in msg.status]
        for s in msg.status:
            self.levels[s.name] = s.level[0] if isinstance(s.level, (bytes, bytearray)) else int(s.level)
        if self.arm is None:
            found = find_simulator_status(statuses, self._config().simulator_node_name)
        else:  # a fleet: that arm's simulator exactly (every arm's ends in /simulator)
            found = next((x for x in statuses if x[0] == self._simulator), None)
        if found is not None:
            self.diagnostics = found
