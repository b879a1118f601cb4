"""Joint trajectories as joint_trajectory_controller reads them, without ROS.

A :class:`Trajectory` is a validated value built from the plain arrays of a
``trajectory_msgs/JointTrajectory``, joints matched by name and stored in the controller's
order, times in integer ns. Anything it cannot follow raises :class:`InvalidTrajectory` with
a sentence saying what is wrong, and nothing of it is used.

>>> traj = Trajectory.build(("joint1", "joint2"), ["joint2", "joint1"], [1_000_000_000], [[0.5, 1.0]])
>>> traj.points
(Waypoint(time_ns=1000000000, positions=(1.0, 0.5), velocities=None, accelerations=None),)
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..validation import is_real, is_sequence, shown_seconds

__all__ = ["InvalidTrajectory", "Waypoint", "Trajectory", "Pair"]

Pair = tuple[float, float]


class InvalidTrajectory(ValueError):
    """A trajectory refused whole; the message says why, in words meant for a log line."""


@dataclass(frozen=True)
class Waypoint:
    """One point, in the controller's joint order; ``time_ns`` is its time_from_start.
    ``velocities`` / ``accelerations`` are None when the point does not give them."""

    time_ns: int
    positions: Pair
    velocities: Pair | None = None
    accelerations: Pair | None = None


_SINGULAR = {"positions": "position", "velocities": "velocity", "accelerations": "acceleration",
             "efforts": "effort"}


def _values(what: str, index: int, kind: str, values: Any, names: Sequence[str],
            required: bool) -> list | None:
    """A point's array as floats in the message's joint order (None if empty and optional)."""
    n = len(names)
    if not is_sequence(values):
        raise InvalidTrajectory(f"{what} {index}: {kind} must be a list of numbers (got {values!r})")
    if len(values) == 0 and not required:
        return None
    if len(values) != n:
        raise InvalidTrajectory(f"{what} {index} has {len(values)} {kind} for {n} joints")
    out = []
    for name, v in zip(names, values):
        if not is_real(v) or not math.isfinite(float(v)):
            raise InvalidTrajectory(f"{what} {index}: {_SINGULAR[kind]} of joint '{name}' is {v!r}")
        out.append(float(v))
    return out


@dataclass(frozen=True)
class Trajectory:
    """A validated trajectory in the controller's joint order.

    ``start_ns`` is the start time (the message's ``header.stamp``; 0: at the next
    sample's time), ``points`` have strictly increasing ``time_ns`` >= 0. Build it with
    :meth:`build`, which validates.
    """

    start_ns: int
    points: tuple[Waypoint, ...]

    @property
    def duration_ns(self) -> int:
        """The last point's time_from_start."""
        return self.points[-1].time_ns

    @classmethod
    def build(cls, joint_names: Sequence[str], names: Sequence[str], times_ns: Sequence[int],
              positions: Sequence[Sequence[float]], velocities: Sequence[Sequence[float]] | None = None,
              accelerations: Sequence[Sequence[float]] | None = None,
              efforts: Sequence[Sequence[float]] | None = None, start_ns: int = 0) -> Trajectory:
        """From the message's arrays: ``names`` its joint_names, and per point (index i)
        ``times_ns[i]`` (time_from_start, integer ns), ``positions[i]`` (one per name),
        ``velocities[i]``, ``accelerations[i]``, ``efforts[i]`` (each empty, or one per
        name; ``None`` for the whole argument: all empty). Efforts are not used, only
        checked. ``joint_names`` are the controller's two joints; the message must name
        each exactly once, and no other. Raises :class:`InvalidTrajectory`.

        >>> try:
        ...     Trajectory.build(("a", "b"), ["a", "b"], [0, 0], [[0.0, 0.0], [1.0, 1.0]])
        ... except InvalidTrajectory as e:
        ...     print(e)
        point 1's time_from_start (0 s) is not after point 0's (0 s)
        """
        if not is_sequence(names) or not all(isinstance(n, str) for n in names):
            raise InvalidTrajectory(f"joint_names must be a list of strings (got {names!r})")
        names = list(names)
        for n in names:
            if names.count(n) > 1:
                raise InvalidTrajectory(f"joint '{n}' appears {names.count(n)} times in joint_names {names}")
            if n not in joint_names:
                raise InvalidTrajectory(
                    f"unknown joint '{n}' (the controller's joints are {list(joint_names)})")
        for j in joint_names:
            if j not in names:
                raise InvalidTrajectory(f"joint '{j}' is missing (trajectory joint_names: {names})")
        order = [names.index(j) for j in joint_names]
        try:
            start = operator.index(start_ns)
            times = [operator.index(t) for t in times_ns]
        except TypeError:
            raise InvalidTrajectory("times must be integer nanoseconds") from None
        if start < 0:
            raise InvalidTrajectory(f"the start time (header.stamp) is negative ({shown_seconds(start)})")
        n_points = len(times)
        if n_points == 0:
            raise InvalidTrajectory("the trajectory has no points")
        columns = {"positions": positions, "velocities": velocities, "accelerations": accelerations,
                   "efforts": efforts}
        for kind, column in columns.items():
            if column is not None and len(column) != n_points:
                raise InvalidTrajectory(f"{len(column)} lists of {kind} for {n_points} points")
        points = []
        for i, t in enumerate(times):
            if t < 0:
                raise InvalidTrajectory(f"point {i} has a negative time_from_start ({shown_seconds(t)})")
            if i > 0 and t <= times[i - 1]:
                raise InvalidTrajectory(f"point {i}'s time_from_start ({shown_seconds(t)}) is not after "
                                        f"point {i - 1}'s ({shown_seconds(times[i - 1])})")
            row = {}
            for kind, column in columns.items():
                values = [] if column is None else column[i]
                got = _values("point", i, kind, values, names, required=kind == "positions")
                row[kind] = None if got is None else (got[order[0]], got[order[1]])
            points.append(Waypoint(t, row["positions"], row["velocities"], row["accelerations"]))
        return cls(start, tuple(points))
