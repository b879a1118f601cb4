"""ROS 2 node ``viewer``: the arm live in a web browser (``ros2 run twor_sim viewer_node``,
then open http://127.0.0.1:8080).

Made with `viser <https://viser.studio>`_ (PyPI; its web client ships inside the wheel,
nothing is fetched at run time). The page shows the arm face-on in its plane (x right, y
up, gravity down), links and masses to scale, the end effector's trace over ``history``
seconds, live plots of θ, θ̇, the applied τ and the total energy, and a status line. Its
controls act through the ROS interfaces only:

* target θ* sliders and kp / kd fields: the controller's parameters (SetParameters on
  ``controller_node_name``; a refusal is shown on the page with its reason),
* push buttons: a feed-forward pulse on ``feedforward_efforts``,
* reset, pause / resume: the simulator's ``~/reset`` and ``~/set_paused`` services,
* real-time factor: the simulator's ``real_time_factor`` parameter.

Threads: viser serves the page from its own threads; its callbacks only put actions in a
queue. Everything ROS (publishing, service calls, their answers) and every drawing update
runs in the executor's thread, from a steady-clock timer (so the view runs on with
``use_sim_time`` and while paused), which drains that queue.

Security: the page is served on ``host`` (default 127.0.0.1: this machine only); set
``host:=0.0.0.0`` to let other machines see (and drive) the arm.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import queue
import socket
import threading
import time
from collections.abc import Callable

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from ..control.laws import Rejected, match_joints
from ..model.kinematics import forward_kinematics
from ..view.history import (
    CAMERA_FOV,
    RunHistory,
    ViewerConfig,
    camera_distance,
    decimate,
    simulator_status,
    status_line,
)
from .params import (
    ROBOT_SPECS,
    ConfigurationError,
    ParameterBinding,
    ParamSpec,
    arm_params_from,
    joint_names_from,
)
from .runtime import DEFAULT_QOS, run_node

__all__ = ["ViewerNode", "main", "SPECS", "build_config", "MASS_COLOURS"]

SPECS = ROBOT_SPECS + [
    ParamSpec("host", "127.0.0.1", "address the page is served on (127.0.0.1: this machine only; "
              "0.0.0.0: every interface)", read_only=True),
    ParamSpec("port", 8080, "TCP port of the page (0: any free port; if taken, the next free one)",
              read_only=True),
    ParamSpec("history", 10.0, "seconds of plots and end-effector trace", range=(0.1, 3600.0)),
    ParamSpec("simulator_node_name", "simulator", "the simulator the page's reset / pause / "
              "real-time-factor controls talk to", read_only=True),
    ParamSpec("controller_node_name", "gravity_compensation", "the controller whose target_positions, "
              "kp and kd the page sets", read_only=True),
]

MASS_COLOURS = ((220, 30, 30), (30, 70, 230))  # m1 (elbow) red, m2 (end effector) blue
LINK_COLOUR, TRACE_COLOUR, BASE_COLOUR = (20, 20, 20), (255, 150, 0), (110, 110, 110)
TICK = 0.05  # s (wall) between drawing updates
SERVER_STOP_TIMEOUT = 2.0  # s (wall) a stop waits for viser's server to stop
PLOT_EVERY = 4  # ticks between plot and status updates
PLOT_POINTS = 400  # samples per plot at most
PUSH_LENGTH = 0.2  # s (wall) a push button's feed-forward lasts
ANSWER_TIMEOUT = 5.0  # s (wall) to wait for a service's answer before saying so


def build_config(v: dict) -> ViewerConfig:
    return ViewerConfig(params=arm_params_from(v), joint_names=joint_names_from(v), host=v["host"],
                        port=v["port"], history=v["history"], simulator_node_name=v["simulator_node_name"],
                        controller_node_name=v["controller_node_name"])


class _QuietProbes(logging.Filter):
    """Drops websockets' "opening handshake failed" errors (with their tracebacks): a TCP
    connection that closes without a request (a port probe, a health check) is no error."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "opening handshake failed" not in record.getMessage()


