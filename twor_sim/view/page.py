"""The viewer's web page on a viser server: the arm, live plots, a status table, an answer line
and the controls. Drawing only, no ROS: what the controls ask for goes to a :class:`Controls`
object through ``enqueue``. viser calls the page's callbacks from its own threads, and they
only enqueue; every other method is called from the thread that drains that queue.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

from ..model.dynamics import ArmParams
from ..names import COMPUTED_TORQUE, GRAVITY_COMPENSATION  # the controller kinds
from .computed_torque_panel import ComputedTorquePanel
from .history import RunHistory, decimate
from .live_plots import PLOT_POINTS, LivePlots
from .scene import ArmDrawing, draw_world, place_camera

__all__ = ["Page", "Controls", "PLOT_POINTS", "SETTINGS", "push_torque", "GRAVITY_COMPENSATION",
           "COMPUTED_TORQUE"]

#: The desired pose θ_d: a faint arm behind the measured one.
DESIRED_OPACITY = 0.3
#: With sensor noise: what joint_states measured, a ghost beside the truth.
MEASURED_OPACITY = 0.45
#: The page's fields that show a remote node's parameter of the same name.
SETTINGS = ("kp", "kd", "target_positions", "real_time_factor")
#: The legend while sensor noise is on (the simulator publishes ~/true_joint_states).
NOISE_LEGEND = ("**sensor noise on** — solid arm: the true state (`~/true_joint_states`, what the "
                "physics does); faint arm: what `joint_states` measured (what the controller sees). "
                "The plots show the measurement.")


class Controls(Protocol):
    """What the page's controls ask for (each called from the thread draining ``enqueue``)."""

    def set_controller(self, name: str, value, hint: str = "") -> None:
        """Set the controller's parameter ``name``; ``hint`` is added to the answer line."""

    def set_simulator(self, name: str, value) -> None:
        """Set the simulator's parameter ``name``."""

    def reset(self) -> None: ...

    def set_paused(self, paused: bool) -> None: ...

    def push(self, tau: tuple[float, float]) -> None:
        """A feed-forward pulse of ``tau`` (N·m)."""

    def move(self, positions: list[float], seconds: float) -> None:
        """A computed-torque controller to move to ``positions`` (rad) over ``seconds``."""

    def say(self, text: str) -> None:
        """Show ``text`` on the answer line (and log it)."""


def push_torque(label: str, size: float) -> tuple[float, float]:
    """The torque a push button (``"τ1 +"``, ``"τ2 −"``, ...) of ``size`` N·m stands for.

    >>> push_torque("τ1 +", 5.0), push_torque("τ2 −", 2.0)
    ((5.0, 0.0), (0.0, -2.0))
    """
    sign = 1.0 if label.endswith("+") else -1.0
    return (sign * size, 0.0) if label.startswith("τ1") else (0.0, sign * size)


