"""twor_sim.sim.pacing without ROS and without waiting: wall time is passed in as integers.

PublishSchedule is checked against its definition (sample k goes out after physics step
ceil(k · physics_rate / publish_rate)), computed here by brute force with Fractions; the
Pacer against its (anchor-based, integer) definition, on stalls and over a simulated
10-hour run of jittery wake-ups.
"""

import math
import random
from fractions import Fraction

import pytest

from twor_sim.sim.pacing import Pacer, PublishSchedule

SECOND = 1_000_000_000


def publish_steps(physics_rate, publish_rate, n_samples):
    """Reference: the steps that end with a sample, ceil(k · ratio) for k = 0..n (sample 0
    is the initial state, at step 0)."""
    ratio = Fraction(physics_rate) / Fraction(publish_rate)
    return [math.ceil(k * ratio) for k in range(0, n_samples + 1)]


# --------------------------------------------------------------------- PublishSchedule


@pytest.mark.parametrize("physics_rate, publish_rate", [
    (1000.0, 100.0), (1000.0, 300.0), (1000.0, 1000.0), (1000.0, 7.0), (250.0, 100.0),
    (1000.0, 0.5), (333.0, 100.0), (1000.0, 999.0),
])
def test_schedule_matches_ceil_definition(physics_rate, publish_rate):
    sched = PublishSchedule(physics_rate, publish_rate)
    ref = publish_steps(physics_rate, publish_rate, 400)
    ref_set = set(ref)
    last = ref[-1]
    nxt = iter(ref[1:])
    upcoming = next(nxt)
    previous = 0
    for step in range(0, last):
        while upcoming <= step:
            previous, upcoming = upcoming, next(nxt)
        assert sched.next_publish_step(step) == upcoming, step
        assert sched.last_publish_step(step) == previous, step
        assert sched.is_publish_step(step) == (step in ref_set), step


def test_non_integer_ratio_1000_over_300():
    sched = PublishSchedule(1000.0, 300.0)
    # ratio 10/3: samples after steps 4, 7, 10, 14, 17, 20, 24, ...
    steps, s = [], 0
    for _ in range(7):
        s = sched.next_publish_step(s)
        steps.append(s)
    assert steps == [4, 7, 10, 14, 17, 20, 24]
    # Exactly publish_rate samples in every simulated second, however far in.
    for second in (0, 1, 2, 9, 35_999):
        window = range(second * 1000 + 1, (second + 1) * 1000 + 1)
        assert sum(sched.is_publish_step(step) for step in window) == 300
    # Sample k's simulated time lies in [k / publish_rate, k / publish_rate + dt).
    for k in range(1, 2000):
        step = math.ceil(Fraction(10, 3) * k)
        assert sched.is_publish_step(step)
        assert Fraction(k, 300) <= Fraction(step, 1000) < Fraction(k, 300) + Fraction(1, 1000)


def test_gaps_are_floor_or_ceil_of_the_ratio():
    sched = PublishSchedule(1000.0, 300.0)
    s, gaps = 0, set()
    for _ in range(3000):
        n = sched.next_publish_step(s)
        gaps.add(n - s)
        s = n
    assert gaps == {3, 4}


def test_every_step_publishes_when_rates_are_equal():
    sched = PublishSchedule(500.0, 500.0)
    assert all(sched.is_publish_step(s) for s in range(1, 1000))
    assert all(sched.next_publish_step(s) == s + 1 for s in range(0, 1000))


def test_far_future_steps_are_exact():
    """Integer arithmetic: no float error after 10 hours of steps at 1 kHz."""
    sched = PublishSchedule(1000.0, 300.0)
    k = 300 * 36_000  # 10 h of samples
    step = math.ceil(Fraction(10, 3) * k)
    assert step == 36_000_000
    assert sched.is_publish_step(step)
    assert sched.next_publish_step(step - 1) == step
    assert sched.next_publish_step(step) == step + 4  # ceil(10/3 · (k+1)) - ceil(10/3 · k)


@pytest.mark.parametrize("publish_rate", [0.0, -1.0, 1000.5, 2000.0])
def test_schedule_refuses_bad_rates(publish_rate):
    with pytest.raises(ValueError, match="publish_rate"):
        PublishSchedule(1000.0, publish_rate)


# ---------------------------------------------------------------------------- Pacer


def test_due_steps_follow_wall_time():
    p = Pacer(1000.0, 1.0, max_lag=0.25)
    t0 = 123_456_789_000
    p.anchor(t0, 0)
    assert p.due(t0, 0) == (0, 0)
    assert p.due(t0 + 999_999, 0) == (0, 0)  # step 1 is due at exactly 1 ms
    assert p.due(t0 + 1_000_000, 0) == (1, 0)
    assert p.due(t0 + 5_500_000, 0) == (5, 0)
    assert p.due(t0 + 5_500_000, 5) == (0, 0)
    assert p.due(t0 + 5_500_000, 9) == (0, 0)  # ahead (woke early): nothing, never negative
    assert p.target_step(t0 + 10 * SECOND) == 10_000


