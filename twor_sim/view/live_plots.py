"""The viewer page's live plots against simulated time: θ (beside θ_d with a computed-torque
controller), θ̇, the applied τ and the total energy, each of at most :data:`PLOT_POINTS`
samples. Drawing only, no ROS.
"""

from __future__ import annotations

import numpy as np

from .history import RunHistory
from .scene import MASS_COLOURS

__all__ = ["LivePlots", "PLOT_POINTS"]

#: Samples per plot at most.
PLOT_POINTS = 400


def _rgb(c) -> str:
    return f"rgb({c[0]}, {c[1]}, {c[2]})"


def _empty(n: int):
    """Placeholder data for a plot of n - 1 series before the first samples: two points
    (uPlot mounted with no data at all never shows the x axis or lines afterwards)."""
    return (np.array([0.0, 1.0]), *(np.zeros(2) for _ in range(n - 1)))


class LivePlots:
    """The plots, in a folder "Plots" on ``gui`` (θ_d's hidden until :meth:`show_desired`)."""

    def __init__(self, gui) -> None:
        axes = {"x": {"time": False}}
        j1, j2 = MASS_COLOURS
        pair = ({"label": "t (s)"}, {"label": "joint 1", "stroke": _rgb(j1)},
                {"label": "joint 2", "stroke": _rgb(j2)})
        with gui.add_folder("Plots"):
            self._plots = {
                "q": gui.add_uplot(_empty(3), pair, title="θ (rad)", scales=axes, aspect=2.0),
                # computed torque: θ beside its θ_d (dashed), in place of the θ plot
                "q_d": gui.add_uplot(_empty(5), (*pair, *({"label": f"θ_d {j + 1}", "stroke": _rgb(c),
                                                           "dash": [6, 4]} for j, c in enumerate((j1, j2)))),
                                     title="θ and θ_d (rad)", scales=axes, aspect=2.0, visible=False),
                "dq": gui.add_uplot(_empty(3), pair, title="θ̇ (rad/s)", scales=axes, aspect=2.0),
                "tau": gui.add_uplot(_empty(3), pair, title="applied τ (N·m)", scales=axes, aspect=2.0),
                "E": gui.add_uplot(_empty(2), ({"label": "t (s)"},
                                               {"label": "E", "stroke": "rgb(0, 140, 60)"}),
                                   title="total energy E = T + V (J)", scales=axes, aspect=2.0),
            }

    def show_desired(self, shown: bool) -> None:
        """θ beside θ_d (computed torque) in place of the θ plot, or back."""
        self._plots["q"].visible, self._plots["q_d"].visible = not shown, shown

    def draw(self, history: RunHistory, k, desired: bool) -> None:
        """The samples ``k`` (indices) of ``history``; ``desired``: θ_d too."""
        t = history.times()[k]
        for key, series in (("q", history.positions()), ("dq", history.velocities()),
                            ("tau", history.efforts())):
            self._plots[key].data = (t, series[k, 0], series[k, 1])
        if desired:
            q, qd = history.positions()[k], history.desired()[k]
            known = np.isfinite(qd).all(axis=1)  # θ_d from the controller's first ~/desired on
            if known.sum() >= 2:
                self._plots["q_d"].data = (t[known], q[known, 0], q[known, 1], qd[known, 0], qd[known, 1])
        self._plots["E"].data = (t, history.energy()[k])
