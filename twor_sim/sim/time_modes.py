"""The simulator's time modes: *when* it steps, publishes and takes commands.

ROS-free and clock-free, like :mod:`twor_sim.sim.pacing`: callers pass the steady wall time
in nanoseconds. :class:`Timing` holds the validated time parameters and makes the mode they
select, :class:`FreeRunning` or :class:`Lockstep`; its ``plan`` (a :class:`Plan`) says what
to do at a wake-up, ``takes_command`` and ``answered`` whether a command is an answer.

Every plan ends on a sample boundary, so commands, services and parameter changes act at boundaries; only
exact steps while paused (:mod:`twor_sim.sim.exact_steps`) may leave the count between two: stepping on
from there, every mode runs to the next boundary (real time: when it is due, counted from the resume).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from ..stamps import NS_PER_SEC
from ..validation import InvalidValue, real_number
from .pacing import MAX_CATCH_UP, Pacer, PublishSchedule

__all__ = ["Halt", "Plan", "Timing", "FreeRunning", "Lockstep", "LockstepState", "MIN_PUBLISH_RATE"]

#: Lowest publish_rate (Hz): a sample is run with the simulator's lock held, so it must not be long.
MIN_PUBLISH_RATE = 1.0


class Halt:
    """Why the simulator is not to step (the ``halt`` argument of ``plan`` and ``answered``)."""

    PAUSED = "paused"  # ~/set_paused: free-running modes republish the last sample once a second
    FAULT = "fault"  # the state diverged, until reset: republished as when paused
    LIMIT = "limit"  # a run limit was reached (SimulatorNode.run_until): nothing is republished


class LockstepState:
    """The states of :class:`Lockstep` (its ``state``; :class:`FreeRunning`'s is ``RUNNING``)."""

    SYNC = "sync"  # start, reset, re-engaging: the waiting sample republished until the first answer
    GRACE = "grace"  # answers to the copies discarded for Lockstep.GRACE_NS
    WAIT = "wait"  # sample published, waiting for its answer
    GO = "go"  # answered: run the next sample (when pacing allows)
    FREE = "free"  # no answer within lockstep_timeout: free running until a command comes
    RUNNING = "running"  # not lockstep


@dataclass(slots=True)
class Plan:
    """What the simulator does at one wake-up: republish the last sample (same stamp) and/or
    publish a new one of the current state, run ``steps`` steps (ending on a sample boundary,
    each boundary reached published), then wake up again at wall time ``wake_ns`` (None: only
    when woken; at or before now: at once). A value, made anew for each wake-up."""

    steps: int = 0
    wake_ns: int | None = None
    republish: bool = False
    publish: bool = False
    dropped: int = 0  # steps of simulated time dropped: fell behind real time
    timed_out: bool = False  # lockstep: no answer within lockstep_timeout; going on without


@dataclass(frozen=True)
class Timing:
    """The simulator's time parameters, validated (the ``ValueError`` names the parameter).

    >>> Timing(1000.0, publish_rate=100.0).mode(0)
    FreeRunning(real_time_factor=1.0)
    >>> Timing(1000.0, real_time_factor=0.0, lockstep=True).mode(0).state
    'sync'
    """

    physics_rate: float
    publish_rate: float = 100.0
    real_time_factor: float = 1.0
    lockstep: bool = False
    lockstep_timeout: float = 1.0

    def __post_init__(self) -> None:
        rate = real_number("publish_rate", self.publish_rate)
        if not MIN_PUBLISH_RATE <= rate <= self.physics_rate:
            raise InvalidValue("publish_rate", f"must be >= {MIN_PUBLISH_RATE:g} and <= physics_rate "
                                               f"({self.physics_rate:g}) (got {rate:g})")
        object.__setattr__(self, "publish_rate", rate)
        object.__setattr__(self, "real_time_factor", real_number(
            "real_time_factor", self.real_time_factor, minimum=0.0, hint="0 runs as fast as possible"))
        object.__setattr__(self, "lockstep_timeout", real_number(
            "lockstep_timeout", self.lockstep_timeout, minimum=0.0, hint="0 waits for ever"))
        if not isinstance(self.lockstep, bool):
            raise InvalidValue("lockstep", f"must be true or false (got {self.lockstep!r})")

    @property
    def schedule(self) -> PublishSchedule:
        return PublishSchedule(self.physics_rate, self.publish_rate)

    def mode(self, now_ns: int, aligned: bool = False) -> FreeRunning | Lockstep:
        """A new time mode for these settings, starting at wall time ``now_ns``;
        ``aligned``: real-time pacing anchored on the sample grid (:class:`Pacer`)."""
        return Lockstep(self, now_ns, aligned) if self.lockstep else FreeRunning(self, aligned)


class FreeRunning:
    """Real time (``real_time_factor`` > 0, paced by a :class:`Pacer`) or as fast as
    possible (0: one sample per wake-up, and wake up again at once). Takes every command.
    While paused, republishes the last sample once per wall second."""

    state = LockstepState.RUNNING
    timeouts = 0

    def __init__(self, timing: Timing, aligned: bool = False) -> None:
        self._republish_at: int | None = None
        self._aligned = aligned
        self.retime(timing)

    def __repr__(self) -> str:
        return f"FreeRunning(real_time_factor={self._rtf!r})"

    def retime(self, timing: Timing) -> None:
        """New rates (a parameter change); pacing is re-anchored at the next wake-up."""
        self._schedule = timing.schedule
        self._rtf = timing.real_time_factor
        self._pacer = None
        if self._rtf > 0.0:
            # The cap must leave room for whole samples, however slow the publishing.
            two_samples = float(2 * self._schedule.steps_per_sample) / timing.physics_rate
            grid = self._schedule.steps_per_sample if self._aligned else None
            self._pacer = Pacer(timing.physics_rate, self._rtf, max(MAX_CATCH_UP, two_samples), grid)

    def plan(self, now_ns: int, step: int, halt: str | None = None) -> Plan:
        if halt is not None:
            if halt == Halt.LIMIT:
                return Plan()
            if self._republish_at is None:
                self._republish_at = now_ns + NS_PER_SEC
            elif now_ns >= self._republish_at:
                self._republish_at = now_ns + NS_PER_SEC
                return Plan(wake_ns=self._republish_at, republish=True)
            return Plan(wake_ns=self._republish_at)
        self._republish_at = None
        schedule = self._schedule
        if self._pacer is None:  # as fast as possible: one sample, then wake up again at once
            return Plan(schedule.next_publish_step(step) - step, now_ns)  # (steps, wake_ns)
        n, dropped = self._pacer.due(now_ns, step)
        # Stop at the last sample boundary that is due (the rest runs next time); none yet
        # after a resume between two boundaries: nothing runs before the next one is due.
        target = max(schedule.last_publish_step(step + n), step)
        return Plan(steps=target - step, dropped=dropped,
                    wake_ns=self._pacer.wall_ns_of_step(schedule.next_publish_step(target)))

    def resume(self, now_ns: int, step: int) -> None:
        """Stepping may go on again (after a pause or a run limit): simulated time does not
        catch up on the time spent halted. Between two sample boundaries (after exact
        steps) with ``aligned``, the last boundary is anchored on the shared wall-time grid,
        so that the next ones fall on it as the other arms' do."""
        if self._pacer is not None:
            at = self._schedule.last_publish_step(step)
            if self._aligned and at < step:
                self._pacer.anchor(now_ns - self._pacer.wall_ns_of_steps(step - at), at)
            else:
                self._pacer.anchor(now_ns, step)
        self._republish_at = None

    def takes_command(self, now_ns: int) -> bool:
        return True

    def answered(self, now_ns: int, step: int, halt: str | None = None) -> int | None:
        """A command was taken: the steps to run at once, 0 for none but wake up again (the
        physics thread is woken), None for nothing to do (commands act at the next sample
        boundary the physics thread reaches)."""
        return None

    def published(self, now_ns: int) -> None:
        """A new sample was published at ``now_ns``."""

    def reset(self, now_ns: int) -> None:
        """The state was reset (it goes out with the next sample)."""


_S = LockstepState


class Lockstep:
    """Wait for the controller's answer to every sample (docs/interface.md, "Lockstep"),
    through the states of :class:`LockstepState`: ``sync`` republishes the waiting sample
    every :attr:`REPUBLISH_NS`, ``grace`` lasts :attr:`GRACE_NS`, ``go`` runs the sample at
    once or when pacing allows with ``real_time_factor`` > 0 (never faster, no catch-up),
    ``free`` runs as :class:`FreeRunning` until a command comes, then ``sync`` again."""

    REPUBLISH_NS = 100_000_000
    GRACE_NS = 100_000_000

    def __init__(self, timing: Timing, now_ns: int, aligned: bool = False) -> None:
        self._free = FreeRunning(timing, aligned)
        self.timeouts = 0
        self._due_ns = now_ns
        self.retime(timing)
        self._sync(now_ns)

    def __repr__(self) -> str:
        return f"Lockstep(state={self.state!r}, real_time_factor={self._rtf!r})"

    def retime(self, timing: Timing) -> None:
        self._schedule = timing.schedule
        self._rtf = timing.real_time_factor
        self._timeout_ns = round(timing.lockstep_timeout * NS_PER_SEC)
        self._period_ns = 0  # wall time of a sample at real_time_factor (0: as fast as possible)
        if self._rtf > 0.0:
            period = self._schedule.steps_per_sample / Fraction(timing.physics_rate) / Fraction(self._rtf)
            self._period_ns = math.ceil(period * NS_PER_SEC)
        self._free.retime(timing)

    @property
    def waiting_since_ns(self) -> int:
        """Wall time since which the current sample waits for its answer."""
        return self._since

    def _sync(self, now_ns: int) -> None:
        self.state = _S.SYNC
        self._since = now_ns
        self._published_ns = now_ns - self.REPUBLISH_NS  # the next wake-up republishes at once

    def _deadline(self) -> int | None:
        return self._since + self._timeout_ns if self._timeout_ns else None

    def _steps_if_due(self, now_ns: int, step: int) -> int:
        if self._period_ns and now_ns < self._due_ns:
            return 0
        return self._schedule.next_publish_step(step) - step

    def _time_out(self, now_ns: int, step: int) -> Plan:
        self.timeouts += 1
        self.state = _S.FREE
        self._free.resume(now_ns, step)
        p = self._free.plan(now_ns, step)
        return Plan(steps=p.steps, wake_ns=p.wake_ns, dropped=p.dropped, timed_out=True)

    def plan(self, now_ns: int, step: int, halt: str | None = None) -> Plan:
        if halt is not None:
            return Plan()  # nothing republished while halted in lockstep
        deadline = self._deadline()
        if self.state == _S.SYNC:
            if deadline is not None and now_ns >= deadline:
                return self._time_out(now_ns, step)
            republish = now_ns >= self._published_ns + self.REPUBLISH_NS
            if republish:
                self._published_ns = now_ns
            wake = self._published_ns + self.REPUBLISH_NS
            return Plan(wake_ns=wake if deadline is None else min(wake, deadline), republish=republish)
        if self.state == _S.GRACE:
            if now_ns < self._grace_end:
                return Plan(wake_ns=self._grace_end)
            if self._publish_after_grace:  # after a reset: its state is the sample to answer
                self._sync(now_ns)
                self._published_ns = now_ns
                return Plan(publish=True, wake_ns=now_ns + self.REPUBLISH_NS)
            self.state = _S.GO
        if self.state == _S.GO:
            n = self._steps_if_due(now_ns, step)
            return Plan(steps=n, wake_ns=now_ns) if n else Plan(wake_ns=self._due_ns)
        if self.state == _S.WAIT:
            if deadline is not None and now_ns >= deadline:
                return self._time_out(now_ns, step)
            return Plan(wake_ns=deadline)
        return self._free.plan(now_ns, step)  # free

    def resume(self, now_ns: int, step: int) -> None:
        if self.state in (_S.SYNC, _S.WAIT):
            self._since = now_ns  # the wait for the answer starts again
            if self.state == _S.SYNC:
                self._published_ns = now_ns - self.REPUBLISH_NS
        elif self.state == _S.FREE:
            self._free.resume(now_ns, step)

    def takes_command(self, now_ns: int) -> bool:
        return self.state in (_S.SYNC, _S.WAIT, _S.FREE)

    def answered(self, now_ns: int, step: int, halt: str | None = None) -> int:
        if self.state == _S.SYNC:  # the first answer: let answers to the copies pass by
            self.state, self._grace_end, self._publish_after_grace = _S.GRACE, now_ns + self.GRACE_NS, False
        elif self.state == _S.WAIT:
            self.state = _S.GO
            if halt is None:
                return self._steps_if_due(now_ns, step)
        elif self.state == _S.FREE:  # a controller is back: engage again, as at the start
            self._sync(now_ns)
        return 0

    def published(self, now_ns: int) -> None:
        if self.state == _S.FREE:
            return
        if self.state == _S.GO:
            self.state = _S.WAIT
        self._since = self._published_ns = now_ns
        self._due_ns = now_ns + self._period_ns

    def reset(self, now_ns: int) -> None:
        # Let an answer to the sample before the reset pass by, then publish the reset state.
        self.state, self._grace_end, self._publish_after_grace = _S.GRACE, now_ns + self.GRACE_NS, True
