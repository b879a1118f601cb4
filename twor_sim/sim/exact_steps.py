"""Exact physics steps while paused (what ``~/step_simulation`` and ``~/simulate_steps`` run,
:mod:`twor_sim.ros.parts.simulation_control`): a :class:`~twor_sim.sim.sample_loop.SampleLoop`
holds one :class:`ExactSteps` (its ``exact``). :meth:`ExactSteps.run` runs ``n`` steps at
once, :meth:`ExactSteps.start` a :class:`StepRun` in chunks (to the next sample boundary, at
most :data:`~twor_sim.sim.simulation.STOP_CHECK_STEPS`) on the loop's ticks, the driver's lock
let go between them. Either may end between two boundaries (each one reached is published);
stepping on from there runs to the next one as usual.
"""

from __future__ import annotations

from collections.abc import Callable

from .simulation import STOP_CHECK_STEPS
from .time_modes import Plan

__all__ = ["ExactSteps", "StepRun", "RunEnd", "NotSteppable"]


class NotSteppable(RuntimeError):
    """Exact steps asked for in a state that does not allow them; nothing ran. ``reason``:
    :attr:`RUNNING` (not paused), :attr:`FAULT` (the state diverged: reset first) or
    :attr:`BUSY` (a :class:`StepRun` is in flight); the message says it in a sentence."""

    RUNNING = "running"
    FAULT = "fault"
    BUSY = "busy"

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


class RunEnd:
    """Why a :class:`StepRun` ended (its ``ended``)."""

    DONE = "done"  # every step asked for ran
    CANCELLED = "cancelled"  # ExactSteps.cancel
    UNPAUSED = "unpaused"  # set_paused(False) before the end: simulated time runs on from there
    STOPPED = "stopped"  # SampleLoop.stop: reset and paused
    FAULT = "fault"  # the state diverged (on_fault was called); the last good state is kept
    LIMIT = "limit"  # the run limit (run_until) was reached


class StepRun:
    """A run of exactly ``steps`` physics steps while paused (:meth:`ExactSteps.start`).
    ``done``: steps run so far; ``ended``: None while it runs, else a :class:`RunEnd` value.
    ``on_progress(run)`` is called after each chunk and once at the end, by the thread that
    drives the loop (its lock held)."""

    __slots__ = ("steps", "done", "ended", "on_progress")

    def __init__(self, steps: int, on_progress: Callable[[StepRun], None] | None = None) -> None:
        self.steps = steps
        self.done = 0
        self.ended: str | None = None
        self.on_progress = on_progress or (lambda run: None)

    @property
    def remaining(self) -> int:
        return self.steps - self.done

    def __repr__(self) -> str:
        return f"StepRun(steps={self.steps}, done={self.done}, ended={self.ended!r})"


class ExactSteps:
    """The exact steps of one sample loop (``loop``: its public interface only); ``in_flight``:
    the :class:`StepRun` under way, or None."""

    def __init__(self, loop) -> None:
        self._loop, self.in_flight = loop, None

    def run(self, n: int) -> int:
        """While paused: run exactly ``n`` physics steps now and stay paused. Returns the
        steps run: ``n``, fewer only at a fault, a stop request or the run limit. Raises
        ``ValueError`` for ``n`` not an int >= 0, :class:`NotSteppable` (nothing runs) when
        not paused, after a fault, or while a :class:`StepRun` is in flight."""
        return self._loop.advance(self._asked(n))

    def start(self, n: int, on_progress: Callable[[StepRun], None] | None = None) -> StepRun:
        """While paused: start a :class:`StepRun` of exactly ``n`` steps, run by the next
        ticks (the driver wakes the loop). ``n`` = 0 ends at once (``on_progress`` called).
        Raises as :meth:`run`."""
        run = self.in_flight = StepRun(self._asked(n), on_progress)
        if n == 0:
            self.end(RunEnd.DONE)
        return run

    def cancel(self) -> StepRun | None:
        """End the :class:`StepRun` in flight (``ended`` = cancelled) after the steps already
        run; the loop stays paused where it is. Returns it, or None if none was in flight."""
        run = self.in_flight
        self.end(RunEnd.CANCELLED)
        return run

    def end(self, why: str) -> None:
        """End the run in flight, if any, for ``why`` (a :class:`RunEnd` value)."""
        run, self.in_flight = self.in_flight, None
        if run is not None:
            run.ended = why
            run.on_progress(run)

    def tick(self) -> Plan:
        """One tick of the run in flight: a chunk, its progress, maybe its end."""
        run, loop = self.in_flight, self._loop
        sim = loop.sim
        k = min(run.remaining, STOP_CHECK_STEPS, loop.schedule.next_publish_step(sim.steps) - sim.steps)
        run.done += loop.advance(k)
        if loop.stop_requested():
            return Plan()
        if run.remaining == 0:
            self.end(RunEnd.DONE)
        elif sim.fault is not None:
            self.end(RunEnd.FAULT)
        elif loop.limit_reached:
            self.end(RunEnd.LIMIT)
        else:
            run.on_progress(run)
        return Plan(wake_ns=loop.clock())  # look again at once: the next chunk, or the paused plan

    def _asked(self, n) -> int:
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"steps must be an int >= 0 (got {n!r})")
        loop = self._loop
        if not loop.paused:
            raise NotSteppable(NotSteppable.RUNNING, "not paused: exact steps run only while paused")
        if loop.sim.fault is not None:
            raise NotSteppable(NotSteppable.FAULT, f"the state diverged, reset first: {loop.sim.fault}")
        if self.in_flight is not None:
            busy = f"already stepping ({self.in_flight.remaining} steps to go)"
            raise NotSteppable(NotSteppable.BUSY, busy)
        return n