_QUIET_PROBES = _QuietProbes()


def _check_bindable(host: str) -> None:
    """Raise ConfigurationError unless this machine can serve on ``host`` (viser itself
    would retry port after port for ever on an address that is not this machine's)."""
    try:
        infos = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)
        with socket.socket(infos[0][0], socket.SOCK_STREAM) as s:
            s.bind(infos[0][4])
    except OSError as e:
        raise ConfigurationError(f"parameter 'host' must be an address of this machine "
                                 f"(got '{host}': {e.strerror or e})") from None


def _import_viser():
    try:
        import viser
    except ImportError as e:
        raise ConfigurationError(f"the viewer needs the viser package (pip install viser): {e}") from None
    return viser


def _diagnostics_type():
    """diagnostic_msgs' DiagnosticArray, or None where that package is not installed."""
    try:
        from diagnostic_msgs.msg import DiagnosticArray
    except ImportError:
        return None
    return DiagnosticArray


class ViewerNode(Node):
    """The ``viewer`` node; ``kwargs`` go to :class:`rclpy.node.Node`. Raises
    :class:`ConfigurationError` for invalid parameters (or viser missing), before
    serving anything."""

    def __init__(self, *, node_name: str = "viewer", qos: QoSProfile | None = None, **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        try:
            viser = _import_viser()
            self._binding = ParameterBinding(self, SPECS, build_config, apply=self._apply)
        except ConfigurationError:
            super().destroy_node()
            raise
        cfg: ViewerConfig = self._binding.config
        self._cfg = cfg
        self._history = RunHistory(cfg.history, cfg.params)
        self._pose = None  # θ of the newest sample
        self._pose_drawn = True  # ... already drawn for the pages open now
        self._had_pages = False
        self._t0: float | None = None
        self._diagnostics = None
        self._actions: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self._pending: list = []  # (future, deadline, what, on_answer)
        self._push: tuple[float, tuple[float, float]] | None = None  # (until, tau)
        self._ticks = 0
        self._synced = False
        self._message = ""

        qos = qos or DEFAULT_QOS
        self._ff_pub = self.create_publisher(Float64MultiArray, "feedforward_efforts", qos)
        sim, ctrl = cfg.simulator_node_name, cfg.controller_node_name
        self._reset_client = self.create_client(Trigger, f"{sim}/reset")
        self._pause_client = self.create_client(SetBool, f"{sim}/set_paused")
        self._sim_params = AsyncParameterClient(self, sim)
        self._ctrl_params = AsyncParameterClient(self, ctrl)

        logging.getLogger("websockets.server").addFilter(_QUIET_PROBES)
        try:
            _check_bindable(cfg.host)
        except ConfigurationError:
            super().destroy_node()
            raise
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # viser prints a banner; we log the URL
                self._server = viser.ViserServer(host=cfg.host, port=cfg.port, verbose=False)
        except (OSError, RuntimeError) as e:
            super().destroy_node()
            raise ConfigurationError(
                f"cannot serve the page on host '{cfg.host}', port {cfg.port}: {e}") from None
        try:
            self._build_page()
        except BaseException:
            self._stop_server()
            super().destroy_node()
            raise
        self._timer = self.create_timer(TICK, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"the arm in the browser: {self.url}")
        # Subscribed last, once the page exists (a test can wait for this subscription).
        self.create_subscription(JointState, "joint_states", self._on_joint_state, qos)
        diagnostic_array = _diagnostics_type()
        self._diagnostics_note = "" if diagnostic_array else "(no diagnostic_msgs: paused / held not shown)"
        if diagnostic_array is not None:
            self.create_subscription(diagnostic_array, "/diagnostics", self._on_diagnostics, 10)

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
        host = self._cfg.host
        shown = "127.0.0.1" if host in ("0.0.0.0", "::") else (f"[{host}]" if ":" in host else host)
        return f"http://{shown}:{self.port}/"

    @property
    def status(self) -> str:
        """The page's status line, as of now (the page shows it a few times per second)."""
        h = self._history
        t_now = float(h.times()[-1]) if len(h) else None
        return status_line(t_now, h.real_time_factor(), self._diagnostics, self._diagnostics_note)

    @property
    def history(self) -> RunHistory:
        """The samples behind the plots and the trace (read it from the executor's thread)."""
        return self._history

    @property
    def pushing(self) -> bool:
        """A push button's feed-forward pulse is being sent (its closing zero not yet)."""
        return self._push is not None

    @property
    def message(self) -> str:
        """The page's last answer line (a service's reply or a refusal's reason)."""
        return self._message

    # ----------------------------------------------------------------------- the page
    def _build_page(self) -> None:
        server, gui, scene = self._server, self._server.gui, self._server.scene
        gui.configure_theme(show_logo=False, show_share_button=False, brand_color=(30, 70, 230))
        gui.main_panel.dock_right()
        scene.set_up_direction("+y")
        self._place_camera()
        server.on_client_connect(self._on_client)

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

        for target in self._targets:
            target.on_update(self._from_page(self._send_target))
        self._kp.on_update(self._from_page(lambda: self._send_gain("kp", self._kp.value)))
        self._kd.on_update(self._from_page(lambda: self._send_gain("kd", self._kd.value)))
        clear.on_click(self._from_page(lambda: self._set_remote(self._ctrl_params, "target_positions", [])))
        pushes.on_click(lambda event: self._actions.put(lambda v=event.target.value: self._start_push(v)))
        reset.on_click(self._from_page(self._reset))
        self._paused.on_update(self._from_page(lambda: self._set_paused(self._paused.value)))
        self._rtf.on_update(self._from_page(
            lambda: self._set_remote(self._sim_params, "real_time_factor", float(self._rtf.value))))

        axes = {"x": {"time": False}}
        j1, j2 = MASS_COLOURS
        def rgb(c): return f"rgb({c[0]}, {c[1]}, {c[2]})"
        pair = ({"label": "t (s)"}, {"label": "joint 1", "stroke": rgb(j1)},
                {"label": "joint 2", "stroke": rgb(j2)})
        with gui.add_folder("Plots"):
            self._plots = {
                "q": gui.add_uplot(_empty(3), pair, title="θ (rad)", scales=axes, aspect=2.0),
                "dq": gui.add_uplot(_empty(3), pair, title="θ̇ (rad/s)", scales=axes, aspect=2.0),
                "tau": gui.add_uplot(_empty(3), pair, title="applied τ (N·m)", scales=axes, aspect=2.0),
                "E": gui.add_uplot(_empty(2), ({"label": "t (s)"},
                                               {"label": "E", "stroke": "rgb(0, 140, 60)"}),
                                   title="total energy E = T + V (J)", scales=axes, aspect=2.0),
            }
        self._draw_static()

    def _draw_static(self) -> None:
        """The parts of the scene that depend only on the model: grid, base, gravity arrow,
        mass sizes (a sphere's volume in proportion to its mass)."""
        scene, p, reach = self._server.scene, self._cfg.params, self._cfg.reach
        side = 2.2 * reach
        scene.add_grid("/grid", width=side, height=side, plane="xy", cell_size=reach / 8,
                       section_size=reach / 2, position=(0.0, 0.0, -0.01 * reach), shadow_opacity=0.0)
        scene.add_icosphere("/base", radius=0.035 * reach, color=BASE_COLOUR, cast_shadow=False)
        top = np.array([-1.05 * reach, -0.55 * reach, 0.0])  # bottom left, clear of the arm's base
        scene.add_arrows("/gravity", np.array([[top, top - [0.0, 0.35 * reach, 0.0]]]), (90, 90, 90),
                         shaft_radius=0.008 * reach, head_radius=0.025 * reach, head_length=0.06 * reach)
        scene.add_label("/gravity/g", "g", position=tuple(top + [0.05 * reach, -0.17 * reach, 0.0]))
        mean = (p.m1 + p.m2) / 2.0
        self._masses = [scene.add_icosphere(f"/arm/m{j + 1}", radius=0.06 * reach * (m / mean) ** (1 / 3),
                                            color=MASS_COLOURS[j], subdivisions=3, cast_shadow=False)
                        for j, m in enumerate((p.m1, p.m2))]
        # Each link a segment along its frame's x axis; the frames (and the masses) are moved
        # by pose updates, which the page applies together (a segment's points would lag).
        self._links = []
        for j, length in enumerate((p.l1, p.l2)):
            self._links.append(scene.add_frame(f"/arm/link{j + 1}", show_axes=False))
            segment = np.array([[(0.0, 0.0, 0.0), (length, 0.0, 0.0)]])
            scene.add_line_segments(f"/arm/link{j + 1}/segment", segment, LINK_COLOUR, thickness=5.0,
                                    thickness_units="screen")
        self._trace = None
        self._draw_arm((0.0, 0.0))

    def _place_camera(self, clients=()) -> None:
        """The fixed face-on camera: on +z looking at the base, y up; it sees the whole
        workspace (camera_distance). New clients start there, and Reset View returns there."""
        d = camera_distance(self._cfg.reach)
        up, centre, eye = (0.0, 1.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, d)
        initial = self._server.initial_camera
        initial.fov, initial.up, initial.look_at, initial.position = CAMERA_FOV, up, centre, eye
        for client in clients:  # in this order: viser keeps the orientation when the position moves
            cam = client.camera
            cam.position, cam.look_at, cam.up_direction, cam.fov = eye, centre, up, CAMERA_FOV

    def _on_client(self, client) -> None:  # viser's thread: it only touches this client's camera
        self._place_camera((client,))

    def _from_page(self, action: Callable[[], None]):
        """A viser callback that queues ``action`` for the executor's thread, for changes
        made on the page (not those the node makes itself, which have no client)."""
        def callback(event) -> None:
            if event.client is not None:
                self._actions.put(action)
        return callback

    # ------------------------------------------------------------------ ROS callbacks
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
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        if self._t0 is None or t < self._t0:
            self._t0 = t
        self._history.append(t - self._t0, q, dq, tau, wall=time.monotonic())
        self._pose, self._pose_drawn = q, False

    def _on_diagnostics(self, msg) -> None:
        statuses = [(s.name, s.message, [(kv.key, kv.value) for kv in s.values]) for s in msg.status]
        found = simulator_status(statuses, self._cfg.simulator_node_name)
        if found is not None:
            self._diagnostics = found

    def _apply(self, cfg: ViewerConfig) -> None:
        old = self._cfg
        self._cfg = cfg
        self._history.params = cfg.params
        if cfg.history != old.history:
            self._history.window = cfg.history
        if cfg.params != old.params:
            self._actions.put(self._redraw_model)

    def _redraw_model(self) -> None:
        for handle in (*self._masses, *self._links):
            handle.remove()
        if self._trace is not None:
            self._trace.remove()
        self._place_camera(self._server.get_clients().values())
        self._draw_static()

    # --------------------------------------------------------------- the steady timer
    def _tick(self) -> None:
        while True:
            try:
                action = self._actions.get_nowait()
            except queue.Empty:
                break
            action()
        self._check_answers()
        self._run_push()
        self._ticks += 1
        if self._ticks % PLOT_EVERY == 0 and not self._synced:
            self._sync_controls()
        pages = bool(self._server.get_clients())
        first_look, self._had_pages = pages and not self._had_pages, pages
        if not pages:
            return  # nobody is looking: draw nothing (the next tick with a page draws it all)
        if self._pose is not None and (first_look or not self._pose_drawn):
            self._draw_arm(self._pose)
            self._pose_drawn = True
        if first_look or self._ticks % PLOT_EVERY == 0:
            self._draw_plots()

    def _draw_arm(self, q) -> None:
        elbow, tip = forward_kinematics(q, (self._cfg.params.l1, self._cfg.params.l2))
        e3, t3 = (*elbow, 0.0), (*tip, 0.0)
        with self._server.atomic():  # masses and links move together, in one frame
            self._links[0].wxyz = _about_z(q[0])
            self._links[1].position, self._links[1].wxyz = e3, _about_z(q[0] + q[1])
            self._masses[0].position = e3
            self._masses[1].position = t3

    def _draw_plots(self) -> None:
        self._status.content = self.status
        h = self._history
        n = len(h)
        if n < 2:
            return
        k = decimate(n, PLOT_POINTS)
        t = h.times()[k]
        for key, series in (("q", h.positions()), ("dq", h.velocities()), ("tau", h.efforts())):
            self._plots[key].data = (t, series[k, 0], series[k, 1])
        self._plots["E"].data = (t, h.energy()[k])
        tip = h.tip_trace((self._cfg.params.l1, self._cfg.params.l2))[k]
        pts = np.zeros((len(tip) - 1, 2, 3))
        pts[:, 0, :2], pts[:, 1, :2] = tip[:-1], tip[1:]
        if self._trace is None:
            self._trace = self._server.scene.add_line_segments("/trace", pts, TRACE_COLOUR, thickness=2.0,
                                                               thickness_units="screen")
        else:
            self._trace.points = pts

    # ---------------------------------------------------------------------- controls
    def _say(self, text: str) -> None:
        self._message = text
        self._answer.content = text
        self.get_logger().info(f"page: {text}")

    def _call(self, client, request, what: str, on_answer: Callable) -> None:
        if not client.service_is_ready():
            self._say(f"**not available**: {what} ({client.srv_name}) — is that node running?")
            return
        self._pending.append((client.call_async(request), time.monotonic() + ANSWER_TIMEOUT, what, on_answer))

    def _check_answers(self) -> None:
        now = time.monotonic()
        still = []
        for future, deadline, what, on_answer in self._pending:
            if future.done():
                try:
                    on_answer(future.result())
                except Exception as e:  # a failed call: say so, keep running
                    self._say(f"**failed**: {what}: {e}")
            elif now > deadline:
                self._say(f"**no answer**: {what} within {ANSWER_TIMEOUT:g} s")
            else:
                still.append((future, deadline, what, on_answer))
        self._pending = still

    def _set_remote(self, params: AsyncParameterClient, name: str, value, hint: str = "") -> None:
        what = f"{params.remote_node_name}: {name} = {value}"
        if not params.services_are_ready():
            self._say(f"**not available**: {what} — is that node running?")
            return

        def answer(response):
            r = response.results[0]
            if r.successful:
                self._say(f"set {what}{hint}")
            else:
                self._say(f"**refused**: {r.reason or 'no reason given'}")
                self._synced = False  # show the values in force again
        self._pending.append((params.set_parameters([Parameter(name, value=value)]),
                              time.monotonic() + ANSWER_TIMEOUT, what, answer))

    def _send_target(self) -> None:
        no_gain = not any(self._kp.value)
        hint = " (kp is 0, so the target has no effect: set kp, e.g. 20, and kd, e.g. 5)" if no_gain else ""
        self._set_remote(self._ctrl_params, "target_positions", [float(s.value) for s in self._targets], hint)

    def _send_gain(self, name: str, value) -> None:
        self._set_remote(self._ctrl_params, name, [float(v) for v in value])

    def _reset(self) -> None:
        def answer(r):
            if r.success:
                self._history.clear()  # a fresh trace and plots (simulated time runs on)
            self._say(f"reset: {r.message or 'done'}" if r.success else f"**reset refused**: {r.message}")
        self._call(self._reset_client, Trigger.Request(), "the simulator's reset", answer)

    def _set_paused(self, paused: bool) -> None:
        def answer(r):
            word = "paused" if paused else "resumed"
            self._say(word if r.success else f"**not {word}**: {r.message}")
        self._call(self._pause_client, SetBool.Request(data=bool(paused)), "pause / resume", answer)

    def _start_push(self, label: str) -> None:
        size = float(self._push_size.value)
        if not math.isfinite(size):
            self._say("**refused**: the push torque must be a finite number")
            return
        sign = 1.0 if label.endswith("+") else -1.0
        tau = (sign * size, 0.0) if label.startswith("τ1") else (0.0, sign * size)
        self._push = (time.monotonic() + PUSH_LENGTH, tau)
        self._say(f"push: feed-forward {list(tau)} N·m for {PUSH_LENGTH:g} s")

    def _run_push(self) -> None:
        if self._push is None:
            return
        until, tau = self._push
        if time.monotonic() < until:
            self._ff_pub.publish(Float64MultiArray(data=list(tau)))
        else:
            self._ff_pub.publish(Float64MultiArray(data=[0.0, 0.0]))
            self._push = None

    def _sync_controls(self) -> None:
        """Once the controller and the simulator answer: show their current settings in
        the page's fields (set from here, which sends nothing back)."""
        if not (self._ctrl_params.services_are_ready() and self._sim_params.services_are_ready()):
            return
        self._synced = True
        deadline = time.monotonic() + ANSWER_TIMEOUT
        fields = {"kp": self._kp, "kd": self._kd, "target_positions": self._targets,
                  "real_time_factor": self._rtf}
        # One request per parameter: a controller without one (computed_torque has no
        # target_positions) answers with no value for the whole request.
        for params, name in ((self._ctrl_params, "kp"), (self._ctrl_params, "kd"),
                             (self._ctrl_params, "target_positions"), (self._sim_params, "real_time_factor")):
            what = f"{params.remote_node_name}'s {name}"
            self._pending.append((params.get_parameters([name]), deadline, what,
                                  lambda response, field=fields[name]: _show(field, response.values)))

    # ------------------------------------------------------------------------ the end
    def _stop_server(self) -> None:
        """Stop viser, waiting at most SERVER_STOP_TIMEOUT: with a page in the middle of
        connecting its stop can wait for the websocket handshake (seen under a CPU hog), and
        a stop must stay bounded (its threads touch no ROS; the process ends after us)."""
        server, self._server = getattr(self, "_server", None), None
        if server is not None:
            with contextlib.redirect_stdout(io.StringIO()):  # "(viser) Server stopped"
                stopper = threading.Thread(target=server.stop, name="viser_stop", daemon=True)
                stopper.start()
                stopper.join(SERVER_STOP_TIMEOUT)

    def destroy_node(self) -> None:
        self._stop_server()
        super().destroy_node()


def _about_z(angle: float) -> tuple[float, float, float, float]:
    """The unit quaternion (w, x, y, z) of a rotation by ``angle`` about +z."""
    return (math.cos(angle / 2.0), 0.0, 0.0, math.sin(angle / 2.0))


def _show(field, values) -> None:
    """Show a remote parameter's value (a GetParameters answer) in a page field, if it fits."""
    value = parameter_value_to_python(values[0]) if values else None
    if isinstance(field, list):  # the θ* sliders
        if value is not None and len(value) == len(field):
            for slider, x in zip(field, value):
                slider.value = max(-math.pi, min(math.pi, float(x)))
    elif isinstance(value, float) and math.isfinite(value):
        field.value = value
    elif value is not None and not isinstance(value, (str, bool, int, float)) and len(value) == 2:
        field.value = tuple(float(x) for x in value)


def _empty(n: int):
    """Placeholder data for a plot of n - 1 series before the first samples: two points
    (uPlot mounted with no data at all never shows the x axis or lines afterwards)."""
    return (np.array([0.0, 1.0]), *(np.zeros(2) for _ in range(n - 1)))


def main(args=None) -> None:
    run_node(ViewerNode, "viewer", args)


if __name__ == "__main__":
    main()
