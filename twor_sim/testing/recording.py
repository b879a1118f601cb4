"""The recorded run of a simulated arm: :class:`Recorder` is fed by the arm's helper node (in
the executor's thread) and read by the test's thread, both under the arm's condition
variable; :class:`Recording` is a snapshot of the samples as arrays. No rclpy here.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from ..model.dynamics import ArmParams
from ..stamps import stamp_to_ns
from ..validation import torque_pair

__all__ = ["Recording", "Recorder"]


@dataclass(frozen=True)
class Recording:
    """Every sample recorded so far, in order (a snapshot: later runs do not change it), as
    docs/interface.md ("Testing kit", ``Arm.trajectory``) specifies: ``t`` (N,) simulated s
    since the start, ``t_ns`` the same in exact integer ns; ``positions``, ``velocities``
    (N, 2) the true θ, θ̇, ``measured_*`` what ``joint_states`` carried; ``efforts`` (N, 2)
    the torque applied over the period that *ended* at each sample (0 at the first: in
    lockstep ``efforts[k + 1]`` answers sample k); ``params`` the arm's model.
    """

    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    efforts: np.ndarray
    params: ArmParams
    t_ns: np.ndarray
    measured_positions: np.ndarray | None = None
    measured_velocities: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.measured_positions is None:
            object.__setattr__(self, "measured_positions", self.positions)
        if self.measured_velocities is None:
            object.__setattr__(self, "measured_velocities", self.velocities)

    def __len__(self) -> int:
        return len(self.t)

    def plot(self, path, title: str | None = None):
        """Save θ, θ̇, τ and the energy against t to ``path`` (matplotlib, imported now):
        :func:`twor_sim.view.plotting.plot_trajectory`."""
        from ..view.plotting import plot_trajectory

        return plot_trajectory(path, self.t, self.positions, self.velocities, self.efforts, self.params,
                               title=title)


class Recorder:
    """The samples (rows ``(stamp_ns, θ1, θ2, θ̇1, θ̇2, τ1, τ2)``) and the answers seen so far.

    Every change notifies ``cond``; read the attributes holding it. A sample equal to the
    last one is a copy (lockstep republishes a sample until answered, a pause once a second)
    and is recorded once. ``answers`` counts the valid commands seen, ``rejected`` the
    commands the simulator rejects (by its own rule) with the last reason.

    ``truth`` holds what ``~/true_joint_states`` said (θ, θ̇), keyed by (stamp, how many
    samples before it had that stamp), so that it pairs with its sample also after a reset
    (whose sample repeats the stamp); ``first_truth`` is the state of the first row.
    """

    def __init__(self, cond: threading.Condition, first_row: tuple, first_truth: tuple | None = None) -> None:
        self.cond = cond
        self.rows: list[tuple] = [first_row]
        self.answers = 0
        self.rejected: tuple[int, str] = (0, "")
        self.truth: dict[tuple[int, int], tuple] = {}
        self._truth_last: tuple | None = None
        self._truth_seen: dict[int, int] = {}
        if first_truth is not None:
            self._add_truth((first_row[0], *first_truth))

    def _add_truth(self, row: tuple) -> None:
        if row == self._truth_last:
            return  # a copy
        self._truth_last = row
        k = self._truth_seen.get(row[0], 0)
        self._truth_seen[row[0]] = k + 1
        self.truth[(row[0], k)] = row[1:5]

    def has_truth(self, stamp_ns: int) -> bool:
        with self.cond:
            return stamp_ns in self._truth_seen

    def on_truth(self, msg) -> None:
        """A sensor_msgs/JointState on the simulator's ``~/true_joint_states``."""
        row = (stamp_to_ns(msg.header.stamp), *msg.position, *msg.velocity)
        with self.cond:
            self._add_truth(row)
            self.cond.notify_all()

    @property
    def last_stamp_ns(self) -> int:
        return self.rows[-1][0]

    def on_sample(self, msg) -> None:
        """A sensor_msgs/JointState from the simulator."""
        row = (stamp_to_ns(msg.header.stamp), *msg.position, *msg.velocity, *msg.effort)
        with self.cond:
            if row != self.rows[-1]:
                self.rows.append(row)
                self.cond.notify_all()

    def on_command(self, msg) -> None:
        """A std_msgs/Float64MultiArray on effort_commands (lockstep: an answer, if valid)."""
        try:
            torque_pair(msg.data, what="effort command", error=ValueError)  # the simulator's rule
        except ValueError as e:
            with self.cond:
                self.rejected = (self.rejected[0] + 1, str(e))
            return
        with self.cond:
            self.answers += 1

    def recording(self, start_time_ns: int, params: ArmParams) -> Recording:
        """The samples so far, times counted from ``start_time_ns`` (the simulator's start)."""
        with self.cond:
            rows = list(self.rows)
            truth = dict(self.truth)
        stamps = np.array([r[0] for r in rows], dtype=np.int64) - start_time_ns
        a = np.array([r[1:7] for r in rows], dtype=float).reshape(-1, 6)
        true, seen = a[:, 0:4].copy(), {}
        for i, r in enumerate(rows):  # each sample's truth, where it was published
            k = seen[r[0]] = seen.get(r[0], -1) + 1
            if (r[0], k) in truth:
                true[i] = truth[(r[0], k)]
        if np.array_equal(true, a[:, 0:4]):  # no sensor noise: joint_states is the truth
            return Recording(stamps * 1e-9, a[:, 0:2], a[:, 2:4], a[:, 4:6], params, stamps)
        return Recording(stamps * 1e-9, true[:, 0:2], true[:, 2:4], a[:, 4:6], params, stamps,
                         a[:, 0:2], a[:, 2:4])
