"""The in-process extras of the ``simulator`` node (docs/interface.md, "In-process extras"):
what a driver in the same process (``twor_sim.testing``, the fleet, the tests) reads of a
running :class:`~twor_sim.ros.simulator_node.SimulatorNode`, consistently under its lock, and
the run limit it sets (:meth:`SimulatorExtras.run_until`).

:class:`SimulatorExtras` is a base class of ``SimulatorNode``, not used alone: it reads the
node's ``_lock``, ``_sim``, ``_out``, ``_sensors``, ``_cfg``, ``_mode``, ``_schedule``,
``_paused``, ``_failed`` and ``_start_ns``, keeps ``_limit_step`` and wakes the physics with
``_wake()``. :meth:`SimulatorExtras._halted` is the one rule for when simulated time stands
still (paused, a fault until ``~/reset``, the run limit).
"""

from __future__ import annotations

import time

from ..model.dynamics import ArmParams
from ..sim.time_modes import Halt

__all__ = ["SimulatorExtras"]


class SimulatorExtras:
    """The read-only view and the run limit of a :class:`~twor_sim.ros.simulator_node.SimulatorNode`."""

    def state(self) -> tuple[int, tuple[float, float], tuple[float, float], tuple[float, float]]:
        """(simulated time ns, θ, θ̇, torque of the last step) now, read consistently."""
        with self._lock:
            s = self._sim
            return s.time_ns, s.positions, s.velocities, s.last_applied_effort

    def published_sample(self) -> tuple[int, tuple, tuple, tuple]:
        """(stamp ns, position, velocity, effort) of the last JointState published: what
        ``joint_states`` carried (differs from :meth:`state` with sensor noise)."""
        with self._lock:
            return self._out.last()

    @property
    def publishes_truth(self) -> bool:
        """True while ``~/true_joint_states`` goes out beside every sample (sensor noise or
        encoder resolution set)."""
        with self._lock:
            return self._sensors.active

    @property
    def arm_params(self) -> ArmParams:
        """The arm simulated now (``masses``, ``lengths``, ``gravity``)."""
        return self._cfg.sim.params

    @property
    def failed(self) -> bool:
        """True once the physics thread has died of an unexpected error (context shut down)."""
        return self._failed

    @property
    def start_time_ns(self) -> int:
        """Stamp of simulated time 0 (0 with ``publish_clock``, else the start wall time)."""
        return self._start_ns

    @property
    def time_ns(self) -> int:
        """Simulated time now (integer ns since the start)."""
        with self._lock:
            return self._sim.time_ns

    @property
    def lockstep_timeouts(self) -> int:
        """How often lockstep went on without an answer (lockstep_timeout)."""
        return self._mode.timeouts

    # --------------------------------------------------------------------- run limit
    def run_until(self, time_ns: int | None) -> int | None:
        """Simulate up to simulated time ``time_ns`` (rounded up to a sample boundary) and
        hold there, as if paused but republishing nothing; None lifts the limit. Returns the
        simulated time (ns) of the boundary. For in-process drivers (``twor_sim.testing``)."""
        with self._lock.counted():
            was_halted = self._halted()
            if time_ns is None:
                self._limit_step = None
            else:
                step = self._sim.first_step_at(time_ns)
                self._limit_step = self._schedule.first_publish_step_at_or_after(step)
            if was_halted and self._halted() is None:
                self._mode.resume(time.monotonic_ns(), self._sim.steps)
            limit = None if self._limit_step is None else self._sim.steps_to_ns(self._limit_step)
        self._wake()
        return limit

    def _halted(self) -> str | None:
        if self._paused or self._sim.fault is not None:  # a fault pauses until ~/reset
            return Halt.PAUSED
        if self._limit_step is not None and self._sim.steps >= self._limit_step:
            return Halt.LIMIT
        return None