@pytest.mark.parametrize("rtf, wall_ms, steps", [(2.0, 10, 20), (0.5, 10, 5), (10.0, 3, 30), (0.1, 100, 10)])
def test_real_time_factor_scales_due_steps(rtf, wall_ms, steps):
    p = Pacer(1000.0, rtf)
    p.anchor(0, 0)
    assert p.due(wall_ms * 1_000_000, 0) == (steps, 0)


def test_first_due_anchors_itself():
    p = Pacer(1000.0, 1.0)
    assert p.due(42 * SECOND, 17) == (0, 0)
    assert p.target_step(42 * SECOND) == 17
    assert p.due(42 * SECOND + 3_000_000, 17) == (3, 0)


def test_stall_is_capped_and_the_rest_dropped():
    p = Pacer(1000.0, 1.0, max_lag=0.25)
    p.anchor(0, 0)
    assert p.due(10_000_000, 0) == (10, 0)
    # A 10 s stall: run at most 250 steps (0.25 s simulated), drop the remaining 9740.
    n, dropped = p.due(10 * SECOND, 10)
    assert (n, dropped) == (250, 10 * 1000 - 10 - 250)
    # After running them we are exactly on time again: nothing more is due, no burst.
    assert p.due(10 * SECOND, 10 + n) == (0, 0)
    assert p.due(10 * SECOND + 1_000_000, 10 + n) == (1, 0)
    assert p.wall_ns_of_step(10 + n + 1) == 10 * SECOND + 1_000_000
    # And pacing goes on from there at the right speed, without drift.
    assert p.due(20 * SECOND, 10 + n) == (250, 10 * 1000 - 250)


def test_lag_just_under_the_cap_is_run_in_full():
    p = Pacer(1000.0, 1.0, max_lag=0.25)
    p.anchor(0, 0)
    assert p.due(250 * 1_000_000, 0) == (250, 0)
    assert p.due(501 * 1_000_000, 250) == (250, 1)


def test_reanchor_after_a_pause():
    p = Pacer(1000.0, 1.0)
    p.anchor(0, 0)
    assert p.due(100_000_000, 0) == (100, 0)
    # Paused for 5 s at step 100, resumed: re-anchoring means nothing is due or dropped.
    p.anchor(5 * SECOND, 100)
    assert p.due(5 * SECOND, 100) == (0, 0)
    assert p.due(5 * SECOND + 7_000_000, 100) == (7, 0)
    assert p.wall_ns_of_step(100) == 5 * SECOND


@pytest.mark.parametrize("physics_rate, rtf", [(1000.0, 1.0), (300.0, 1.0), (1000.0, 1.7), (1000.0, 0.1),
                                                (333.0, 3.3), (1e6, 1.0), (50.0, 0.01)])
def test_wall_ns_of_step_is_the_inverse_of_target_step(physics_rate, rtf):
    """wall_ns_of_step(s) is the first nanosecond at which step s is due."""
    rng = random.Random(7)
    p = Pacer(physics_rate, rtf)
    anchor_ns, anchor_step = rng.randrange(10**15), rng.randrange(10**6)
    p.anchor(anchor_ns, anchor_step)
    for _ in range(2000):
        s = anchor_step + rng.randrange(0, 10**8)
        w = p.wall_ns_of_step(s)
        assert p.target_step(w) == s
        assert p.target_step(w - 1) == s - 1
    # And the other way round: each wall time maps back into its step's interval.
    for _ in range(2000):
        now = anchor_ns + rng.randrange(0, 10**13)
        s = p.target_step(now)
        assert p.wall_ns_of_step(s) <= now < p.wall_ns_of_step(s + 1)


def test_wall_ns_of_step_after_a_drop():
    p = Pacer(1000.0, 1.0, max_lag=0.25)
    p.anchor(0, 0)
    n, dropped = p.due(3 * SECOND, 0)
    assert n == 250 and dropped == 2750
    for s in (251, 300, 10_000):
        w = p.wall_ns_of_step(s)
        assert p.target_step(w) == s and p.target_step(w - 1) == s - 1
    assert p.wall_ns_of_step(251) == 3 * SECOND + 1_000_000


def test_refuses_non_positive_rtf():
    for rtf in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="real_time_factor"):
            Pacer(1000.0, rtf)


