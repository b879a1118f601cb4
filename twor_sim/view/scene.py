"""The arm in viser's 3-D scene, face-on in its plane (x right, y up, gravity down): drawing
only, no ROS.

:func:`draw_world` draws what depends on the model's reach alone (grid, base, gravity arrow)
and :func:`place_camera` the fixed face-on camera; an :class:`ArmDrawing` is one arm (links,
masses to scale, the end effector's trace) under a scene path of its own, so that a page
can draw several (another arm, a "measured" ghost: another ``prefix``, ``opacity``).
"""

from __future__ import annotations

import math

import numpy as np

from ..model.dynamics import ArmParams
from ..model.kinematics import forward_kinematics
from .history import CAMERA_FOV, camera_distance

__all__ = ["ArmDrawing", "draw_world", "place_camera", "about_z", "MASS_COLOURS", "LINK_COLOUR",
           "TRACE_COLOUR", "BASE_COLOUR"]

MASS_COLOURS = ((220, 30, 30), (30, 70, 230))  # m1 (elbow) red, m2 (end effector) blue
LINK_COLOUR, TRACE_COLOUR, BASE_COLOUR = (20, 20, 20), (255, 150, 0), (110, 110, 110)


def about_z(angle: float) -> tuple[float, float, float, float]:
    """The unit quaternion (w, x, y, z) of a rotation by ``angle`` about +z.

    >>> about_z(0.0)
    (1.0, 0.0, 0.0, 0.0)
    """
    return (math.cos(angle / 2.0), 0.0, 0.0, math.sin(angle / 2.0))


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


def place_camera(server, reach: float, clients=()) -> None:
    """The fixed face-on camera: on +z looking at the base, y up; it sees the whole
    workspace (:func:`~twor_sim.view.history.camera_distance`). New clients start there
    (``server.initial_camera``), and Reset View returns there; ``clients`` are moved there now."""
    d = camera_distance(reach)
    up, centre, eye = (0.0, 1.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, d)
    initial = server.initial_camera
    initial.fov, initial.up, initial.look_at, initial.position = CAMERA_FOV, up, centre, eye
    for client in clients:  # in this order: viser keeps the orientation when the position moves
        cam = client.camera
        cam.position, cam.look_at, cam.up_direction, cam.fov = eye, centre, up, CAMERA_FOV


class ArmDrawing:
    """One arm in ``server``'s scene under ``prefix``: each link a segment along its frame's
    x axis, each mass a sphere whose volume is in proportion to its mass, and (after the
    first :meth:`draw_trace`) the end effector's trace. :meth:`draw` moves it to a pose."""

    def __init__(self, server, params: ArmParams, prefix: str = "/arm", opacity: float | None = None,
                 trace_prefix: str = "/trace") -> None:
        self._server = server
        self._prefix, self._trace_prefix, self._opacity = prefix, trace_prefix, opacity
        self._handles: list = []
        self._trace = None
        self._build(params)

    def _build(self, params: ArmParams) -> None:
        scene, reach = self._server.scene, params.l1 + params.l2
        self.params = params
        mean = (params.m1 + params.m2) / 2.0
        self._masses = [scene.add_icosphere(f"{self._prefix}/m{j + 1}", color=MASS_COLOURS[j],
                                            radius=0.06 * reach * (m / mean) ** (1 / 3), subdivisions=3,
                                            cast_shadow=False, opacity=self._opacity)
                        for j, m in enumerate((params.m1, params.m2))]
        # The frames (and the masses) are moved by pose updates, which the page applies
        # together (a segment's points would lag).
        self._links = []
        for j, length in enumerate((params.l1, params.l2)):
            self._links.append(scene.add_frame(f"{self._prefix}/link{j + 1}", show_axes=False))
            segment = np.array([[(0.0, 0.0, 0.0), (length, 0.0, 0.0)]])
            scene.add_line_segments(f"{self._prefix}/link{j + 1}/segment", segment, LINK_COLOUR,
                                    thickness=5.0, thickness_units="screen")
        self._handles = [*self._masses, *self._links]
        self.draw((0.0, 0.0))

    def rebuild(self, params: ArmParams) -> None:
        """Drawn again for a changed model (lengths, masses); the trace starts afresh."""
        for handle in self._handles:
            handle.remove()
        if self._trace is not None:
            self._trace.remove()
            self._trace = None
        self._build(params)

    def draw(self, q) -> None:
        """The arm at θ = ``q``: masses and links move together, in one frame."""
        elbow, tip = forward_kinematics(q, (self.params.l1, self.params.l2))
        e3, t3 = (*elbow, 0.0), (*tip, 0.0)
        with self._server.atomic():
            self._links[0].wxyz = about_z(q[0])
            self._links[1].position, self._links[1].wxyz = e3, about_z(q[0] + q[1])
            self._masses[0].position = e3
            self._masses[1].position = t3

    def draw_trace(self, tip: np.ndarray) -> None:
        """The end effector's path through the points ``tip`` (N, 2), N >= 2."""
        pts = np.zeros((len(tip) - 1, 2, 3))
        pts[:, 0, :2], pts[:, 1, :2] = tip[:-1], tip[1:]
        if self._trace is None:
            self._trace = self._server.scene.add_line_segments(self._trace_prefix, pts, TRACE_COLOUR,
                                                               thickness=2.0, thickness_units="screen")
        else:
            self._trace.points = pts
