"""The viewer's fleet: every arm found in the ROS graph (:func:`twor_sim.view.fleet.find_arms`),
each arm's latest pose and its /diagnostics level, for the page's grid of small arms. It
only finds and follows the arms; the viewer re-targets its page to the one selected.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from ...control.joints import Rejected, match_joints
from ...names import COMPUTED_TORQUE, GRAVITY_COMPENSATION, SIMULATOR
from ...view.fleet import FLEET_CENTRE, FLEET_REACH, FleetGrid, find_arms, natural_order
from .arm_controls import ArmControls
from .viewer_inputs import ViewerInputs

__all__ = ["FleetPage", "NO_STOPS"]

#: ``position_limits`` without any stop (an arm just selected shows none until its own are read).
NO_STOPS = [-math.inf, math.inf, -math.inf, math.inf]


class FleetPage:
    """The viewer's fleet on its page: the grid of the arms found below ``node``'s namespace
    (:meth:`scan`), the selected one drawn large, the page's plots and controls
    (:attr:`controls`) re-targeted to it. Without arms in other namespaces than the node's own
    it does nothing (the page is one arm's). Every method runs in the executor's thread."""

    def __init__(self, node: Node, qos: QoSProfile, config, inputs: ViewerInputs, page, server,
                 queue_action: Callable, say: Callable[[str], None], own: ArmControls,
                 on_reset: Callable[[], None]) -> None:
        self._node, self._qos, self._config, self._inputs = node, qos, config, inputs
        self._page, self._server, self._queue_action, self._say = page, server, queue_action, say
        self._on_reset = on_reset
        self._found: list[str] = []  # every arm found so far (added, never dropped)
        self._graph_nodes: list = []  # (name, namespace) as of the last scan
        self._grid: FleetGrid | None = None
        self._poses: dict = {}  # newest pose of each arm not yet drawn in the grid
        self._joint_states: dict = {}  # every fleet arm's joint_states subscription
        self._subs: dict = {}
        self._by_arm: dict = {None: own}  # by arm namespace (None: the node's own arm)
        self.controls = own  # the ArmControls of the arm shown

    @property
    def all_controls(self) -> list[ArmControls]:
        """Every arm's ArmControls made so far (a push on an arm no longer selected still ends)."""
        return list(self._by_arm.values())

    @property
    def arms(self) -> list[str]:
        """The fleet's arms (namespaces) on the page; [] without a fleet."""
        return list(self._grid.arms) if self._grid is not None else []

    @property
    def grid(self) -> FleetGrid | None:
        """The page's grid of small arms, None without a fleet."""
        return self._grid

    @property
    def selected(self) -> str | None:
        """The fleet's arm drawn large (its plots and controls), None without a fleet."""
        return self._inputs.arm

    def _on_sample(self, ns: str, msg: JointState) -> None:
        if self._grid is None:
            return
        if ns == self._inputs.arm:
            self._inputs.on_joint_state(msg)
        names = self._config().joint_names
        try:
            self._poses[ns] = match_joints(names, msg.name, msg.position, msg.velocity)[0]
        except Rejected:
            pass  # said by the selected arm's handler; the grid keeps its last pose

    def scan(self) -> None:
        """Look at the ROS graph for arms (about once a second); the first fleet arm found is
        selected."""
        node, own = self._node, self._node.get_namespace()
        topics = [name for name, _ in node.get_topic_names_and_types()]
        self._graph_nodes = node.get_node_names_and_namespaces()
        found = find_arms(topics, self._graph_nodes, SIMULATOR, under=own)
        new = [ns for ns in found if ns not in self._found]
        if not new:
            return
        arms = self._found = sorted(self._found + new, key=natural_order)
        if not any(ns != own for ns in arms):
            return  # the node's own arm only: a one-arm page
        if self._grid is None:
            self._grid = FleetGrid(self._server, self._config().params, self.select, self._queue_action)
            self._page.set_view(FLEET_CENTRE, FLEET_REACH)
        self._grid.set_arms(arms)
        for ns in arms:
            if ns not in self._joint_states:
                self._joint_states[ns] = node.create_subscription(
                    JointState, f"{ns.rstrip('/')}/joint_states", lambda msg, ns=ns: self._on_sample(ns, msg),
                    self._qos)
        if self._inputs.arm is None:
            self.select(arms[0])

    def select(self, ns: str) -> None:
        """Draw the fleet's arm ``ns`` large, with its plots; the controls act on it."""
        inputs = self._inputs
        if self._grid is None or ns not in self._grid.arms or ns == inputs.arm:
            return
        cfg = self._config()
        prefix = ns.rstrip("/")
        # its controller: computed_torque, else gravity_compensation, else the configured one's name
        here = {name for name, space in self._graph_nodes if (space.rstrip("/") or "/") == ns}
        controller = next((c for c in (COMPUTED_TORQUE, GRAVITY_COMPENSATION) if c in here),
                          cfg.controller_node_name.rstrip("/").rsplit("/", 1)[-1])
        simulator = f"{prefix}/{SIMULATOR}"
        if ns not in self._by_arm:
            self._by_arm[ns] = ArmControls(self._node, simulator, f"{prefix}/{controller}", self._qos,
                                       say=self._say, on_reset=self._on_reset,
                                       joint_names=cfg.joint_names, topics=prefix or "/")

            def chosen(callback, ns=ns):
                return lambda msg: callback(msg) if inputs.arm == ns else None
            self._subs[ns] = (
                self._node.create_subscription(JointState, f"{simulator}/true_joint_states",
                                               chosen(inputs.on_true_state), self._qos),
                self._node.create_subscription(JointState, f"{prefix}/{controller}/desired",
                                               chosen(inputs.on_desired), self._qos))
        self.controls = self._by_arm[ns]
        self.controls.synced = False  # show this arm's settings
        inputs.show_arm(ns, simulator)
        self._page.arm.draw_stops(NO_STOPS)
        self._page.hide_measured()
        self._grid.dropdown.value = ns
        self._say(f"arm {ns}")

    def draw(self, everything: bool) -> None:
        """Draw the grid: the poses that came since the last draw (``everything``: all) and
        each arm's status level."""
        grid = self._grid
        if grid is None:
            return
        if everything:
            self._poses.update({ns: arm.pose for ns, arm in grid.arms.items() if hasattr(arm, "pose")})
        poses, self._poses = self._poses, {}
        for ns, q in poses.items():
            grid.draw(ns, q)
        levels = self._inputs.levels
        for ns in grid.arms:
            grid.set_status(ns, levels.get(f"{ns.rstrip('/')}/{SIMULATOR}"))
