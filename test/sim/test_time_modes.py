"""The time modes of twor_sim.sim.pacing without ROS and without waiting: wall time is passed
in as integer nanoseconds, and a tiny driver plays the node's part (carry out a Plan:
republish, publish, run steps and publish each sample boundary reached).

Lockstep is checked against interface.md's contract: sample k is answered by the first
command taken after its publication, nothing past t_k runs before that answer, copies of
the waiting sample go out every 0.1 s until the first answer, answers to copies are not
taken for answers to the next sample, a missing answer times out into free running and
a returning controller engages lockstep again; pacing at real_time_factor > 0 is never
faster and never catches up.
"""

import pytest

from twor_sim.sim.time_modes import FreeRunning, Halt, Lockstep, Plan, Timing
from twor_sim.validation import InvalidValue

MS = 1_000_000
SECOND = 1000 * MS


class Driver:
    """The node's part: the mode's plans carried out on a step counter (10 steps a
    sample), recording what went out."""

    def __init__(self, **timing):
        self.timing = Timing(1000.0, **{"publish_rate": 100.0, **timing})
        self.now = 0
        self.step = 0
        self.sent = []  # (wall ns, "sample" | "copy", step)
        self.mode = self.timing.mode(self.now)
        self.mode_schedule = self.timing.schedule
        self.halt = None
        self.publish()  # the node publishes the initial sample itself

    def publish(self):
        self.sent.append((self.now, "sample", self.step))
        self.mode.published(self.now)

    def carry_out(self, plan: Plan) -> Plan:
        if plan.republish:
            self.sent.append((self.now, "copy", self.step))
        if plan.publish:
            self.publish()
        end = self.step + plan.steps
        while self.step < end:  # every sample boundary reached goes out
            self.step = self.mode_schedule.next_publish_step(self.step)
            assert self.step <= end, "a plan must end on a sample boundary"
            self.publish()
        return plan

    def look(self, at=None) -> Plan:
        if at is not None:
            assert at >= self.now
            self.now = at
        return self.carry_out(self.mode.plan(self.now, self.step, self.halt))

    def command(self, at) -> bool:
        """A valid command taken at wall time ``at``: True if it was taken (an answer)."""
        self.now = at
        if not self.mode.takes_command(at):
            return False
        n = self.mode.answered(at, self.step, self.halt)
        if n:
            self.carry_out(Plan(steps=n))
        return True

    def samples(self):
        return [s for _, kind, s in self.sent if kind == "sample"]


# -------------------------------------------------------------------------- Timing


def test_timing_refuses_with_the_parameter_named():
    with pytest.raises(InvalidValue, match="publish_rate"):
        Timing(1000.0, publish_rate=2000.0)
    with pytest.raises(InvalidValue, match="real_time_factor"):
        Timing(1000.0, real_time_factor=-1.0)
    with pytest.raises(InvalidValue, match="lockstep_timeout"):
        Timing(1000.0, lockstep_timeout=float("nan"))
    with pytest.raises(InvalidValue, match="lockstep"):
        Timing(1000.0, lockstep="yes")


def test_timing_selects_the_mode():
    assert isinstance(Timing(1000.0).mode(0), FreeRunning)
    assert isinstance(Timing(1000.0, lockstep=True).mode(0), Lockstep)


# ----------------------------------------------------------------------- FreeRunning


def test_fast_mode_runs_one_sample_per_look_and_looks_again_at_once():
    d = Driver(real_time_factor=0.0)
    for _ in range(5):
        p = d.look(at=d.now + 7)
        assert (p.steps, p.wake_ns) == (10, d.now)
    assert d.samples() == [0, 10, 20, 30, 40, 50]


def test_real_time_runs_due_samples_and_wakes_at_the_next_one():
    d = Driver(real_time_factor=1.0)
    p = d.look(at=0)  # anchors
    assert p.steps == 0 and p.wake_ns == 10 * MS
    p = d.look(at=35 * MS)  # three samples due: run them, wake at the fourth
    assert p.steps == 30 and p.wake_ns == 40 * MS
    assert d.samples() == [0, 10, 20, 30]


def test_paused_free_running_republishes_once_per_wall_second_and_does_not_catch_up():
    d = Driver(real_time_factor=1.0)
    d.look(at=0)
    d.halt = Halt.PAUSED
    p = d.look(at=5 * MS)
    assert p == Plan(wake_ns=5 * MS + SECOND)
    assert d.look(at=5 * MS + SECOND - 1).republish is False
    p = d.look(at=5 * MS + SECOND)
    assert p.republish and p.steps == 0 and p.wake_ns == 5 * MS + 2 * SECOND
    d.halt = None
    d.mode.resume(3 * SECOND, d.step)
    p = d.look(at=3 * SECOND)
    assert p.steps == 0 and p.dropped == 0  # no burst through the paused time


def test_a_run_limit_halts_without_republishing():
    d = Driver(real_time_factor=0.0)
    d.halt = Halt.LIMIT
    assert d.look(at=10 * SECOND) == Plan()


# -------------------------------------------------------------------------- Lockstep


def started(**timing) -> Driver:
    """A lockstep driver past the start: first answer at 5 ms, grace over, sample 1 out."""
    d = Driver(lockstep=True, **{"real_time_factor": 0.0, **timing})
    assert d.command(at=5 * MS)  # the first answer (to sample 0)
    p = d.look(at=5 * MS + Lockstep.GRACE_NS)
    assert p.steps == 10
    assert d.samples() == [0, 10]
    return d


