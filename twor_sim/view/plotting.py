"""Pictures of a run (no ROS): θ, θ̇, τ and the total energy against time, and a strobe picture
of the arm. matplotlib is imported only when a picture is drawn, and used through its object
API with the Agg canvas (no window, no pyplot state: fine headless and in tests).

    from twor_sim.view.plotting import plot_trajectory
    plot_trajectory("release.png", t, positions, velocities, efforts, ArmParams(1, 1, 1, 1))
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..model.dynamics import ArmParams, energy
from ..model.joint_loads import JointLoads, limit_energy
from ..model.kinematics import forward_kinematics

__all__ = ["plot_trajectory", "STROBE_POSES"]

#: Arm poses drawn in the strobe picture, evenly spaced in time.
STROBE_POSES = 12
_JOINT_COLOURS = ("tab:blue", "tab:orange")


def _as_series(name: str, x, n: int) -> np.ndarray:
    """``x`` as a float array of shape (n, 2), or a ValueError naming it."""
    x = np.asarray(x, dtype=float)
    if x.shape != (n, 2):
        raise ValueError(f"{name} must have shape ({n}, 2) like t, got {x.shape}")
    return x


def plot_trajectory(path, t, positions, velocities, efforts, params: ArmParams,
                    title: str | None = None, joints: JointLoads | None = None) -> Path:
    """Save a figure of a run to ``path`` (format from its suffix, e.g. ``.png``, ``.svg``).

    ``t`` has shape (N,) (seconds), ``positions``, ``velocities`` (rad, rad/s) and
    ``efforts`` (the applied torques, N·m) shape (N, 2); ``params`` is the arm's
    :class:`~twor_sim.model.dynamics.ArmParams` (lengths for the drawing, the whole model for
    the energy E = T + V). Left: θ, θ̇, τ, E against t; right: the arm face-on (x right,
    y up, gravity down) at :data:`STROBE_POSES` moments, later ones darker, with the end
    effector's path. With ``joints`` (the run's :class:`~twor_sim.model.joint_loads.JointLoads`)
    the finite stops are drawn as dashed lines on θ and their spring energy is counted in E.
    Returns the path written; raises ``ValueError`` for arrays of the wrong shape.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"t must have shape (N,) with N >= 1, got {t.shape}")
    n = t.shape[0]
    q = _as_series("positions", positions, n)
    dq = _as_series("velocities", velocities, n)
    tau = _as_series("efforts", efforts, n)
    kinetic, potential = energy(q, dq, params)
    total = np.asarray(kinetic) + np.asarray(potential)
    if joints is not None and joints.has_limits:
        total = total + limit_energy(q, joints)

    from matplotlib.figure import Figure  # lazily: only pictures need matplotlib

    fig = Figure(figsize=(11.0, 6.5), dpi=90, layout="constrained")
    grid = fig.add_gridspec(4, 2, width_ratios=(1.35, 1.0))
    axes = [fig.add_subplot(grid[0, 0])]
    axes += [fig.add_subplot(grid[i, 0], sharex=axes[0]) for i in (1, 2, 3)]
    for ax, series, label in ((axes[0], q, "θ (rad)"), (axes[1], dq, "θ̇ (rad/s)"), (axes[2], tau, "τ (N·m)")):
        for j in (0, 1):
            ax.plot(t, series[:, j], color=_JOINT_COLOURS[j], label=f"joint {j + 1}")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    if joints is not None:
        for j in range(2):
            for x in joints.position_limits[2 * j: 2 * j + 2]:
                if np.isfinite(x):
                    axes[0].axhline(x, color=_JOINT_COLOURS[j], ls="--", lw=0.8, alpha=0.7)
    axes[0].legend(loc="upper right", fontsize="small")
    axes[3].plot(t, total, color="tab:green")
    axes[3].set_ylabel("E = T + V (J)")
    axes[3].set_xlabel("t (s)")
    axes[3].grid(True, alpha=0.3)
    axes[3].ticklabel_format(axis="y", useOffset=False)
    for ax in axes[:3]:
        ax.tick_params(labelbottom=False)

    _strobe(fig.add_subplot(grid[:, 1]), t, q, params)
    if title:
        fig.suptitle(title)
    path = Path(path)
    fig.savefig(path)
    return path


def _strobe(ax, t, q, params: ArmParams) -> None:
    elbow, tip = forward_kinematics(q, (params.l1, params.l2))
    reach = params.l1 + params.l2
    ax.plot(tip[:, 0], tip[:, 1], color="tab:red", lw=1.0, alpha=0.6, label="end effector")
    picks = np.unique(np.linspace(0, len(t) - 1, min(STROBE_POSES, len(t))).round().astype(int))
    for rank, k in enumerate(picks):
        shade = min(1.0, 0.2 + 0.8 * (rank + 1) / len(picks))
        xs, ys = (0.0, elbow[k, 0], tip[k, 0]), (0.0, elbow[k, 1], tip[k, 1])
        ax.plot(xs, ys, color="black", alpha=shade, lw=2.0, solid_capstyle="round")
        ax.plot(xs[1:], ys[1:], "o", color="tab:blue", alpha=shade, ms=7)
    ax.plot(0.0, 0.0, "s", color="dimgray", ms=9)
    ax.annotate("", xy=(-0.85 * reach, -0.85 * reach), xytext=(-0.85 * reach, -0.45 * reach),
                arrowprops={"arrowstyle": "-|>", "color": "gray"})
    ax.text(-0.8 * reach, -0.65 * reach, "g", color="gray")
    ax.set_xlim(-1.1 * reach, 1.1 * reach)
    ax.set_ylim(-1.1 * reach, 1.1 * reach)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"the arm at {len(picks)} moments, t = {t[0]:g}…{t[-1]:g} s", fontsize="medium")
    ax.legend(loc="upper right", fontsize="small")
    ax.grid(True, alpha=0.3)
