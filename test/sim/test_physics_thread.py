"""twor_sim.sim.physics_thread without ROS: members are ticked when due or woken, several
share one thread, a failing member is dropped and told, and stop ends the thread."""

import threading
import time

from conftest import wait_until
from twor_sim.sim.physics_thread import PhysicsThread


class Counter:
    def __init__(self, every_ns=None):
        self.ticks = 0
        self.every_ns = every_ns

    def tick(self):
        self.ticks += 1
        return None if self.every_ns is None else time.monotonic_ns() + self.every_ns


def test_members_share_one_thread_each_at_its_own_pace():
    pt = PhysicsThread(name="twor_sim_test_physics")
    fast, slow, idle = Counter(1_000_000), Counter(50_000_000), Counter(None)
    for c in (fast, slow, idle):
        pt.add(c.tick, lambda e: None)
    pt.start()
    try:
        wait_until(lambda: slow.ticks >= 5, 10.0, "five slow ticks")
        assert fast.ticks > 2 * slow.ticks
        assert idle.ticks == 1  # ticked once when added, then only when woken
        assert sum(t.name == "twor_sim_test_physics" for t in threading.enumerate()) == 1
    finally:
        pt.stop()
    assert not pt.is_alive


def test_wake_ticks_a_waiting_member_at_once():
    pt = PhysicsThread()
    c = Counter(None)
    handle = pt.add(c.tick, lambda e: None)
    pt.start()
    try:
        wait_until(lambda: c.ticks == 1, 5.0, "the first tick")
        for n in range(2, 6):
            pt.wake(handle)
            wait_until(lambda n=n: c.ticks == n, 5.0, f"tick {n} after a wake")
    finally:
        pt.stop()


def test_a_failing_member_is_dropped_and_told_the_others_go_on():
    pt = PhysicsThread()
    failures = []

    def bad():
        raise RuntimeError("boom")

    good = Counter(1_000_000)
    pt.add(bad, failures.append)
    pt.add(good.tick, failures.append)
    pt.start()
    try:
        wait_until(lambda: failures and good.ticks > 10, 5.0, "the failure and more good ticks")
        assert len(failures) == 1 and str(failures[0]) == "boom"
        assert pt.members == 1
    finally:
        pt.stop()


def test_a_removed_member_is_not_ticked_again():
    pt = PhysicsThread()
    c = Counter(1_000_000)
    handle = pt.add(c.tick, lambda e: None)
    pt.start()
    try:
        wait_until(lambda: c.ticks > 3, 5.0, "ticks")
        pt.remove(handle)
        n = c.ticks
        other = Counter(1_000_000)
        pt.add(other.tick, lambda e: None)
        wait_until(lambda: other.ticks > 20, 5.0, "the thread to go round")
        assert c.ticks <= n + 1  # (one tick may have been under way)
    finally:
        pt.stop()


def test_remove_waits_out_a_tick_in_flight_and_only_that():
    """remove() returns False while the member's tick still runs (it is blocked here on an
    event), True once it has ended, and the member is never ticked again."""
    pt = PhysicsThread()
    entered, release = threading.Event(), threading.Event()
    ticks = []

    def blocking():
        ticks.append(1)
        entered.set()
        release.wait(10.0)
        return time.monotonic_ns()

    handle = pt.add(blocking, lambda e: None)
    pt.start()
    try:
        assert entered.wait(5.0)
        assert pt.remove(handle, timeout=0.05) is False  # its tick is still under way
        release.set()
        assert pt.remove(handle, timeout=5.0) is True
        n = len(ticks)
        other = Counter(1_000_000)
        pt.add(other.tick, lambda e: None)
        wait_until(lambda: other.ticks > 20, 5.0, "the thread to go round")
        assert len(ticks) == n
    finally:
        release.set()
        pt.stop()


def busy_for(ns):
    """A tick that keeps the thread (and the GIL) for ``ns`` and asks to go on at once, as
    fast mode's do."""
    def tick():
        end = time.monotonic_ns() + ns
        while time.monotonic_ns() < end:
            pass
        return time.monotonic_ns()
    return tick


def test_remove_is_not_starved_by_members_ticking_back_to_back():
    """Members that go on at once (as fast as possible) tick back to back; removing one
    still returns as soon as its tick in flight ends (True), not after its timeout: the
    thread lets go between two ticks for only a few bytecodes, which a waiter for a plain
    lock held per tick almost never won (the stop of a fast-mode simulator under load)."""
    pt = PhysicsThread()
    handles = [pt.add(busy_for(300_000), lambda e: None) for _ in range(3)]
    pt.start()
    try:
        wait_until(lambda: pt.wakeups > 20, 10.0, "ticks going")
        for h in handles:
            assert pt.remove(h, timeout=10.0) is True
        assert pt.members == 0
    finally:
        assert pt.stop(timeout=10.0) is True


def test_a_fleet_on_one_grid_is_looked_at_once_per_sample_period():
    """Eight arms pacing real time on the sample grid (as simulators sharing a thread do),
    added at staggered moments: every wake-up any of them asks for is a point of the one
    10 ms grid, and the thread looks once per grid point for all of them (unaligned, it
    would wake up to eight times per period). Holds however late the thread runs."""
    from twor_sim.sim.time_modes import Timing

    timing = Timing(1000.0, publish_rate=100.0)
    pt = PhysicsThread(name="twor_sim_test_physics")
    asked: set[int] = set()

    class Arm:
        def __init__(self):
            self.mode, self.steps = timing.mode(time.monotonic_ns(), aligned=True), 0

        def tick(self):
            plan = self.mode.plan(time.monotonic_ns(), self.steps)
            self.steps += plan.steps
            asked.add(plan.wake_ns)
            return plan.wake_ns

    arms = []
    try:
        pt.start()
        for _ in range(8):
            arms.append(Arm())
            pt.add(arms[-1].tick, lambda e: None)
            time.sleep(0.0013)  # (staggering the starts is the point here)
        wait_until(lambda: all(a.steps >= 10 for a in arms), 30.0, "every arm running")
        looks, steps = pt.wakeups, [a.steps for a in arms]
        asked.clear()
        wait_until(lambda: min(a.steps - s for a, s in zip(arms, steps)) >= 300, 60.0, "30 samples of each")
        looks = pt.wakeups - looks
        wakes = set(asked)
    finally:
        pt.stop()
    print(f"{looks} looks for 8 arms, {len(wakes)} wake-up times asked")
    assert all(w % 10_000_000 == 0 for w in wakes)  # one grid for the fleet
    assert looks <= len(wakes) + 2  # one look per grid point, for all eight