def test_start_republishes_the_waiting_sample_every_100_ms_until_answered():
    d = Driver(lockstep=True, real_time_factor=0.0, lockstep_timeout=0.0)
    p = d.look(at=1 * MS)
    assert p.steps == 0 and not p.republish and p.wake_ns == 100 * MS
    for k in range(1, 6):
        p = d.look(at=k * 100 * MS)
        assert p.republish and p.steps == 0 and p.wake_ns == (k + 1) * 100 * MS
    assert d.samples() == [0]  # time stands still
    assert [s for _, kind, s in d.sent if kind == "copy"] == [0] * 5


def test_answers_to_copies_during_the_grace_are_discarded():
    d = Driver(lockstep=True, real_time_factor=0.0)
    assert d.command(at=150 * MS)  # the first answer
    assert d.mode.state == "grace"
    assert not d.command(at=151 * MS)  # an answer to a copy: no answer
    p = d.look(at=200 * MS)
    assert p.steps == 0 and p.wake_ns == 250 * MS
    assert not d.command(at=249 * MS)
    p = d.look(at=250 * MS)
    assert p.steps == 10 and d.samples() == [0, 10]  # sample 0's answer runs [t0, t1)
    assert d.mode.state == "wait"


def test_every_sample_waits_for_its_answer_and_the_answer_runs_it_at_once():
    d = started()
    for k in range(2, 50):
        p = d.look(at=d.now + 3 * MS)  # no answer yet: nothing runs, whatever the time
        assert p.steps == 0
        assert d.command(at=d.now + 1)
        assert d.samples()[-1] == 10 * k  # sample k-1's answer ran it: sample k is out
    assert d.samples() == sorted(set(d.samples()))


def test_a_second_command_for_the_same_sample_is_no_answer_when_paced():
    d = started(real_time_factor=1.0)
    # Sample 1 went out at 105 ms: its answer comes at once, but at x1 it runs at 115 ms.
    assert d.command(at=106 * MS)
    assert d.samples()[-1] == 10
    assert not d.command(at=107 * MS)  # answered already: a second command is no answer
    p = d.look(at=110 * MS)
    assert p.steps == 0 and p.wake_ns == 115 * MS
    p = d.look(at=115 * MS)
    assert p.steps == 10 and d.samples()[-1] == 20


def test_paced_lockstep_is_never_faster_and_never_catches_up():
    d = started(real_time_factor=2.0)  # a sample of 10 ms simulated = 5 ms wall
    t_pub = d.sent[-1][0]
    assert d.command(at=t_pub + 40 * MS)  # a slow controller: 40 ms for one answer
    assert d.samples()[-1] == 20  # due long ago: runs at once
    t2 = d.sent[-1][0]
    assert d.command(at=t2 + 1 * MS)  # a fast answer: waits for the pace
    assert d.samples()[-1] == 20
    assert d.look(at=t2 + 5 * MS).steps == 10  # one sample, not a burst to catch up


def test_no_answer_times_out_into_free_running_and_a_command_engages_again():
    d = started(lockstep_timeout=1.0)
    t_pub = d.sent[-1][0]
    p = d.look(at=t_pub + 999 * MS)
    assert p.steps == 0 and not p.timed_out and p.wake_ns == t_pub + SECOND
    p = d.look(at=t_pub + SECOND)
    assert p.timed_out and p.steps == 10 and d.mode.timeouts == 1  # going on without waiting
    for _ in range(5):
        assert d.look(at=d.now).steps == 10
    assert d.mode.state == "free"
    n = len(d.samples())
    assert d.command(at=d.now + 1)  # a controller is back: taken, and lockstep engages again
    assert d.mode.state == "sync"
    p = d.look(at=d.now)
    assert p.republish and p.steps == 0 and len(d.samples()) == n
    assert d.command(at=d.now + 1) and d.mode.state == "grace"


def test_start_times_out_without_a_controller():
    d = Driver(lockstep=True, real_time_factor=0.0, lockstep_timeout=0.5)
    p = d.look(at=499 * MS)
    assert p.steps == 0 and p.wake_ns == 500 * MS
    p = d.look(at=500 * MS)
    assert p.timed_out and p.steps == 10


def test_reset_lets_the_old_answer_pass_then_publishes_the_reset_state_and_syncs():
    d = started()
    d.mode.reset(d.now)  # the node has reset the Simulator
    assert not d.command(at=d.now + 1 * MS)  # an answer to the sample before the reset: no answer
    p = d.look(at=d.now + Lockstep.GRACE_NS)
    assert p.publish and p.steps == 0
    assert d.mode.state == "sync"
    assert d.samples()[-1] == d.samples()[-2]  # the reset state, at the same time
    assert d.command(at=d.now + 2 * MS) and d.mode.state == "grace"


def test_halted_lockstep_republishes_nothing_and_does_not_time_out():
    d = started(lockstep_timeout=0.2)
    d.halt = Halt.PAUSED
    assert d.look(at=d.now + 10 * SECOND) == Plan()
    assert d.command(at=d.now + 1)  # the answer is taken while halted, run after resuming
    assert d.samples()[-1] == 10
    d.halt = None
    d.mode.resume(d.now, d.step)
    assert d.look(at=d.now).steps == 10
    assert d.mode.timeouts == 0


def test_retime_keeps_the_waiting_state():
    d = started()
    d.timing = Timing(1000.0, publish_rate=50.0, real_time_factor=0.0, lockstep=True)
    d.mode.retime(d.timing)
    d.mode_schedule = d.timing.schedule
    assert d.mode.state == "wait"
    assert d.command(at=d.now + 1)
    assert d.step == 20 and d.samples()[-1] == 20  # to the next boundary of 20 steps a sample
    assert d.command(at=d.now + 1)
    assert d.samples()[-1] == 40
