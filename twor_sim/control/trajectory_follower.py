"""Following joint trajectories over time, as joint_trajectory_controller does, without ROS.

A :class:`TrajectoryFollower` turns the validated trajectories it is given into the desired
state θ_d, θ̇_d, θ̈_d (rad, rad/s, rad/s²) at each sample time (integer ns).

>>> traj = Trajectory.build(("joint1", "joint2"), ["joint2", "joint1"], [1_000_000_000], [[0.5, 1.0]])
>>> follower = TrajectoryFollower()
>>> follower.submit(traj, now_ns=None)
>>> follower.desired(0, (0.0, 0.0)).positions  # start-up: the measured pose; the trajectory starts now
(0.0, 0.0)
>>> follower.desired(500_000_000, (0.0, 0.0))  # halfway, linear (positions only)
Desired(positions=(0.5, 0.25), velocities=(1.0, 0.5), accelerations=(0.0, 0.0))
"""

from __future__ import annotations

import bisect
import operator
from typing import NamedTuple

from ..stamps import NS_PER_SEC
from ..validation import shown_seconds
from .trajectory import InvalidTrajectory, Pair, Trajectory, Waypoint

__all__ = ["Desired", "interpolate", "TrajectoryFollower"]

_ZERO: Pair = (0.0, 0.0)


class Desired(NamedTuple):
    """The desired state at one time: θ_d (rad), θ̇_d (rad/s), θ̈_d (rad/s²)."""

    positions: Pair
    velocities: Pair
    accelerations: Pair


def interpolate(a: Waypoint, b: Waypoint, elapsed_ns: int) -> Desired:
    """The state ``elapsed_ns`` after point ``a`` on the way to ``b``, as
    joint_trajectory_controller interpolates: quintic if both give velocities and
    accelerations, cubic if both give velocities, else linear (positions only). The
    boundary values a point does not give are taken as 0 for velocity (cubic) and
    acceleration (cubic, quintic). ``elapsed_ns`` is clipped to [0, b.time_ns − a.time_ns].

    >>> a, b = Waypoint(0, (0.0, 0.0), (0.0, 0.0)), Waypoint(2_000_000_000, (1.0, -1.0), (0.0, 0.0))
    >>> interpolate(a, b, 1_000_000_000)  # cubic, halfway: half the way, at top speed
    Desired(positions=(0.5, -0.5), velocities=(0.75, -0.75), accelerations=(0.0, 0.0))
    """
    span_ns = b.time_ns - a.time_ns
    elapsed_ns = min(max(elapsed_ns, 0), span_ns)
    T = span_ns / NS_PER_SEC
    t = elapsed_ns / NS_PER_SEC
    pos, vel, acc = [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]
    cubic = a.velocities is not None and b.velocities is not None
    quintic = cubic and a.accelerations is not None and b.accelerations is not None
    for i in range(2):
        p0, p1 = a.positions[i], b.positions[i]
        if quintic:
            v0, v1, a0, a1 = a.velocities[i], b.velocities[i], a.accelerations[i], b.accelerations[i]
            T2, T3 = T * T, T * T * T
            c = (p0, v0, 0.5 * a0,
                 (-20.0 * p0 + 20.0 * p1 - 3.0 * a0 * T2 + a1 * T2 - 12.0 * v0 * T - 8.0 * v1 * T)
                 / (2.0 * T3),
                 (30.0 * p0 - 30.0 * p1 + 3.0 * a0 * T2 - 2.0 * a1 * T2 + 16.0 * v0 * T + 14.0 * v1 * T)
                 / (2.0 * T3 * T),
                 (-12.0 * p0 + 12.0 * p1 - a0 * T2 + a1 * T2 - 6.0 * v0 * T - 6.0 * v1 * T) / (2.0 * T3 * T2))
        elif cubic:
            v0, v1 = a.velocities[i], b.velocities[i]
            c = (p0, v0, (-3.0 * p0 + 3.0 * p1 - 2.0 * v0 * T - v1 * T) / (T * T),
                 (2.0 * p0 - 2.0 * p1 + v0 * T + v1 * T) / (T * T * T), 0.0, 0.0)
        else:
            c = (p0, (p1 - p0) / T if T > 0.0 else 0.0, 0.0, 0.0, 0.0, 0.0)
        pos[i] = c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5]))))
        vel[i] = c[1] + t * (2.0 * c[2] + t * (3.0 * c[3] + t * (4.0 * c[4] + t * 5.0 * c[5])))
        acc[i] = 2.0 * c[2] + t * (6.0 * c[3] + t * (12.0 * c[4] + t * 20.0 * c[5]))
    return Desired((pos[0], pos[1]), (vel[0], vel[1]), (acc[0], acc[1]))


