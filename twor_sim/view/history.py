"""What the browser view shows, without ROS or viser: its configuration, the run's recent
history, the face-on camera and the status line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..defaults import VIEWER_PORT
from ..model.dynamics import ArmParams, energy
from ..model.kinematics import TraceBuffer, forward_kinematics
from ..names import GRAVITY_COMPENSATION, SIMULATOR
from ..validation import InvalidValue, real_number

__all__ = ["ViewerConfig", "RunHistory", "camera_distance", "decimate", "status_line",
           "find_simulator_status", "CAMERA_FOV", "FRAME_MARGIN"]

#: Vertical field of view (rad) of the fixed face-on camera.
CAMERA_FOV = math.radians(35.0)
#: The camera frames a square of half-side FRAME_MARGIN × reach.
FRAME_MARGIN = 1.25


def _name(field: str, value) -> str:
    if not isinstance(value, str) or not value.strip():
        raise InvalidValue(field, f"must be a non-empty string (got {value!r})")
    return value.strip()


@dataclass(frozen=True)
class ViewerConfig:
    """The viewer's settings, validated (a bad one raises :class:`InvalidValue` naming it).

    ``params`` is the shared robot model (lengths to draw, masses and gravity for the
    energy), ``history`` the seconds of plots and trace, ``host``/``port`` where the page
    is served (port 0: any free port), and the names of the simulator and controller
    nodes the page's controls talk to (relative to the viewer's namespace, or absolute).
    """

    params: ArmParams
    joint_names: tuple[str, str]
    host: str = "127.0.0.1"
    port: int = VIEWER_PORT
    history: float = 10.0
    simulator_node_name: str = SIMULATOR
    controller_node_name: str = GRAVITY_COMPENSATION

    def __post_init__(self) -> None:
        object.__setattr__(self, "host", _name("host", self.host))
        port = self.port
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise InvalidValue("port", f"must be an integer between 0 and 65535 (got {port!r})")
        object.__setattr__(self, "history", real_number("history", self.history, minimum=0.0, strict=True))
        for field in ("simulator_node_name", "controller_node_name"):
            object.__setattr__(self, field, _name(field, getattr(self, field)))

    @property
    def reach(self) -> float:
        return self.params.l1 + self.params.l2


def camera_distance(reach: float, fov: float = CAMERA_FOV) -> float:
    """Distance from the plane at which a camera of vertical field of view ``fov`` sees
    a height of 2 × FRAME_MARGIN × ``reach``: the whole workspace, with a margin.

    >>> round(camera_distance(2.0, math.radians(90.0)), 12)
    2.5
    """
    return FRAME_MARGIN * reach / math.tan(fov / 2.0)


def decimate(n: int, max_points: int) -> np.ndarray:
    """Indices of at most ``max_points`` of ``n`` samples, evenly spread, first and last kept.

    >>> decimate(10, 4).tolist(), decimate(3, 4).tolist()
    ([0, 3, 6, 9], [0, 1, 2])
    """
    if n <= max_points:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max_points).round().astype(int))


class RunHistory:
    """The last ``window`` seconds of samples (simulated time ``t``, θ, θ̇, applied τ,
    total energy, and the wall time each arrived), for the plots, the trace and the
    achieved real-time factor.

    >>> h = RunHistory(10.0, ArmParams(1.0, 1.0, 1.0, 1.0, g=10.0))
    >>> h.append(0.0, (math.pi / 2, 0.0), (0.0, 0.0), (0.0, 0.0), wall=100.0)
    >>> h.append(1.0, (math.pi / 2, 0.0), (0.0, 0.0), (0.0, 0.0), wall=100.5)
    >>> float(h.energy()[-1]), h.real_time_factor()
    (30.0, 2.0)
    """

    def __init__(self, window: float, params: ArmParams) -> None:
        self._buffer = TraceBuffer(window)
        self.params = params

    def __len__(self) -> int:
        return len(self._buffer)

    @property
    def window(self) -> float:
        return self._buffer.window

    @window.setter
    def window(self, seconds: float) -> None:
        old = self._buffer
        self._buffer = TraceBuffer(seconds)
        for t, row in zip(old.times(), old.values()):
            self._buffer.append(t, row)

    def append(self, t: float, q, dq, tau, wall: float, desired=None) -> None:
        """One sample; ``desired``: the controller's θ_d with it (computed torque), None: none."""
        kinetic, potential = energy(q, dq, self.params)
        qd = (math.nan, math.nan) if desired is None else desired
        self._buffer.append(t, (*q, *dq, *tau, kinetic + potential, wall, *qd))

    def clear(self) -> None:
        self._buffer.clear()

    def _column(self, *cols) -> np.ndarray:
        v = self._buffer.values()
        return v[:, list(cols)] if len(v) else np.zeros((0, len(cols)))

    def times(self) -> np.ndarray:
        return self._buffer.times()

    def positions(self) -> np.ndarray:
        return self._column(0, 1)

    def velocities(self) -> np.ndarray:
        return self._column(2, 3)

    def efforts(self) -> np.ndarray:
        return self._column(4, 5)

    def desired(self) -> np.ndarray:
        """θ_d (N, 2) with each sample (NaN where none was known)."""
        return self._column(8, 9)

    def energy(self) -> np.ndarray:
        return self._column(6)[:, 0]

    def tip_trace(self, lengths) -> np.ndarray:
        """End-effector positions (N, 2) over the window, for the lengths drawn now."""
        return forward_kinematics(self.positions(), lengths)[1] if len(self) else np.zeros((0, 2))

    def real_time_factor(self, min_wall: float = 0.5) -> float | None:
        """Simulated seconds per wall second over the window (None until the samples
        span ``min_wall`` wall seconds)."""
        if len(self) < 2:
            return None
        t = self.times()
        wall = self._column(7)[:, 0]
        span = wall[-1] - wall[0]
        return float((t[-1] - t[0]) / span) if span >= min_wall else None


