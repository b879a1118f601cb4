"""One arm's whole sample loop, ROS-free: what the ``simulator`` node, the fleet, the testing
kit and the Gymnasium environment all drive.

A :class:`SampleLoop` owns a :class:`~twor_sim.sim.simulation.Simulator`, its
:class:`~twor_sim.sim.sensors.Sensors`, the time mode (:mod:`twor_sim.sim.time_modes`), the
publish schedule and the exact steps while paused (:mod:`twor_sim.sim.exact_steps`). Its
driver calls :meth:`SampleLoop.tick` at each wake-up and :meth:`SampleLoop.command` for each
command; every sample that goes out is handed to ``on_sample`` as a :class:`Sample`. Not
thread-safe: the driver serialises calls (the node holds its lock around each). Wall time
comes from ``clock`` (integer ns, steady), so tests run without waiting.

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
from .exact_steps import ExactSteps, RunEnd
from .sensors import Sensors
from .simulation import STOP_CHECK_STEPS, Simulator, StateDiverged
from .time_modes import Halt, Plan, Timing

__all__ = ["Sample", "SampleLoop", "STOP_CHECK_STEPS"]


class Sample(NamedTuple):
    """One sample as it goes out: simulated time (ns since the start), the true state (rad,
    rad/s), the state as the encoders measure it (the same values when they are perfect),
    the torque applied over the steps that led to it (N·m), and the command status after it."""

    time_ns: int
    positions: tuple[float, float]
    velocities: tuple[float, float]
    measured_positions: tuple[float, float]
    measured_velocities: tuple[float, float]
    effort: tuple[float, float]
    status: str


#: ``Sample`` from a tuple of its seven fields, without the named tuple's ``__new__`` (Python code).
_new_sample = functools.partial(tuple.__new__, Sample)


class SampleLoop:
    """The sample loop of one arm.

    ``on_sample(sample)``: a new sample goes out; ``on_republish()``: the last one goes out
    again, unchanged; ``on_fault(message)``: a sample diverged and was not kept (the loop is
    halted until :meth:`reset`; without ``on_fault`` the
    :class:`~twor_sim.sim.simulation.StateDiverged` propagates). ``aligned``: real-time
    pacing on a wall-time grid shared with other loops (:class:`~twor_sim.sim.pacing.Pacer`).
    ``yield_ns``: a tick carries out plans that go on at once (as fast as possible) for up to
    this wall time, unless ``yield_to()`` (e.g. another thread waits for the driver's lock).
    Raises :class:`~twor_sim.validation.InvalidValue` only through its arguments' own checks.
    """

    def __init__(self, config: SimConfig, timing: Timing, *,
                 on_sample: Callable[[Sample], None] | None = None,
                 on_republish: Callable[[], None] | None = None,
                 on_fault: Callable[[str], None] | None = None,
                 clock: Callable[[], int] = time.monotonic_ns, aligned: bool = False,
                 yield_ns: int = 0, yield_to: Callable[[], bool] = lambda: False) -> None:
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
        self._limit_step: int | None = None
        self._stopping = False
        self._yield_ns, self._yield_to = yield_ns, yield_to
        self.last_sample: Sample | None = None
        self.exact = ExactSteps(self)  # exact steps while paused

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
    def schedule(self):
        """The publish schedule (:class:`~twor_sim.sim.pacing.PublishSchedule`)."""
        return self._schedule

    def clock(self) -> int:
        return self._clock()

    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def stopped(self) -> bool:
        """True from :meth:`stop` until simulated time moves again (the arm paused at its
        initial state, no step run since)."""
        return self._stopped

    @property
    def limit_reached(self) -> bool:
        return self._limit_step is not None and self._sim.steps >= self._limit_step

    @property
    def halted(self) -> str | None:
        """Why simulated time stands still (:class:`~twor_sim.sim.time_modes.Halt`), or None."""
        if self._paused:
            return Halt.PAUSED
        if self._sim.fault is not None:
            return Halt.FAULT
        limit = self._limit_step
        return Halt.LIMIT if limit is not None and self._sim.steps >= limit else None

    # ----------------------------------------------------------------------- driving
    def tick(self) -> Plan:
        """One wake-up: carry out the time mode's plan (republish, publish, run steps up to a
        sample boundary, publishing each boundary reached), or the next chunk of the exact
        steps in flight; again while the plan goes on at once, for up to ``yield_ns``.
        Returns the last plan: its ``wake_ns`` is the wall time of the next wake-up (None:
        when woken), ``dropped`` and ``timed_out`` what went wrong (the tick ends there, and
        where the command status changed: the driver sees each plan that changes something)."""
        sim = self._sim
        until, status = self._clock() + self._yield_ns, sim.command_status
        while True:
            if self._stopping:
                return Plan()
            if self.exact.in_flight is not None:
                plan = self.exact.tick()
            else:
                plan = self._mode.plan(self._clock(), sim.steps, self.halted)
                if plan.republish:
                    self._on_republish()
                if plan.publish:
                    self.publish()
                if plan.steps:
                    self.advance(plan.steps)
            wake = plan.wake_ns
            if (wake is None or plan.dropped or plan.timed_out or sim.command_status != status
                    or self._yield_to()):
                return plan
            now = self._clock()
            if wake > now or now >= until:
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
            self.advance(n)
        return n == 0

    def step_sample(self) -> Sample:
        """Run to the next sample boundary, whatever the time mode, and return its sample
        (the Gymnasium environment's step). Raises ``StateDiverged`` without ``on_fault``."""
        self.advance(self._schedule.next_publish_step(self._sim.steps) - self._sim.steps)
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

    def advance(self, n: int) -> int:
        """Run ``n`` steps (not past the run limit) with :meth:`Simulator.run
        <twor_sim.sim.simulation.Simulator.run>`: each sample boundary reached is published,
        a stop request ends it, a fault keeps nothing of the sample it happened in (and calls
        ``on_fault``). Returns the steps run."""
        sim = self._sim
        if self._limit_step is not None:
            n = min(n, self._limit_step - sim.steps)
        if n <= 0 or self._stopping:
            return 0
        self._stopped = False
        before = sim.steps
        try:
            sim.run(n, self.publish, self.stop_requested)
        except StateDiverged as e:
            if self._on_fault is None:
                raise
            self._on_fault(str(e))
        return sim.steps - before

    def stop_requested(self) -> bool:
        return self._stopping  # (ask_stop)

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
        :class:`~twor_sim.sim.exact_steps.StepRun` in flight (unpaused) and :attr:`stopped`."""
        was = self.halted
        self._paused = bool(paused)
        if not self._paused:
            self._stopped = False
            self.exact.end(RunEnd.UNPAUSED)
        if was is not None and self.halted is None:
            self._mode.resume(self._clock(), self._sim.steps)

    def stop(self) -> None:
        """Stop: end the exact steps in flight (stopped), :meth:`reset` and pause, so the
        arm waits at its initial state (:attr:`stopped`) until it runs or is stepped again;
        simulated time is not reset (stamps stay monotonic)."""
        self.exact.end(RunEnd.STOPPED)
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
