"""The physics thread's wait (twor_sim.sim.physics_thread._Wakeup) means what a
threading.Event means: set stays set until cleared, a set from another thread ends a wait,
no set is lost, and setting twice (or from many threads at once) is harmless."""

import threading

from twor_sim.sim.physics_thread import _Wakeup


def test_set_stays_set_until_cleared():
    w = _Wakeup()
    assert w.wait(0.0) is False
    assert w.wait(0.001) is False  # not set: the wait times out
    w.set()
    w.set()  # twice: still just set
    assert w.wait(0.0) is True
    assert w.wait() is True  # stays set: no timeout needed
    w.clear()
    assert w.wait(0.0) is False
    w.clear()  # clearing a clear one: still clear
    assert w.wait(0.0) is False


def test_a_set_from_another_thread_ends_the_wait():
    w, went = _Wakeup(), threading.Event()
    result = []

    def waiter():
        went.set()
        result.append(w.wait(60.0))

    t = threading.Thread(target=waiter)
    t.start()
    went.wait(10.0)
    w.set()
    t.join(30.0)
    assert not t.is_alive() and result == [True]


def test_no_set_is_lost_among_many_setters_and_a_clearing_waiter():
    # The physics thread's loop: clear, look, wait. Every set after a clear ends the next wait.
    w, stop = _Wakeup(), threading.Event()
    errors = []

    def setter():
        try:
            while not stop.is_set():
                w.set()
        except Exception as e:  # (a release of an unlocked lock must never escape)
            errors.append(e)

    setters = [threading.Thread(target=setter) for _ in range(4)]
    for t in setters:
        t.start()
    try:
        for _ in range(2000):
            w.clear()
            assert w.wait(30.0) is True
    finally:
        stop.set()
        for t in setters:
            t.join(30.0)
    assert errors == []
    w.clear()
    w.set()
    assert w.wait(0.0) is True
