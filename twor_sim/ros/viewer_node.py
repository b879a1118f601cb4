"""ROS 2 node ``viewer``: the arm live in a web browser (``ros2 run twor_sim viewer_node``, then
open the URL it logs), drawn with viser.

The page shows the arm (or a fleet's arms, found from the ROS graph) with its plots and
status, and acts only through ROS interfaces: the controller's parameters, a push on
``feedforward_efforts``, the simulator's services and ``real_time_factor``. viser's callbacks
only queue actions; everything ROS and every drawing runs in the executor's thread, from a
steady-clock timer. Served on ``host`` (default 127.0.0.1: this machine only); parameters in
docs/interface.md.
"""

from __future__ import annotations

import contextlib
import queue
from collections.abc import Callable

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile

from ..names import VIEWER
from ..view import server as serving
from ..view.history import RunHistory, ViewerConfig, status_line, status_table
from ..view.page import Page
from .params.binding import ConfigurationError, ParameterBinding, reason_of
from .params.viewer import SPECS, build_config
from .parts.arm_controls import ArmControls
from .parts.fleet_page import FleetPage
from .parts.viewer_inputs import ViewerInputs
from .process.runtime import DEFAULT_QOS, run_node

__all__ = ["ViewerNode", "main", "SPECS", "build_config"]

#: Wall seconds between drawing updates (the steady timer's period).
TICK = 0.05
#: Ticks between plot and status updates.
PLOT_EVERY = 4
#: Ticks between readings of the simulator's ``position_limits`` (they can change at run time).
LIMITS_EVERY = 40
#: Ticks between scans of the ROS graph for a fleet's arms.
SCAN_EVERY = 20