class Page:
    """The page on ``server`` for an arm of model ``params``: built at once, drawn on request."""

    def __init__(self, server, params: ArmParams, controls: Controls,
                 enqueue: Callable[[Callable[[], None]], None]) -> None:
        self._server, self._controls, self._enqueue = server, controls, enqueue
        gui, scene = server.gui, server.scene
        gui.configure_theme(show_logo=False, show_share_button=False, brand_color=(30, 70, 230))
        gui.main_panel.dock_right()
        scene.set_up_direction("+y")
        self._reach = params.l1 + params.l2
        self._view = (0.0, 1.0)  # the camera's centre x and seen reach, in units of the reach
        place_camera(server, self._reach)
        server.on_client_connect(self._on_client)
        self._build_controls()
        self.plots = LivePlots(gui)
        draw_world(scene, self._reach)
        self.arm = ArmDrawing(server, params)
        self.desired: ArmDrawing | None = None  # θ_d (computed torque), drawn once it is known
        self.measured: ArmDrawing | None = None  # joint_states beside the truth, while noise is on

    # ------------------------------------------------------------------------ building
    def _build_controls(self) -> None:
        gui, controls = self._server.gui, self._controls
        self._status = gui.add_markdown("waiting for joint_states")
        self._answer = gui.add_markdown(" ")
        self._legend = gui.add_markdown(NOISE_LEGEND, visible=False)
        self._gc_folder = gui.add_folder("Target and gains")
        with self._gc_folder:
            marks = ((-math.pi, "−π"), (0.0, "0"), (math.pi, "π"))
            self._targets = [gui.add_slider(f"θ{j + 1}* (rad)", -math.pi, math.pi, 0.01, 0.0, marks=marks)
                             for j in (0, 1)]
            self._kp = gui.add_vector2("kp (N·m/rad)", (0.0, 0.0), step=0.5)
            self._kd = gui.add_vector2("kd (N·m·s/rad)", (0.0, 0.0), step=0.5)
            clear = gui.add_button("No target (gravity compensation only)")
        with gui.add_folder("Push"):
            self._push_size = gui.add_number("push torque (N·m)", 5.0, step=0.5)
            pushes = gui.add_button_group("push", ("τ1 +", "τ1 −", "τ2 +", "τ2 −"))
        with gui.add_folder("Simulation"):
            reset = gui.add_button("Reset")
            self._paused = gui.add_checkbox("Paused", False)
            self._rtf = gui.add_number("real-time factor (0: as fast as possible)", 1.0, min=0.0, step=0.5)
        self.computed_torque = ComputedTorquePanel(gui, controls, self._from_page)
        self._fields = {"kp": self._kp, "kd": self._kd, "target_positions": self._targets,
                        "real_time_factor": self._rtf}
        self.controller = GRAVITY_COMPENSATION

        for target in self._targets:
            target.on_update(self._from_page(self._send_target))
        self._kp.on_update(self._from_page(lambda: self._send_gain("kp", self._kp.value)))
        self._kd.on_update(self._from_page(lambda: self._send_gain("kd", self._kd.value)))
        clear.on_click(self._from_page(lambda: controls.set_controller("target_positions", [])))
        pushes.on_click(lambda event: self._enqueue(lambda v=event.target.value: self._push(v)))
        reset.on_click(self._from_page(lambda: controls.reset()))  # the arm shown at the click
        self._paused.on_update(self._from_page(lambda: controls.set_paused(self._paused.value)))
        self._rtf.on_update(self._from_page(
            lambda: controls.set_simulator("real_time_factor", float(self._rtf.value))))

    def _on_client(self, client) -> None:  # viser's thread: it only touches this client's camera
        self._place((client,))

    def _place(self, clients) -> None:
        centre, seen = self._view
        place_camera(self._server, seen * self._reach, clients, centre_x=centre * self._reach)

    def set_view(self, centre_x: float, seen_reach: float) -> None:
        """The camera on (centre_x, 0) seeing a reach of ``seen_reach`` (both in units of
        the arm's reach; a fleet's grid beside the arm), every open page moved there."""
        self._view = (centre_x, seen_reach)
        self._place(self._server.get_clients().values())

    def _from_page(self, action: Callable[[], None]):
        """A viser callback that enqueues ``action``, for changes made on the page (not
        those made from here, which have no client)."""
        def callback(event) -> None:
            if event.client is not None:
                self._enqueue(action)
        return callback

    # ------------------------------------------------------------------- the controls
    def _send_target(self) -> None:
        no_gain = not any(self._kp.value)
        hint = " (kp is 0, so the target has no effect: set kp, e.g. 20, and kd, e.g. 5)" if no_gain else ""
        self._controls.set_controller("target_positions", [float(s.value) for s in self._targets], hint)

    def _send_gain(self, name: str, value) -> None:
        self._controls.set_controller(name, [float(v) for v in value])

    def _push(self, label: str) -> None:
        size = float(self._push_size.value)
        if not math.isfinite(size):
            self._controls.say("**refused**: the push torque must be a finite number")
            return
        self._controls.push(push_torque(label, size))

    def show_controller(self, kind: str) -> None:
        """The controls (and the θ plot) of the controller in use: :data:`GRAVITY_COMPENSATION`
        (θ* sliders, kp, kd in N·m/rad, N·m·s/rad) or :data:`COMPUTED_TORQUE` (its gains in
        1/s², 1/s and a move; θ plotted with θ_d)."""
        if kind == self.controller:
            return
        self.controller = kind
        ct = kind == COMPUTED_TORQUE
        self._gc_folder.visible = not ct
        self.computed_torque.visible = ct
        self.plots.show_desired(ct)
        gains = self.computed_torque.fields if ct else {"kp": self._kp, "kd": self._kd}
        self._fields.update(gains)

    @property
    def fields(self) -> dict:
        """The page's fields that show a remote setting, by parameter name (:data:`SETTINGS`;
        ``target_positions``: the two θ* sliders)."""
        return dict(self._fields)

    def show_setting(self, name: str, value) -> None:
        """Show a remote node's parameter ``name`` (one of :data:`SETTINGS`; ``value`` as
        Python, None: not known) in its field, if it fits (sent nowhere)."""
        if name == "position_limits":
            if value is not None and not isinstance(value, (str, bool, int, float)) and len(value) == 4 \
                    and tuple(float(x) for x in value) != self.arm.limits:
                self.arm.draw_stops(value)
            return
        field = self._fields[name]
        if isinstance(field, list):  # the θ* sliders
            if value is not None and len(value) == len(field):
                for slider, x in zip(field, value):
                    slider.value = max(-math.pi, min(math.pi, float(x)))
        elif isinstance(value, float) and math.isfinite(value):
            field.value = value
        elif value is not None and not isinstance(value, (str, bool, int, float)) and len(value) == 2:
            field.value = tuple(float(x) for x in value)

    # ------------------------------------------------------------------------ drawing
    @property
    def watched(self) -> bool:
        """A browser has the page open now."""
        return bool(self._server.get_clients())

    def show_answer(self, text: str) -> None:
        self._answer.content = text

    def draw_plots(self, history: RunHistory, status: str) -> None:
        """The status (Markdown), the plots and the end effector's trace from ``history``."""
        self._status.content = status
        n = len(history)
        if n < 2:
            return
        k = decimate(n, PLOT_POINTS)
        self.plots.draw(history, k, desired=self.controller == COMPUTED_TORQUE)
        params = self.arm.params
        self.arm.draw_trace(history.tip_trace((params.l1, params.l2))[k])

    def draw_desired(self, q) -> None:
        """The desired pose θ_d (a computed-torque controller's), a faint arm beside θ."""
        if self.desired is None:
            self.desired = ArmDrawing(self._server, self.arm.params, prefix="/desired",
                                      opacity=DESIRED_OPACITY, trace_prefix="/desired_trace")
        self.desired.draw(q)

    def draw_measured(self, q) -> None:
        """With sensor noise: ``q`` (joint_states, measured) as a faint ghost beside the arm
        (drawn at the truth), and the legend that says which is which."""
        if self.measured is None:
            self.measured = ArmDrawing(self._server, self.arm.params, prefix="/measured",
                                       opacity=MEASURED_OPACITY, trace_prefix="/measured_trace")
        self.measured.draw(q)
        self._show_measured(True)

    def hide_measured(self) -> None:
        """No sensor noise (joint_states is the truth): no ghost, no legend."""
        if self.measured is not None:
            self._show_measured(False)

    def _show_measured(self, shown: bool) -> None:
        if self._legend.visible != shown:
            self._legend.visible = shown
            for handle in (*self.measured.masses, *self.measured.links):
                handle.visible = shown

    @property
    def noise_legend_shown(self) -> bool:
        return bool(self._legend.visible)

    def redraw_model(self, params: ArmParams) -> None:
        """Everything that depends on the model drawn again for ``params`` (every open
        page's camera back to the face-on view of the new reach)."""
        self._reach = params.l1 + params.l2
        self._place(self._server.get_clients().values())
        draw_world(self._server.scene, self._reach)  # the same names: replaced
        self.arm.rebuild(params)
        for other in (self.desired, self.measured):
            if other is not None:
                other.rebuild(params)
