"""One arm's whole sample loop, ROS-free: what the ``simulator`` node, the fleet, the testing
kit and the Gymnasium environment all drive.

A :class:`SampleLoop` owns a :class:`~twor_sim.sim.simulation.Simulator`, its
:class:`~twor_sim.sim.sensors.Sensors`, the time mode (:mod:`twor_sim.sim.time_modes`) and
the publish schedule. Its driver calls :meth:`SampleLoop.tick` at each wake-up and
:meth:`SampleLoop.command` for each command; the loop steps, cuts at sample boundaries,
checks for a stop request, keeps a faulting sample out, halts (pause, fault, run limit) and
hands every sample that goes out to ``on_sample`` as a :class:`Sample`. Not thread-safe:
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

__all__ = ["Sample", "SampleLoop", "STOP_CHECK_STEPS"]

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
        what went wrong."""
        if self._stopping:
            return Plan()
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

    def _advance(self, n: int) -> None:
        """Run ``n`` steps (not past the run limit), publishing each sample boundary reached.
        A sample longer than :data:`STOP_CHECK_STEPS` runs in chunks, between which a stop
        request is seen; a fault in any chunk keeps nothing of the sample."""
        sim, schedule = self._sim, self._schedule
        if self._limit_step is not None:
            n = min(n, self._limit_step - sim.steps)
        while n > 0:
            steps = sim.steps
            boundary = schedule.next_publish_step(steps)
            k = min(n, boundary - steps)
            n -= k
            chunked = k > STOP_CHECK_STEPS  # (else one step() call: all or nothing by itself)
            if chunked:
                sim.mark()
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
                    sim.unmark()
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
        or run on; simulated time does not catch up on the pause."""
        was = self.halted
        self._paused = bool(paused)
        if was is not None and self.halted is None:
            self._mode.resume(self._clock(), self._sim.steps)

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
