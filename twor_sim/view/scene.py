"""The arm in viser's 3-D scene, face-on in its plane (x right, y up, gravity down): drawing
only, no ROS. An :class:`ArmDrawing` is one arm (links, masses to scale, the end effector's
trace) under a scene path of its own, so a page can draw several.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.dynamics import ArmParams
from ..model.kinematics import about_z, elbow, forward_kinematics
from .history import CAMERA_FOV, camera_distance

__all__ = ["ArmDrawing", "draw_world", "place_camera", "stop_arc", "MASS_COLOURS", "LINK_COLOUR",
           "TRACE_COLOUR", "BASE_COLOUR", "STOP_COLOUR", "STOP_RADIUS"]

#: RGB of the masses: m1 (elbow) red, m2 (end effector) blue.
MASS_COLOURS = ((220, 30, 30), (30, 70, 230))
LINK_COLOUR, TRACE_COLOUR, BASE_COLOUR = (20, 20, 20), (255, 150, 0), (110, 110, 110)
#: RGB of the joint stops' marks: magenta, unlike the masses, links and trace.
STOP_COLOUR = (200, 0, 160)
#: Radius of a joint stop's arc about its joint, as a fraction of the reach.
STOP_RADIUS = 0.12


def stop_arc(lo: float, hi: float, radius: float, points: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """A joint's arc and its stop marks about the joint, as line segments in its plane.

    The arc (``(n, 2, 3)``) spans the allowed angles [lo, hi] (a full turn from the finite
    end where the other is infinite, at most one turn); each finite stop is a radial tick
    (``(m, 2, 3)``) from 0.6 to 1.4 ``radius`` at its angle. Both infinite: nothing (empty).

    >>> arc, ticks = stop_arc(0.0, math.pi / 2, 1.0, points=2)
    >>> np.round(ticks[:, :, :2], 6).tolist()
    [[[0.6, 0.0], [1.4, 0.0]], [[0.0, 0.6], [0.0, 1.4]]]
    """
    finite = [a for a in (lo, hi) if math.isfinite(a)]
    if not finite:
        return np.zeros((0, 2, 3)), np.zeros((0, 2, 3))
    a = lo if math.isfinite(lo) else hi - 2 * math.pi
    b = min(hi if math.isfinite(hi) else a + 2 * math.pi, a + 2 * math.pi)
    angles = np.linspace(a, b, points + 1)
    xy = np.stack([*elbow(angles, radius, np), np.zeros_like(angles)], axis=1)
    arc = np.stack([xy[:-1], xy[1:]], axis=1)
    ticks = np.array([[(*elbow(x, 0.6 * radius), 0.0), (*elbow(x, 1.4 * radius), 0.0)] for x in finite])
    return arc, ticks


def draw_world(scene, reach: float) -> None:
    """Grid, base and gravity arrow for an arm of ``reach`` (drawn again: replaced)."""
    side = 2.2 * reach
    scene.add_grid("/grid", width=side, height=side, plane="xy", cell_size=reach / 8,
                   section_size=reach / 2, position=(0.0, 0.0, -0.01 * reach), shadow_opacity=0.0)
    scene.add_icosphere("/base", radius=0.035 * reach, color=BASE_COLOUR, cast_shadow=False)
    top = np.array([-1.05 * reach, -0.55 * reach, 0.0])  # bottom left, clear of the arm's base
    scene.add_arrows("/gravity", np.array([[top, top - [0.0, 0.35 * reach, 0.0]]]), (90, 90, 90),
                     shaft_radius=0.008 * reach, head_radius=0.025 * reach, head_length=0.06 * reach)
    scene.add_label("/gravity/g", "g", position=tuple(top + [0.05 * reach, -0.17 * reach, 0.0]))


def place_camera(server, reach: float, clients=(), centre_x: float = 0.0) -> None:
    """The fixed face-on camera: on +z looking at the base, y up; it sees the whole
    workspace (:func:`~twor_sim.view.history.camera_distance`). New clients start there
    (``server.initial_camera``), and Reset View returns there; ``clients`` are moved there now.
    ``centre_x``: the camera looks at (centre_x, 0) instead of the base (a fleet's page)."""
    d = camera_distance(reach)
    up, centre, eye = (0.0, 1.0, 0.0), (centre_x, 0.0, 0.0), (centre_x, 0.0, d)
    initial = server.initial_camera
    initial.fov, initial.up, initial.look_at, initial.position = CAMERA_FOV, up, centre, eye
    for client in clients:  # in this order: viser keeps the orientation when the position moves
        cam = client.camera
        cam.position, cam.look_at, cam.up_direction, cam.fov = eye, centre, up, CAMERA_FOV


class ArmDrawing:
    """One arm in ``server``'s scene under ``prefix``: each link a segment along its frame's
    x axis, each mass a sphere whose volume is in proportion to its mass, and (after the
    first :meth:`draw_trace`) the end effector's trace. :meth:`draw` moves it to a pose.

    ``masses`` (m1, m2) and ``links`` (the two link frames) are the viser handles, to read
    or restyle."""

    def __init__(self, server, params: ArmParams, prefix: str = "/arm", opacity: float | None = None,
                 trace_prefix: str = "/trace") -> None:
        self._server = server
        self._prefix, self._trace_prefix, self._opacity = prefix, trace_prefix, opacity
        self._handles: list = []
        self._trace = None
        self._stops: list = []  # the joint stops' handles
        self.limits: tuple | None = None  # [lo1, hi1, lo2, hi2] drawn, None: none
        self._build(params)

    def _build(self, params: ArmParams) -> None:
        scene, reach = self._server.scene, params.l1 + params.l2
        self.params = params
        mean = (params.m1 + params.m2) / 2.0
        self.masses = [scene.add_icosphere(f"{self._prefix}/m{j + 1}", color=MASS_COLOURS[j],
                                            radius=0.06 * reach * (m / mean) ** (1 / 3), subdivisions=3,
                                            cast_shadow=False, opacity=self._opacity)
                        for j, m in enumerate((params.m1, params.m2))]
        # The frames (and the masses) are moved by pose updates, which the page applies
        # together (a segment's points would lag).
        self.links = []
        for j, length in enumerate((params.l1, params.l2)):
            self.links.append(scene.add_frame(f"{self._prefix}/link{j + 1}", show_axes=False))
            segment = np.array([[(0.0, 0.0, 0.0), (length, 0.0, 0.0)]])
            scene.add_line_segments(f"{self._prefix}/link{j + 1}/segment", segment, LINK_COLOUR,
                                    thickness=5.0, thickness_units="screen")
        self._handles = [*self.masses, *self.links]
        self.draw((0.0, 0.0))
        if self.limits is not None:
            self.draw_stops(self.limits)

    def draw_stops(self, limits) -> None:
        """The joint stops ``limits`` = [lo1, hi1, lo2, hi2] (rad; ±inf: none) as marks on
        each joint's arc: joint 1's about the base, fixed; joint 2's about the elbow, in
        link 1's frame (so it turns with link 1: θ2 is measured from link 1)."""
        for handle in self._stops:
            handle.remove()
        self._stops = []
        self.limits = tuple(float(x) for x in limits)
        radius = STOP_RADIUS * (self.params.l1 + self.params.l2)
        scene = self._server.scene
        for j, (lo, hi) in enumerate((self.limits[0:2], self.limits[2:4])):
            arc, ticks = stop_arc(lo, hi, radius)
            if not len(ticks):
                continue
            # joint 1: about the base (world); joint 2: about the elbow, in link 1's frame
            path = f"{self._prefix}/stops1" if j == 0 else f"{self._prefix}/link1/stops2"
            offset = np.array([0.0, 0.0, 0.0]) if j == 0 else np.array([self.params.l1, 0.0, 0.0])
            self._stops.append(scene.add_line_segments(f"{path}/arc", arc + offset, STOP_COLOUR,
                                                       thickness=1.5, thickness_units="screen"))
            self._stops.append(scene.add_line_segments(f"{path}/ticks", ticks + offset, STOP_COLOUR,
                                                       thickness=5.0, thickness_units="screen"))

    def remove(self) -> None:
        """Gone from the scene (links, masses, stops, trace)."""
        for handle in self._handles + self._stops:
            handle.remove()
        self._handles, self._stops = [], []
        if self._trace is not None:
            self._trace.remove()
            self._trace = None

    def rebuild(self, params: ArmParams) -> None:
        """Drawn again for a changed model (lengths, masses); the trace starts afresh."""
        self.remove()
        self._build(params)

    def draw(self, q) -> None:
        """The arm at θ = ``q``: masses and links move together, in one frame."""
        elbow, tip = forward_kinematics(q, (self.params.l1, self.params.l2))
        e3, t3 = (*elbow, 0.0), (*tip, 0.0)
        with self._server.atomic():
            self.links[0].wxyz = about_z(q[0])
            self.links[1].position, self.links[1].wxyz = e3, about_z(q[0] + q[1])
            self.masses[0].position = e3
            self.masses[1].position = t3

    def draw_trace(self, tip: np.ndarray) -> None:
        """The end effector's path through the points ``tip`` (N, 2), N >= 2."""
        pts = np.zeros((len(tip) - 1, 2, 3))
        pts[:, 0, :2], pts[:, 1, :2] = tip[:-1], tip[1:]
        if self._trace is None:
            self._trace = self._server.scene.add_line_segments(self._trace_prefix, pts, TRACE_COLOUR,
                                                               thickness=2.0, thickness_units="screen")
        else:
            self._trace.points = pts
