"""The thread that runs simulated arms: one or many, each a *member* with a ``tick``. ROS-free.

A member's ``tick()`` carries out one wake-up of its time mode and returns the wall time
(``time.monotonic_ns``) of its next one, or None to wait until woken. The thread ticks every
member due or woken, then sleeps until the earliest next wake-up. Members that go on at once
(fast mode) are ticked round-robin without sleeping, which under load would give the core
away: other threads get the GIL through a short switch interval (``yield_ns``), and a
callback waiting for a member's lock gets it through a zero sleep between rounds.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["PhysicsThread", "STOP_WAIT"]

#: Fast mode's switch interval (ns): the most other threads wait for the GIL (CPython's starved subscribers).
YIELD_NS = 500_000
#: Longest wall time (s) :meth:`PhysicsThread.stop` and :meth:`~PhysicsThread.remove` wait by
#: default: a tick ends soon after its owner asks for a stop, so this bounds only a stuck one.
STOP_WAIT = 2.0


class _Wakeup:
    """A :class:`threading.Event` for one waiting thread (``set``, ``clear``, ``wait``, the
    same meaning), made of one lock that is held while not set: ``wait`` is one
    ``acquire`` with a timeout, ``set`` one ``release`` (from any thread). As cheap as a
    ``time.sleep``, where an Event's timed wait builds a Condition per wait."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._lock.acquire()  # not set

    def set(self) -> None:
        try:
            self._lock.release()
        except RuntimeError:  # set already
            pass

    def clear(self) -> None:
        self._lock.acquire(False)

    def wait(self, timeout: float | None = None) -> bool:
        """Until set, or ``timeout`` s (None: for ever); whether it is set. It stays set."""
        if self._lock.acquire(timeout=-1 if timeout is None else max(timeout, 0.0)):
            self.set()  # (a set() since the acquire released it already: then nothing)
            return True
        return False


@dataclass(eq=False)
class _Member:
    tick: Callable[[], int | None]
    fail: Callable[[BaseException], None]
    waiting: Callable[[], bool]  # a callback is waiting for this member's lock
    next_ns: int | None = 0  # 0: at once
    woken: bool = True
    alive: bool = True  # False once removed: never ticked again


class PhysicsThread:
    """Runs the members' ticks in one daemon thread (started by :meth:`start`)."""

    def __init__(self, name: str = "twor_sim_physics", yield_ns: int = YIELD_NS) -> None:
        self._members: list[_Member] = []
        self._members_lock = threading.Lock()
        self._event = _Wakeup()
        self._stopping = False  # set once by ask_stop (from any thread), read by the loop
        # The member whose tick runs (None: none), under _turn; remove() waits on _turn for it
        # to be another. (Not a lock held per tick: a plain lock is not fair, and the loop would
        # take it again at once.) The loop takes the Condition's lock itself (C code's ``with``).
        self._turn_lock = threading.Lock()
        self._turn = threading.Condition(self._turn_lock)
        self._in_tick: _Member | None = None
        self._removing = 0  # remove() calls waiting on _turn
        self._yield_ns = yield_ns
        self.wakeups = 0  # passes that ticked at least one member (wake-ups, in real time)
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    # ---------------------------------------------------------------------- members
    def add(self, tick: Callable[[], int | None], fail: Callable[[BaseException], None],
            waiting: Callable[[], bool] = lambda: False) -> object:
        """Register a member; returns its handle (for :meth:`wake` and :meth:`remove`)."""
        member = _Member(tick, fail, waiting)
        with self._members_lock:
            self._members = [*self._members, member]
        self._event.set()
        return member

    def remove(self, member, timeout: float = STOP_WAIT) -> bool:
        """Unregister ``member``; from another thread, returns once a tick of it in flight
        has ended (it is never ticked again: its owner may then destroy what it publishes
        on), or after ``timeout`` s (False: its tick still runs). The caller must not hold a
        lock the tick takes; a member's tick should end soon once its owner is stopping."""
        with self._turn:
            member.alive = False
        with self._members_lock:
            self._members = [m for m in self._members if m is not member]
        self._event.set()
        if threading.current_thread() is self._thread:
            return True
        with self._turn:
            self._removing += 1
            try:
                return self._turn.wait_for(lambda: self._in_tick is not member, timeout)
            finally:
                self._removing -= 1

    def wake(self, member) -> None:
        """Something changed for ``member``: tick it at once."""
        member.woken = True
        self._event.set()

    @property
    def members(self) -> int:
        return len(self._members)

    # ----------------------------------------------------------------------- thread
    def start(self) -> None:
        if not self._thread.is_alive():
            if sys.getswitchinterval() > self._yield_ns * 1e-9:
                sys.setswitchinterval(self._yield_ns * 1e-9)  # process-wide; only lowered, never raised
            self._thread.start()

    @property
    def is_alive(self) -> bool:
        return self._thread.is_alive()

    def ask_stop(self) -> None:
        """Ask the thread to stop after the tick in flight, without waiting (see :meth:`stop`)."""
        self._stopping = True
        self._event.set()

    def stop(self, timeout: float = STOP_WAIT) -> bool:
        """Stop the thread and join it (up to ``timeout`` s: it stops after the tick in
        flight); idempotent. Whether it has ended."""
        self.ask_stop()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout)
        return not self._thread.is_alive()

    def _run(self) -> None:
        turn = self._turn_lock
        while True:
            self._event.clear()  # before looking: a wake from now on ends the wait below
            if self._stopping:  # (checked after the clear: a stop between the two is not lost)
                return
            now = time.monotonic_ns()
            soonest = None
            looked = False
            for m in self._members:
                if m.woken or (m.next_ns is not None and m.next_ns <= now):
                    m.woken = False
                    with turn:
                        if not m.alive:  # removed since this round began: never ticked again
                            continue
                        self._in_tick = m
                    looked = True
                    failed: Exception | None = None
                    try:
                        m.next_ns = m.tick()
                    except Exception as e:  # never die silently: the member's owner decides
                        failed = e
                    finally:
                        with turn:
                            self._in_tick = None
                            if self._removing:
                                self._turn.notify_all()
                    if failed is not None:
                        self.remove(m)
                        m.fail(failed)
                        continue
                    if self._stopping:
                        return
                if m.next_ns is not None:
                    soonest = m.next_ns if soonest is None else min(soonest, m.next_ns)
            self.wakeups += looked
            if soonest is None:
                self._event.wait()
                continue
            delay = soonest - time.monotonic_ns()
            if delay > 0:
                self._event.wait(delay * 1e-9)
            else:  # some member goes on at once (as fast as possible)
                self._yield()

    def _yield(self) -> None:
        for m in self._members:
            if m.waiting():
                time.sleep(0)
                return