def find_simulator_status(statuses, simulator_name: str):
    """From /diagnostics statuses ``(name, message, [(key, value), ...])``, the one of the
    simulator (its name is ``simulator_name`` or ends with ``/`` + its last part), else None.

    >>> find_simulator_status([("other", "ok", []), ("/arm0/simulator", "paused", [])], "simulator")
    ('/arm0/simulator', 'paused', [])
    """
    short = simulator_name.rstrip("/").rsplit("/", 1)[-1]
    for status in statuses:
        name = status[0].lstrip("/")
        if name == simulator_name.lstrip("/") or name == short or name.endswith("/" + short):
            return status
    return None


def status_line(t: float | None, rtf: float | None, diagnostics=None, note: str = "") -> str:
    """The page's status line: simulated time, achieved real-time factor, and what the
    simulator's /diagnostics status says (its message, then its key/values), if any.

    >>> status_line(1.5, 0.998, ("simulator", "running", [("command status", "ok")]))
    't = 1.50 s · real-time factor 1.00 · running · command status: ok'
    >>> status_line(None, None, note="no /diagnostics")
    'waiting for joint_states · no /diagnostics'
    """
    parts = ["waiting for joint_states" if t is None else f"t = {t:.2f} s"]
    if rtf is not None:
        parts.append(f"real-time factor {rtf:.2f}")
    if diagnostics is not None:
        _, message, values = diagnostics
        if message:
            parts.append(message)
        parts += [f"{k}: {v}" for k, v in values]
    if note:
        parts.append(note)
    return " · ".join(parts)


def status_table(t: float | None, rtf: float | None, diagnostics=None, note: str = "") -> str:
    """The page's status as a small Markdown table: state (the simulator's /diagnostics
    message), simulated time, achieved real-time factor, command status and fault; "—"
    for what is not known (``note`` says why, e.g. no /diagnostics).

    >>> print(status_table(1.5, 0.998, ("simulator", "running", [("command status", "ok"), ("fault", "")])))
    | | |
    |---|---|
    | state | running |
    | simulated time | 1.50 s |
    | real-time factor | 1.00 |
    | command | ok |
    | fault | — |
    """
    values = dict(diagnostics[2]) if diagnostics is not None else {}
    state = (diagnostics[1] if diagnostics is not None else "") or note or "—"
    rows = (("state", state if t is not None else f"waiting for joint_states{' · ' + note if note else ''}"),
            ("simulated time", "—" if t is None else f"{t:.2f} s"),
            ("real-time factor", "—" if rtf is None else f"{rtf:.2f}"),
            ("command", values.get("command status") or "—"),
            ("fault", values.get("fault") or "—"))
    return "\n".join(["| | |", "|---|---|", *(f"| {k} | {v} |" for k, v in rows)])
