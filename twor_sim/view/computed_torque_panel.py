"""The page's controls for a ``computed_torque`` controller: its gains (kp in 1/s², kd in 1/s)
and a move (a goal pose and a duration, sent as a one-point JointTrajectory). Drawing only, no
ROS: what the controls ask for goes to the page's :class:`~twor_sim.view.page.Controls`
through ``enqueue``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

__all__ = ["ComputedTorquePanel", "MOVE_SECONDS"]

#: The move's default duration (s).
MOVE_SECONDS = 2.0


class ComputedTorquePanel:
    """A folder "Computed torque" on ``gui`` (hidden until :attr:`visible` is set).
    ``from_page(action)`` makes a viser callback that enqueues ``action`` for changes
    made on the page."""

    def __init__(self, gui, controls, from_page: Callable) -> None:
        self._controls = controls
        self.folder = gui.add_folder("Computed torque", visible=False)
        with self.folder:
            marks = ((-math.pi, "−π"), (0.0, "0"), (math.pi, "π"))
            self.goal = [gui.add_slider(f"goal θ{j + 1} (rad)", -math.pi, math.pi, 0.01, 0.0, marks=marks)
                         for j in (0, 1)]
            self.duration = gui.add_number("move duration (s)", MOVE_SECONDS, min=0.0, step=0.5)
            move = gui.add_button("Move to the goal")
            self.kp = gui.add_vector2("kp (1/s²)", (0.0, 0.0), step=5.0)
            self.kd = gui.add_vector2("kd (1/s)", (0.0, 0.0), step=1.0)
        move.on_click(from_page(self.send_move))
        self.kp.on_update(from_page(lambda: self._send_gain("kp", self.kp.value)))
        self.kd.on_update(from_page(lambda: self._send_gain("kd", self.kd.value)))

    @property
    def visible(self) -> bool:
        return bool(self.folder.visible)

    @visible.setter
    def visible(self, shown: bool) -> None:
        if self.folder.visible != shown:
            self.folder.visible = shown

    @property
    def fields(self) -> dict:
        """The fields that show the controller's parameters, by name."""
        return {"kp": self.kp, "kd": self.kd}

    def send_move(self) -> None:
        goal = [float(s.value) for s in self.goal]
        seconds = float(self.duration.value)
        if not (math.isfinite(seconds) and seconds >= 0.0):
            self._controls.say("**refused**: the move's duration must be a number of seconds >= 0")
            return
        self._controls.move(goal, seconds)

    def _send_gain(self, name: str, value) -> None:
        self._controls.set_controller(name, [float(v) for v in value])
