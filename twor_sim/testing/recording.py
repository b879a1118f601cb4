"""The recorded run of a simulated arm: every sample the simulator published, and (in
lockstep) the controller's answers counted.

:class:`Recorder` is fed by the arm's helper node (its callbacks run in the arm's executor
thread) and read by the test's thread, both under the arm's condition variable;
:class:`Recording` is what :attr:`Arm.trajectory <twor_sim.testing.arm.Arm.trajectory>`
returns: a snapshot of the samples as arrays. No rclpy here (messages are read by their
fields).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from ..model.dynamics import ArmParams
from ..stamps import stamp_to_ns
from ..validation import torque_pair

__all__ = ["Recording", "Recorder", "Trajectory"]


@dataclass(frozen=True)
class Recording:
    """Every sample recorded so far, in order (a snapshot: later runs do not change it).

    ``t`` (N,): simulated seconds since the start (0 for the first sample);
    ``positions``, ``velocities`` (N, 2): θ, θ̇; ``efforts`` (N, 2): the torque the
    simulator applied over the period that *ended* at each sample (JointState's
    ``effort``; 0 at the first), so in lockstep ``efforts[k + 1]`` is the answer to sample
    k, clamped to ``effort_limits``. ``params``: the arm's model (for energies); ``t_ns``:
    ``t`` in integer nanoseconds, exact (to compare times with ``==``).
    After :meth:`Arm.reset <twor_sim.testing.arm.Arm.reset>` in lockstep the reset state is
    a sample of its own, at the same ``t`` as the one before it.
    """

    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    efforts: np.ndarray
    params: ArmParams
    t_ns: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    def plot(self, path, title: str | None = None):
        """Save θ, θ̇, τ and the energy against t to ``path`` (matplotlib, imported now):
        :func:`twor_sim.view.plotting.plot_trajectory`."""
        from ..view.plotting import plot_trajectory

        return plot_trajectory(path, self.t, self.positions, self.velocities, self.efforts, self.params,
                               title=title)


#: The name :class:`Recording` had before (``twor_sim.testing.Trajectory``); kept importable.
Trajectory = Recording


class Recorder:
    """The samples (rows ``(stamp_ns, θ1, θ2, θ̇1, θ̇2, τ1, τ2)``) and the answers seen so far.

    Every change notifies ``cond``; read the attributes holding it. A sample equal to the
    last one is a copy (lockstep republishes a sample until answered, a pause once a second)
    and is recorded once. ``answers`` counts the valid commands seen, ``rejected`` the
    commands the simulator rejects (by its own rule) with the last reason.
    """

    def __init__(self, cond: threading.Condition, first_row: tuple) -> None:
        self.cond = cond
        self.rows: list[tuple] = [first_row]
        self.answers = 0
        self.rejected: tuple[int, str] = (0, "")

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
        stamps = np.array([r[0] for r in rows], dtype=np.int64) - start_time_ns
        a = np.array([r[1:7] for r in rows], dtype=float).reshape(-1, 6)
        return Recording(stamps * 1e-9, a[:, 0:2], a[:, 2:4], a[:, 4:6], params, stamps)