class _Rest:
    """A pose held at rest (start-up: the first measured pose)."""

    start_ns = None
    previous = None

    def __init__(self, positions: Pair) -> None:
        self._desired = Desired(positions, _ZERO, _ZERO)

    def sample(self, t_ns: int) -> Desired:
        return self._desired


class _Anchored:
    """A trajectory anchored at its start time, following ``previous`` before it."""

    def __init__(self, previous, start_ns: int, trajectory: Trajectory) -> None:
        self.previous = previous
        self.start_ns = start_ns
        knots = [Waypoint(start_ns + p.time_ns, p.positions, p.velocities, p.accelerations)
                 for p in trajectory.points]
        if knots[0].time_ns > start_ns:  # move from the state it had at the start time
            before = previous.sample(start_ns)
            knots.insert(0, Waypoint(start_ns, *before))
        self._knots = knots
        self._times = [k.time_ns for k in knots]
        last = knots[-1]
        self._end = Desired(last.positions, _ZERO, _ZERO)

    def sample(self, t_ns: int) -> Desired:
        if t_ns < self.start_ns:  # (what came before is dropped once this has started)
            return self.previous.sample(t_ns) if self.previous is not None else self.sample(self.start_ns)
        if t_ns >= self._times[-1]:
            return self._end
        i = bisect.bisect_right(self._times, t_ns) - 1
        a, b = self._knots[i], self._knots[i + 1]
        return interpolate(a, b, t_ns - a.time_ns)


class TrajectoryFollower:
    """The desired state over time, from the trajectories submitted, with
    joint_trajectory_controller's semantics (docs/interface.md, node ``computed_torque``,
    "Trajectories"): a trajectory starts at its ``start_ns`` (0: the next sample's time).

    Times are integer ns and must not go backwards; :meth:`reset` starts again from nothing
    (the node does so when the sample times jump back: a new time base).
    """

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Back to start-up: no plan (the next sample's pose is held), nothing pending."""
        self._plan = None
        self._pending: list[Trajectory] = []
        self._latest_ns: int | None = None

    def submit(self, trajectory: Trajectory, now_ns: int | None) -> None:
        """Take ``trajectory``, to start at its start time. ``now_ns`` is the latest sample
        time known (None: none yet). Like joint_trajectory_controller, refuses (raises
        :class:`InvalidTrajectory`) one with a start time that ends before ``now_ns``."""
        if now_ns is None:
            now_ns = self._latest_ns
        if trajectory.start_ns != 0 and now_ns is not None:
            end = trajectory.start_ns + trajectory.duration_ns
            if end < now_ns:
                raise InvalidTrajectory(
                    f"the trajectory ends in the past ({shown_seconds(now_ns - end)} before the latest "
                    f"sample, its start time being {shown_seconds(trajectory.start_ns)}); use a stamp of 0 "
                    "to start at the next sample")
        self._pending.append(trajectory)

    def desired(self, t_ns: int, measured_positions: Pair) -> Desired:
        """θ_d, θ̇_d, θ̈_d at sample time ``t_ns`` (integer ns); ``measured_positions`` is
        the pose held when there is no plan yet (start-up)."""
        t_ns = operator.index(t_ns)
        if self._plan is None:
            self._plan = _Rest((float(measured_positions[0]), float(measured_positions[1])))
        for trajectory in self._pending:
            start = t_ns if trajectory.start_ns == 0 else trajectory.start_ns
            self._plan = _Anchored(self._plan, start, trajectory)
        self._pending.clear()
        self._latest_ns = t_ns
        # What started at or before t_ns makes everything older unneeded (times go forward).
        plan = self._plan
        while plan.previous is not None and plan.start_ns > t_ns:
            plan = plan.previous
        plan.previous = None
        return self._plan.sample(t_ns)