class ViewerNode(Node):
    """The ``viewer`` node; ``kwargs`` go to :class:`rclpy.node.Node`. Raises
    :class:`ConfigurationError` for invalid parameters (or viser missing), before
    serving anything."""

    def __init__(self, *, node_name: str = VIEWER, qos: QoSProfile | None = None, **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        qos = qos or DEFAULT_QOS
        self._server = None
        try:
            serving.import_viser()
            self._binding = ParameterBinding(self, SPECS, build_config, apply=self._apply)
        except (serving.ServeError, ConfigurationError) as e:  # viser missing, or invalid parameters
            super().destroy_node()
            raise ConfigurationError(reason_of(e)) from None
        self._cfg = cfg = self._binding.config
        self._history = RunHistory(cfg.history, cfg.params)
        self._inputs = ViewerInputs(self, lambda: self._cfg, self._history)
        self._had_pages = False
        self._actions: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self._ticks = 0
        own = ArmControls(self, cfg.simulator_node_name, cfg.controller_node_name, qos,
                     say=self._say, on_reset=self._history.clear, joint_names=cfg.joint_names)
        self._fleet: FleetPage | None = None
        try:
            self._server = serving.serve(cfg.host, cfg.port)
        except ValueError as e:  # InvalidValue (host) or ServeError
            super().destroy_node()
            raise ConfigurationError(reason_of(e)) from None
        try:
            shown = _SelectedArmControls(lambda: own if self._fleet is None else self._fleet.controls)
            self._page = Page(self._server, cfg.params, shown, self._actions.put)
            # The fleet: with arms found in other namespaces than the node's own, the page
            # shows them all (a grid) and the selected one large.
            self._fleet = FleetPage(self, qos, lambda: self._cfg, self._inputs, self._page, self._server,
                                    self._actions.put, self._say, own, self._history.clear)
        except BaseException:
            self._stop_server()
            super().destroy_node()
            raise
        self.create_timer(TICK, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"the arm in the browser: {self.url}")
        self._inputs.listen(qos)  # subscribed last, once the page exists (a test can wait for this)

    # ----------------------------------------------------------------- read-only view
    @property
    def config(self) -> ViewerConfig:
        return self._cfg

    @property
    def port(self) -> int:
        """The TCP port actually served (``port`` 0 or taken: another one)."""
        return self._server.get_port()

    @property
    def url(self) -> str:
        return serving.page_url(self._cfg.host, self.port)

    @property
    def status(self) -> str:
        """The status in one line, as of now (the page shows it as :attr:`status_table`)."""
        return self._status(status_line)

    @property
    def status_table(self) -> str:
        """The page's status as a small table (state, simulated time, real-time factor,
        command, fault), as of now."""
        return self._status(status_table)

    def _status(self, show: Callable[..., str]) -> str:
        h, inputs = self._history, self._inputs
        t_now = float(h.times()[-1]) if len(h) else None
        return show(t_now, h.real_time_factor(), inputs.diagnostics, inputs.diagnostics_note)

    @property
    def inputs(self) -> ViewerInputs:
        """What the node heard last of the arm shown (pose, truth, θ_d, status)."""
        return self._inputs

    @property
    def fleet(self) -> FleetPage:
        """The page's fleet (its grid, the arm selected, every arm's ArmControls)."""
        return self._fleet

    @property
    def history(self) -> RunHistory:
        """The samples behind the plots and the trace (read it from the executor's thread)."""
        return self._history

    @property
    def controller_kind(self) -> str:
        """The controller whose controls the page shows (``gravity_compensation`` or
        ``computed_torque``: the one that publishes ``~/desired``)."""
        return self._page.controller

    def _apply(self, cfg: ViewerConfig) -> None:
        old, self._cfg = self._cfg, cfg
        self._history.params = cfg.params
        if cfg.history != old.history:
            self._history.window = cfg.history
        if cfg.params != old.params:
            self._actions.put(lambda: self._page.redraw_model(cfg.params))

    def _say(self, text: str) -> None:
        self._page.show_answer(text)
        self.get_logger().info(f"page: {text}")

    # --------------------------------------------------------------- the steady timer
    def _tick(self) -> None:
        while not self._actions.empty():  # (this thread alone takes from the queue)
            self._actions.get_nowait()()
        fleet, controls, page, inputs = self._fleet, self._fleet.controls, self._page, self._inputs
        for r in fleet.all_controls:  # a push on an arm no longer selected still ends
            r.tick()
        self._ticks += 1
        if self._ticks % SCAN_EVERY == 1:
            fleet.scan()
            controls = fleet.controls
        if self._ticks % PLOT_EVERY == 0 and not controls.synced:
            controls.read_settings(page.show_setting)
        elif self._ticks % LIMITS_EVERY == 0:  # the stops can change at run time
            controls.read_simulator("position_limits", page.show_setting)
        if self._ticks % PLOT_EVERY == 0:
            kind = controls.controller_kind()
            if kind != page.controller:
                page.show_controller(kind)
                controls.synced = False  # show that controller's gains
        pages = page.watched
        first_look, self._had_pages = pages and not self._had_pages, pages
        if not pages:
            return  # nobody is looking: draw nothing (the next tick with a page draws it all)
        if inputs.pose is not None and (first_look or not inputs.pose_drawn):
            if inputs.noisy:
                page.arm.draw(inputs.truth[0])
                page.draw_measured(inputs.pose)
            else:
                page.arm.draw(inputs.pose)
                page.hide_measured()
            inputs.pose_drawn = True
        if inputs.desired is not None and (first_look or not inputs.desired_drawn):
            page.draw_desired(inputs.desired)
            inputs.desired_drawn = True
        if first_look or self._ticks % PLOT_EVERY == 0:
            page.draw_plots(self._history, self.status_table)
            fleet.draw(first_look)

    # ------------------------------------------------------------------------ the end
    def _stop_server(self) -> None:
        server, self._server = self._server, None
        if server is not None:
            serving.stop(server)

    def destroy_node(self) -> None:
        self._stop_server()
        super().destroy_node()


class _SelectedArmControls:
    """The page's controls: the :class:`ArmControls` of the arm shown now (a fleet's selected one)."""

    def __init__(self, current: Callable[[], ArmControls]) -> None:
        self._current = current

    def __getattr__(self, name):
        return getattr(self._current(), name)


def main(args=None) -> None:
    # viser first (its import is most of the viewer's start-up), while a signal still ends the
    # console script at once (runtime.warm_up's window): imported in the node's constructor,
    # a stop asked for during the import would wait for it.
    with contextlib.suppress(serving.ServeError):  # (missing: the node says so, status 2)
        serving.import_viser()
    run_node(ViewerNode, VIEWER, args)


if __name__ == "__main__":
    main()
