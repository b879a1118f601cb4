"""The viewer's web page on a viser server: the arm (:mod:`twor_sim.view.scene`), live plots
of θ, θ̇, the applied τ and the total energy, a status table, an answer line and the
controls. Drawing only, no ROS: what the controls ask for goes to a :class:`Controls`
object (in the node, :class:`twor_sim.ros.remote.Remote`), through ``enqueue``.

Threads: viser calls the page's callbacks from its own threads; they only hand an action
to ``enqueue`` (the node's queue, drained in its executor's thread). Every other method is
called from the thread that drains that queue.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

import numpy as np

from ..model.dynamics import ArmParams
from .history import RunHistory, decimate
from .scene import MASS_COLOURS, ArmDrawing, draw_world, place_camera

__all__ = ["Page", "Controls", "PLOT_POINTS", "SETTINGS", "push_torque"]

PLOT_POINTS = 400  # samples per plot at most
DESIRED_OPACITY = 0.3  # the desired pose θ_d: a faint arm behind the measured one
#: The page's fields that show a remote node's parameter of the same name.
SETTINGS = ("kp", "kd", "target_positions", "real_time_factor")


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

    def say(self, text: str) -> None:
        """Show ``text`` on the answer line (and log it)."""


def push_torque(label: str, size: float) -> tuple[float, float]:
    """The torque a push button (``"τ1 +"``, ``"τ2 −"``, ...) of ``size`` N·m stands for.

    >>> push_torque("τ1 +", 5.0), push_torque("τ2 −", 2.0)
    ((5.0, 0.0), (0.0, -2.0))
    """
    sign = 1.0 if label.endswith("+") else -1.0
    return (sign * size, 0.0) if label.startswith("τ1") else (0.0, sign * size)


def _rgb(c) -> str:
    return f"rgb({c[0]}, {c[1]}, {c[2]})"


def _empty(n: int):
    """Placeholder data for a plot of n - 1 series before the first samples: two points
    (uPlot mounted with no data at all never shows the x axis or lines afterwards)."""
    return (np.array([0.0, 1.0]), *(np.zeros(2) for _ in range(n - 1)))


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
        place_camera(server, self._reach)
        server.on_client_connect(self._on_client)
        self._build_controls()
        self._build_plots()
        draw_world(scene, self._reach)
        self.arm = ArmDrawing(server, params)
        self.desired: ArmDrawing | None = None  # θ_d (computed torque), drawn once it is known

    # ------------------------------------------------------------------------ building
    def _build_controls(self) -> None:
        gui, controls = self._server.gui, self._controls
        self._status = gui.add_markdown("waiting for joint_states")
        self._answer = gui.add_markdown(" ")
        with gui.add_folder("Target and gains"):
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
        self._fields = {"kp": self._kp, "kd": self._kd, "target_positions": self._targets,
                        "real_time_factor": self._rtf}

        for target in self._targets:
            target.on_update(self._from_page(self._send_target))
        self._kp.on_update(self._from_page(lambda: self._send_gain("kp", self._kp.value)))
        self._kd.on_update(self._from_page(lambda: self._send_gain("kd", self._kd.value)))
        clear.on_click(self._from_page(lambda: controls.set_controller("target_positions", [])))
        pushes.on_click(lambda event: self._enqueue(lambda v=event.target.value: self._push(v)))
        reset.on_click(self._from_page(controls.reset))
        self._paused.on_update(self._from_page(lambda: controls.set_paused(self._paused.value)))
        self._rtf.on_update(self._from_page(
            lambda: controls.set_simulator("real_time_factor", float(self._rtf.value))))

    def _build_plots(self) -> None:
        gui = self._server.gui
        axes = {"x": {"time": False}}
        j1, j2 = MASS_COLOURS
        pair = ({"label": "t (s)"}, {"label": "joint 1", "stroke": _rgb(j1)},
                {"label": "joint 2", "stroke": _rgb(j2)})
        with gui.add_folder("Plots"):
            self._plots = {
                "q": gui.add_uplot(_empty(3), pair, title="θ (rad)", scales=axes, aspect=2.0),
                "dq": gui.add_uplot(_empty(3), pair, title="θ̇ (rad/s)", scales=axes, aspect=2.0),
                "tau": gui.add_uplot(_empty(3), pair, title="applied τ (N·m)", scales=axes, aspect=2.0),
                "E": gui.add_uplot(_empty(2), ({"label": "t (s)"},
                                               {"label": "E", "stroke": "rgb(0, 140, 60)"}),
                                   title="total energy E = T + V (J)", scales=axes, aspect=2.0),
            }

    def _on_client(self, client) -> None:  # viser's thread: it only touches this client's camera
        place_camera(self._server, self._reach, (client,))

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

    @property
    def fields(self) -> dict:
        """The page's fields that show a remote setting, by parameter name (:data:`SETTINGS`;
        ``target_positions``: the two θ* sliders)."""
        return dict(self._fields)

    def show_setting(self, name: str, value) -> None:
        """Show a remote node's parameter ``name`` (one of :data:`SETTINGS`; ``value`` as
        Python, None: not known) in its field, if it fits (sent nowhere)."""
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
        t = history.times()[k]
        for key, series in (("q", history.positions()), ("dq", history.velocities()),
                            ("tau", history.efforts())):
            self._plots[key].data = (t, series[k, 0], series[k, 1])
        self._plots["E"].data = (t, history.energy()[k])
        params = self.arm.params
        self.arm.draw_trace(history.tip_trace((params.l1, params.l2))[k])

    def draw_desired(self, q) -> None:
        """The desired pose θ_d (a computed-torque controller's), a faint arm beside θ."""
        if self.desired is None:
            self.desired = ArmDrawing(self._server, self.arm.params, prefix="/desired",
                                      opacity=DESIRED_OPACITY, trace_prefix="/desired_trace")
        self.desired.draw(q)

    def redraw_model(self, params: ArmParams) -> None:
        """Everything that depends on the model drawn again for ``params`` (every open
        page's camera back to the face-on view of the new reach)."""
        self._reach = params.l1 + params.l2
        place_camera(self._server, self._reach, self._server.get_clients().values())
        draw_world(self._server.scene, self._reach)  # the same names: replaced
        self.arm.rebuild(params)
        if self.desired is not None:
            self.desired.rebuild(params)