@pytest.mark.parametrize("physics_rate, rtf, publish_rate", [(1000.0, 1.0, 100.0), (300.0, 1.7, 70.0)])
def test_no_drift_over_ten_hours(physics_rate, rtf, publish_rate):
    """A physics loop driven the way the node drives it (wake at the wall time of the next
    sample, late by a random 0..30 ms, and one wake in 20 stalled: late by up to just under
    the cap, ``max_lag`` of simulated time behind) over 10 hours of wall timestamps (a fake
    clock): simulated time stays exactly floor(rtf · wall · rate) steps, with nothing dropped
    and nothing gained."""
    rng = random.Random(1)
    sched = PublishSchedule(physics_rate, publish_rate)
    p = Pacer(physics_rate, rtf, max_lag=0.25)
    cap = math.ceil(0.25 * physics_rate)  # steps behind beyond which the pacer drops
    t0 = 987_654_321_000
    now, step, total_dropped = t0, 0, 0
    p.anchor(now, step)
    end = t0 + 10 * 3600 * SECOND
    stalls, behind = 0, []  # steps due at each stalled wake
    stalled = False
    # Big strides through the 10 hours (a wake every ~0.1 s of wall time) keep it fast.
    while True:
        n, dropped = p.due(now, step)
        if stalled:
            behind.append(n)
        step += n
        total_dropped += dropped
        assert step == p.target_step(now)
        if now >= end:
            break
        # Next wake-up: a sample a little while ahead, plus scheduling jitter; or a stall,
        # waking at any moment before more than `cap` steps are due (one time in four at the
        # last such nanosecond: exactly `cap` due, the most that is never dropped).
        target = sched.next_publish_step(step + int(0.1 * physics_rate * rtf))
        on_time = max(now, p.wall_ns_of_step(target))
        stalled = rng.random() < 0.05
        if stalled:
            limit = p.wall_ns_of_step(step + cap + 1)  # from here on, more than `cap` are due
            now = limit - 1 if rng.random() < 0.25 else rng.randrange(on_time, limit)
            stalls += 1
        else:
            now = on_time + rng.randrange(0, 30_000_000)
    # The stalls happened, and reached the cap: the loop was up to `cap` steps behind.
    assert stalls > 1000 and max(behind) == cap, (stalls, max(behind), cap)
    assert sum(b > 0.2 * physics_rate for b in behind) > 100  # twice the stride behind, often
    assert total_dropped == 0
    exact = Fraction(now - t0, SECOND) * Fraction(physics_rate) * Fraction(rtf)
    assert step == math.floor(exact)
    # Simulated time is rtf · wall time to within one step, after 10 hours.
    sim_s = Fraction(step) / Fraction(physics_rate)
    wall_s = Fraction(now - t0, SECOND)
    assert abs(sim_s - Fraction(rtf) * wall_s) < Fraction(1) / Fraction(physics_rate)



# ---------------------------------------------------------------- the fleet's one grid


@pytest.mark.parametrize("physics_rate, publish_rate, rtf", [(1000.0, 100.0, 1.0), (2000.0, 100.0, 2.0),
                                                             (500.0, 50.0, 0.3)])
def test_aligned_pacers_share_their_sample_boundaries_in_wall_time(physics_rate, publish_rate, rtf):
    """Arms started at any moments, anchored on the sample grid (whole steps per sample):
    each starts at the first grid point at or after its start, less than a period later,
    runs nothing before it, and every sample boundary of every arm falls on that one grid,
    so a thread hosting them all wakes once per period (the definition, with Fractions)."""
    rng = random.Random(18)
    schedule = PublishSchedule(physics_rate, publish_rate)
    ratio = int(schedule.steps_per_sample)
    speed = Fraction(physics_rate) * Fraction(rtf) / SECOND  # steps per wall ns
    period = ratio / speed  # wall ns of a sample
    boundaries = {}
    for _ in range(30):
        start = rng.randrange(10**12)
        p = Pacer(physics_rate, rtf, grid_steps=ratio)
        p.anchor(start, 0)
        grid_point = math.ceil(start / period) * period  # the first at or after the start
        anchor = p.wall_ns_of_step(0)
        assert anchor == math.ceil(grid_point) and start <= anchor < start + period + 1
        assert p.due(start, 0) == (0, 0) and p.due(anchor - 1, 0) == (0, 0)  # nothing before it
        for j in range(1, 200):
            due = p.wall_ns_of_step(j * ratio)
            assert due == math.ceil(grid_point + j * period)
            step = (j - 1) * ratio  # the arm ran up to the boundary before
            assert p.due(due, step) == (ratio, 0) and p.due(due - 1, step)[0] < ratio
            grid_index = math.ceil(due / period)
            boundaries.setdefault(grid_index, set()).add(due)
    assert all(len(times) == 1 for times in boundaries.values())  # one wall time per grid point


def test_unaligned_pacer_anchors_where_asked():
    p = Pacer(1000.0, 1.0)
    p.anchor(1_234_567, 0)
    assert p.wall_ns_of_step(10) == 1_234_567 + 10_000_000
