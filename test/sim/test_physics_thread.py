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
