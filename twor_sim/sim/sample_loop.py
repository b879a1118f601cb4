"""One arm's whole sample loop, ROS-free: what the ``simulator`` node, the fleet, the testing
kit and the Gymnasium environment all drive.

A :class:`SampleLoop` owns a :class:`~twor_sim.sim.simulation.Simulator`, its
:class:`~twor_sim.sim.sensors.Sensors`, the time mode (:mod:`twor_sim.sim.time_modes`) and
the publish schedule. Its driver calls :meth:`SampleLoop.tick` at each wake-up and
:meth:`SampleLoop.command` for each command; the loop steps, cuts at sample boundaries,
checks for a stop request, keeps a faulting sample out, halts (pause, fault, run limit) and
hands every sample that goes out to ``on_sample`` as a :class:`Sample`. While paused it
also runs exactly a given number of physics steps (:meth:`SampleLoop.step_exactly` at once,
:meth:`SampleLoop.start_steps` in chunks on its ticks: a :class:`StepRun`), which may end
between two sample boundaries; stepping on from there runs to the next boundary as usual.
Not thread-safe:
the driver serialises calls (the node holds its lock around each). Wall time comes from
``clock`` (integer ns, steady), so tests run without waiting.

>>> from twor_sim.sim.time_modes import Timing
>>> out = []
>>> loop = SampleLoop(SimConfig(), Timing(1000.0, publish_rate=100.0, real_time_factor=0.0),
...                   on_sample=out.append, clock=lambda: 0)
>>> loop.publish().time_ns, loop.tick().steps, out[-1].time_ns
(0, 10, 10000000)
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from typing import NamedTuple

from .config import SimConfig
from .sensors import Sensors
from .simulation import Simulator, StateDiverged
from .time_modes import Halt, Plan, Timing

__all__ = ["Sample", "SampleLoop", "STOP_CHECK_STEPS", "StepRun", "RunEnd", "NotSteppable"]

#: Most steps run between checks for a stop request (a long sample must not delay a stop).
STOP_CHECK_STEPS = 10_000


class Sample(NamedTuple):
    """One sample as it goes out: simulated time (ns since the start), the true state (rad,
    rad/s), the state as the encoders measure it (the same values when they are perfect),
    the torque applied over the steps that led to it (N·m), and the command status after it.
    A named tuple; the loop makes one per sample with tuple's own constructor (:data:`_new_sample`)."""

    time_ns: int
    positions: tuple[float, float]
    velocities: tuple[float, float]
    measured_positions: tuple[float, float]
    measured_velocities: tuple[float, float]
    effort: tuple[float, float]
    status: str


#: ``Sample`` from a tuple of its seven fields, without the named tuple's ``__new__`` (Python code).
_new_sample = functools.partial(tuple.__new__, Sample)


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
    CANCELLED = "cancelled"  # SampleLoop.cancel_steps
    UNPAUSED = "unpaused"  # set_paused(False) before the end: simulated time runs on from there
    STOPPED = "stopped"  # SampleLoop.stop: reset and paused
    FAULT = "fault"  # the state diverged (on_fault was called); the last good state is kept
    LIMIT = "limit"  # the run limit (run_until) was reached


class StepRun:
    """A run of exactly ``steps`` physics steps while paused (:meth:`SampleLoop.start_steps`),
    carried out in chunks by the loop's ticks. ``done``: steps run so far; ``ended``: None
    while it runs, else a :class:`RunEnd` value. ``on_progress(run)`` is called after each
    chunk and once at the end, by the thread that drives the loop (its lock held)."""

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


