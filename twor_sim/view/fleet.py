"""The fleet on the viewer's page, without ROS: which arms there are (from the ROS graph's
names, given as plain lists) and a grid of small arms coloured by status, beside the
selected arm drawn large.
"""

from __future__ import annotations

import math
from dataclasses import replace

from ..model.dynamics import ArmParams
from .scene import ArmDrawing

__all__ = ["find_arms", "natural_order", "grid_cells", "FleetGrid", "STATUS_COLOURS", "FLEET_CENTRE",
           "FLEET_REACH", "SMALL_SCALE"]

#: The topic whose publishers (beside a simulator) mark an arm of the fleet.
JOINT_STATES = "joint_states"
#: In fleet mode, x of the point the camera looks at, in reaches R.
FLEET_CENTRE = 1.1
#: In fleet mode, the reach (in reaches R) of the workspace the camera sees about FLEET_CENTRE.
FLEET_REACH = 2.2
#: A small arm's reach, as a fraction of its cell's side.
SMALL_SCALE = 0.4
#: The status colours by /diagnostics level (0 OK, 1 WARN, 2 ERROR, 3 STALE; None: not heard).
STATUS_COLOURS = {0: (40, 170, 60), 1: (240, 160, 0), 2: (220, 0, 0), 3: (120, 120, 120),
                  None: (190, 190, 190)}


def find_arms(topics, nodes, simulator: str = "simulator", under: str = "/") -> list[str]:
    """The namespaces (``/arm0``, …; ``/`` for the root) that hold an arm: a ``joint_states``
    topic in a namespace that also has a node named ``simulator``, below ``under``; sorted
    with arm numbers in numeric order. ``topics``: topic names; ``nodes``: (name, namespace).

    >>> find_arms(["/arm10/joint_states", "/arm2/joint_states", "/x/joint_states", "/rosout"],
    ...           [("simulator", "/arm2"), ("simulator", "/arm10"), ("fleet", "/")])
    ['/arm2', '/arm10']
    """
    with_simulator = {ns.rstrip("/") or "/" for name, ns in nodes if name == simulator}
    under = under.rstrip("/")
    found = set()
    for topic in topics:
        if topic.rsplit("/", 1)[-1] != JOINT_STATES:
            continue
        ns = topic[: -len(JOINT_STATES) - 1] or "/"
        if ns in with_simulator and (ns == "/" and not under or ns == under or ns.startswith(under + "/")):
            found.add(ns)
    return sorted(found, key=natural_order)


def natural_order(ns: str):
    """Sort key: ``/arm2`` before ``/arm10``."""
    digits = "".join(c for c in ns if c.isdigit())
    return (ns.rstrip("0123456789"), int(digits) if ns[-1:].isdigit() else -1, ns)


def grid_cells(n: int, reach: float) -> tuple[list[tuple[float, float]], float]:
    """The centres of ``n`` cells and their side (m), row by row from the top left, for a
    selected arm of ``reach`` R with its base at the origin: ``ceil(sqrt(n))`` columns of
    square cells filling x ∈ [1.2 R, 3.2 R], y ∈ [−R, R]. A small arm is drawn at
    :data:`SMALL_SCALE` of its cell's side, its base at the cell's centre.

    >>> grid_cells(4, 1.0)
    ([(1.7, 0.5), (2.7, 0.5), (1.7, -0.5), (2.7, -0.5)], 1.0)
    """
    cols = max(1, math.ceil(math.sqrt(n)))
    side = 2.0 * reach / cols
    centres = [(round(1.2 * reach + side * (k % cols + 0.5), 12), round(reach - side * (k // cols + 0.5), 12))
               for k in range(n)]
    return centres, side


class FleetGrid:
    """Small arms on ``server``'s scene, one per namespace (:meth:`set_arms`), under
    ``/fleet``; :meth:`draw` moves one, :meth:`set_status` colours its base. A dropdown
    "arm" on the page selects the arm drawn large: ``enqueue(lambda: select(ns))``."""

    def __init__(self, server, params: ArmParams, select, enqueue) -> None:
        self._server, self._params = server, params
        self._select, self._enqueue = select, enqueue
        self.dropdown = None
        self.arms: dict[str, ArmDrawing] = {}
        self.status: dict = {}  # base markers by namespace
        self.levels: dict = {}  # the /diagnostics level shown, by namespace
        self.cells: dict[str, tuple[float, float]] = {}
        self._frames: list = []

    def set_arms(self, namespaces: list[str]) -> None:
        """Lay out the grid again for ``namespaces`` (poses and colours kept)."""
        if list(namespaces) == list(self.arms):
            return
        if self.dropdown is None:
            gui = self._server.gui
            self.dropdown = gui.add_dropdown("arm", tuple(namespaces), initial_value=namespaces[0],
                                             order=-1.0)
            self.dropdown.on_update(self._on_pick)
        else:
            self.dropdown.options = tuple(namespaces)
        poses = {ns: getattr(a, "pose", (0.0, 0.0)) for ns, a in self.arms.items()}
        levels = dict(self.levels)
        self.clear()
        reach = self._params.l1 + self._params.l2
        centres, side = grid_cells(len(namespaces), reach)
        scale = SMALL_SCALE * side / reach
        small = replace(self._params, l1=self._params.l1 * scale, l2=self._params.l2 * scale)
        scene = self._server.scene
        for k, (ns, (x, y)) in enumerate(zip(namespaces, centres)):
            cell = f"/fleet/cell{k}"
            self._frames.append(scene.add_frame(cell, show_axes=False, position=(x, y, 0.0)))
            self._frames.append(scene.add_label(f"{cell}/name", ns, position=(-0.45 * side, 0.4 * side, 0.0)))
            self.cells[ns] = (x, y)
            self.arms[ns] = ArmDrawing(self._server, small, prefix=f"{cell}/arm",
                                       trace_prefix=f"{cell}/trace")
            self.status[ns] = scene.add_icosphere(f"{cell}/status", radius=0.08 * side * SMALL_SCALE * 2,
                                                  color=STATUS_COLOURS[None], cast_shadow=False)
            self.draw(ns, poses.get(ns, (0.0, 0.0)))
            self.set_status(ns, levels.get(ns))

    def _on_pick(self, event) -> None:  # viser's thread
        if event.client is not None:
            self._enqueue(lambda ns=self.dropdown.value: self._select(ns))

    def draw(self, ns: str, q) -> None:
        arm = self.arms.get(ns)
        if arm is not None:
            arm.draw(q)
            arm.pose = tuple(q)

    def set_status(self, ns: str, level) -> None:
        """Colour ``ns``'s base by its /diagnostics ``level`` (:data:`STATUS_COLOURS`)."""
        handle = self.status.get(ns)
        if handle is not None and self.levels.get(ns, "unset") != level:
            handle.color = STATUS_COLOURS.get(level, STATUS_COLOURS[None])
            self.levels[ns] = level

    def clear(self) -> None:
        for arm in self.arms.values():
            arm.remove()
        for handle in (*self.status.values(), *reversed(self._frames)):  # children before their cell
            handle.remove()
        self.arms, self.status, self.cells, self.levels, self._frames = {}, {}, {}, {}, []