class SampleLoop:
    """The sample loop of one arm.

    ``on_sample(sample)``: a new sample goes out; ``on_republish()``: the last one goes out
    again, unchanged; ``on_fault(message)``: a sample diverged and was not kept (the loop is
    halted until :meth:`reset`; without ``on_fault`` the
    :class:`~twor_sim.sim.simulation.StateDiverged` propagates). ``aligned``: real-time
    pacing on a wall-time grid shared with other loops (:class:`~twor_sim.sim.pacing.Pacer`).
    Raises :class:`~twor_sim.validation.InvalidValue` only through its arguments' own checks.
    """

    def __init__(self, config: SimConfig, timing: Timing, *,
                 on_sample: Callable[[Sample], None] | None = None,
                 on_republish: Callable[[], None] | None = None,
                 on_fault: Callable[[str], None] | None = None,
                 clock: Callable[[], int] = time.monotonic_ns, aligned: bool = False) -> None:
        self._timing = timing
        self._schedule = timing.schedule
        self._sim = Simulator(config, schedule=self._schedule)
        self._sensors = Sensors(config.sensors)
        self._clock = clock
        self._mode = timing.mode(clock(), aligned=aligned)
        self._on_sample = on_sample or (lambda sample: None)
        self._on_republish = on_republish or (lambda: None)
        self._on_fault = on_fault
        self._paused = False
        self._stopped = False
        self._run: StepRun | None = None
        self._limit_step: int | None = None
        self._stopping = False
        self.last_sample: Sample | None = None

    # ------------------------------------------------------------------ what it holds
    @property
    def sim(self) -> Simulator:
        return self._sim

    @property
    def sensors(self) -> Sensors:
        return self._sensors

    @property
    def mode(self):
        """The time mode (:class:`~twor_sim.sim.time_modes.FreeRunning` or ``Lockstep``)."""
        return self._mode

    @property
    def config(self) -> SimConfig:
        return self._sim.config

    @property
    def timing(self) -> Timing:
        return self._timing

    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def stopped(self) -> bool:
        """True from :meth:`stop` until simulated time moves again (the arm paused at its
        initial state, no step run since)."""
        return self._stopped

    @property
    def stepping(self) -> StepRun | None:
        """The :class:`StepRun` in flight, or None."""
        return self._run

    @property
    def halted(self) -> str | None:
        """Why simulated time stands still (:class:`~twor_sim.sim.time_modes.Halt`), or None:
        paused, or a fault until :meth:`reset` (``PAUSED``); the run limit reached (``LIMIT``)."""
        if self._paused or self._sim.fault is not None:
            return Halt.PAUSED
        if self._limit_step is not None and self._sim.steps >= self._limit_step:
            return Halt.LIMIT
        return None

    # ----------------------------------------------------------------------- driving
    def tick(self) -> Plan:
        """One wake-up: carry out the time mode's plan (republish, publish, run steps up to a
        sample boundary, publishing each boundary reached). Returns the plan: its ``wake_ns``
        is the wall time of the next wake-up (None: when woken), ``dropped`` and ``timed_out``
        what went wrong. While a :class:`StepRun` is in flight it runs the run's next chunk
        instead, and asks to be ticked again at once."""
        if self._stopping:
            return Plan()
        if self._run is not None:
            return self._run_chunk()
        plan = self._mode.plan(self._clock(), self._sim.steps, self.halted)
        if plan.republish:
            self._on_republish()
        if plan.publish:
            self.publish()
        if plan.steps:
            self._advance(plan.steps)
        return plan

    def command(self, effort) -> bool:
        """A torque command [τ1, τ2] (N·m) from the controller. Raises
        :class:`~twor_sim.sim.simulation.CommandRejected` (nothing changes) for a bad one.
        In lockstep an answer runs the next sample at once. Returns whether the driver must
        wake the loop (:meth:`tick`) now."""
        now = self._clock()
        mode = self._mode
        if not mode.takes_command(now):
            return False  # lockstep: not an answer (e.g. to a copy of the waiting sample)
        self._sim.set_command(effort)
        n = mode.answered(now, self._sim.steps, self.halted)
        if n:
            self._advance(n)
        return n == 0

    def step_sample(self) -> Sample:
        """Run to the next sample boundary, whatever the time mode, and return its sample
        (the Gymnasium environment's step). Raises ``StateDiverged`` without ``on_fault``."""
        self._advance(self._schedule.next_publish_step(self._sim.steps) - self._sim.steps)
        return self.last_sample

    def publish(self) -> Sample:
        """A sample of the current state goes out now (the initial one, or a re-engaged
        lockstep's): measured anew, handed to ``on_sample``, and returned."""
        sim, sensors = self._sim, self._sensors
        positions, velocities = sim.positions, sim.velocities
        measured = sensors.measure(positions, velocities) if sensors.active else (positions, velocities)
        sample = _new_sample((sim.time_ns, positions, velocities, *measured, sim.last_applied_effort,
                              sim.command_status))
        self.last_sample = sample
        self._on_sample(sample)
        self._mode.published(self._clock())
        return sample

    # ------------------------------------------------------------- exact steps, paused
    def step_exactly(self, n: int) -> int:
        """While paused: run exactly ``n`` physics steps (of 1/physics_rate) now, publishing
        each sample boundary reached, and stay paused, possibly between two boundaries.
        Returns the steps run: ``n``, fewer only at a fault, a stop request or the run
        limit. Raises ``ValueError`` for ``n`` not an int >= 0, :class:`NotSteppable` (nothing
        runs) when not paused, after a fault, or while a :class:`StepRun` is in flight."""
        n = self._steps_asked(n)
        if self._run is not None:
            raise NotSteppable(NotSteppable.BUSY, f"already stepping ({self._run.remaining} steps to go)")
        return self._step(n)

    def start_steps(self, n: int, on_progress: Callable[[StepRun], None] | None = None) -> StepRun:
        """While paused: start a :class:`StepRun` of exactly ``n`` steps, run in chunks (up
        to the next sample boundary, at most :data:`STOP_CHECK_STEPS`) by the next ticks,
        so its driver's lock is let go between them; the driver wakes the loop. ``n`` = 0
        ends at once (``on_progress`` called). Raises as :meth:`step_exactly`."""
        n = self._steps_asked(n)
        if self._run is not None:
            raise NotSteppable(NotSteppable.BUSY, f"already stepping ({self._run.remaining} steps to go)")
        run = StepRun(n, on_progress)
        self._run = run
        if n == 0:
            self._end_run(RunEnd.DONE)
        return run

    def cancel_steps(self) -> StepRun | None:
        """End the :class:`StepRun` in flight (``ended`` = cancelled) after the steps already
        run; the loop stays paused where it is. Returns it, or None if none was in flight."""
        run = self._run
        if run is not None:
            self._end_run(RunEnd.CANCELLED)
        return run

    def _steps_asked(self, n) -> int:
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"steps must be an int >= 0 (got {n!r})")
        if not self._paused:
            raise NotSteppable(NotSteppable.RUNNING, "not paused: exact steps run only while paused")
        if self._sim.fault is not None:
            raise NotSteppable(NotSteppable.FAULT, f"the state diverged, reset first: {self._sim.fault}")
        return n

    def _step(self, n: int) -> int:
        before = self._sim.steps
        self._advance(n)
        return self._sim.steps - before

    def _run_chunk(self) -> Plan:
        """One tick of the :class:`StepRun` in flight: a chunk, its progress, maybe its end."""
        run, sim = self._run, self._sim
        k = min(run.remaining, STOP_CHECK_STEPS, self._schedule.next_publish_step(sim.steps) - sim.steps)
        run.done += self._step(k)
        if self._stopping:
            return Plan()
        if run.remaining == 0:
            self._end_run(RunEnd.DONE)
        elif sim.fault is not None:
            self._end_run(RunEnd.FAULT)
        elif self._limit_step is not None and sim.steps >= self._limit_step:
            self._end_run(RunEnd.LIMIT)
        else:
            run.on_progress(run)
        return Plan(wake_ns=self._clock())  # look again at once: the next chunk, or the paused plan

    def _end_run(self, why: str) -> None:
        run, self._run = self._run, None
        run.ended = why
        run.on_progress(run)

    def _advance(self, n: int) -> None:
        """Run ``n`` steps (not past the run limit), publishing each sample boundary reached.
        A sample longer than :data:`STOP_CHECK_STEPS` runs in chunks, between which a stop
        request is seen; a fault in any chunk keeps nothing of the sample."""
        sim, schedule = self._sim, self._schedule
        if self._limit_step is not None:
            n = min(n, self._limit_step - sim.steps)
        if n > 0:
            self._stopped = False
        while n > 0:
            steps = sim.steps
            boundary = schedule.next_publish_step(steps)
            k = min(n, boundary - steps)
            n -= k
            chunked = k > STOP_CHECK_STEPS  # (else one step() call: all or nothing by itself)
            if chunked:
                sim.checkpoint()
            try:
                while k > 0:
                    if self._stopping:
                        return
                    chunk = min(k, STOP_CHECK_STEPS)
                    sim.step(chunk)
                    k -= chunk
            except StateDiverged as e:
                if self._on_fault is None:
                    raise
                self._on_fault(str(e))
                return
            finally:
                if chunked:
                    sim.drop_checkpoint()
            if sim.steps == boundary:
                self.publish()

    # ---------------------------------------------------------------------- changes
    def reset(self) -> None:
        """Back to the initial state (commands cleared, the sensors' noise restarted, a fault
        cleared); simulated time goes on, so stamps stay monotonic."""
        was, now = self.halted, self._clock()
        self._sim.reset()
        self._sensors.reset()
        self._mode.reset(now)
        if was is not None and self.halted is None:  # it was the fault: running again
            self._mode.resume(now, self._sim.steps)

    def set_paused(self, paused: bool) -> None:
        """Pause (simulated time stands still; free-running modes republish once a second)
        or run on; simulated time does not catch up on the pause. Running on ends a
        :class:`StepRun` in flight (unpaused) and :attr:`stopped`."""
        was = self.halted
        self._paused = bool(paused)
        if not self._paused:
            self._stopped = False
            if self._run is not None:
                self._end_run(RunEnd.UNPAUSED)
        if was is not None and self.halted is None:
            self._mode.resume(self._clock(), self._sim.steps)

    def stop(self) -> None:
        """Stop: end a :class:`StepRun` in flight (stopped), :meth:`reset` and pause, so the
        arm waits at its initial state (:attr:`stopped`) until it runs or is stepped again;
        simulated time is not reset (stamps stay monotonic)."""
        if self._run is not None:
            self._end_run(RunEnd.STOPPED)
        self.reset()
        self.set_paused(True)
        self._stopped = True

    def run_until(self, time_ns: int | None) -> int | None:
        """Run up to simulated time ``time_ns`` (rounded up to a sample boundary) and hold
        there, republishing nothing; None lifts the limit. Returns the simulated time (ns)
        of that boundary, or None."""
        sim, was = self._sim, self.halted
        if time_ns is None:
            self._limit_step = None
        else:
            self._limit_step = self._schedule.first_publish_step_at_or_after(sim.first_step_at(time_ns))
        if was is not None and self.halted is None:
            self._mode.resume(self._clock(), sim.steps)
        return None if self._limit_step is None else sim.steps_to_ns(self._limit_step)

    def reconfigure(self, config: SimConfig, timing: Timing) -> None:
        """New parameters (validated already): the arm's at once, new rates from the next
        wake-up. Raises ``ValueError`` (nothing changes) for a new ``physics_rate``."""
        self._sim.reconfigure(config)
        self._sensors.reconfigure(config.sensors)
        if timing != self._timing:
            self._timing, self._schedule = timing, timing.schedule
            self._sim.schedule = self._schedule
            self._mode.retime(timing)

    def ask_stop(self) -> None:
        """Stop: no more steps from now on (a sample in flight ends at its next chunk). From
        any thread."""
        self._stopping = True
