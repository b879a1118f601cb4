"""The executables' own SIGINT and SIGTERM handling, set before rclpy is imported. ROS-free.

Nothing is ever raised into the main thread. The first signal *asks* for a stop (:func:`requested`, the
wake-ups of :func:`on_stop`); the second is ignored (status stays 0); a third, while the stop still runs,
ends the process at once with status 128 + the signal's number. ``TWOR_SIM_TRACE_STOP=1`` in the
environment: :func:`trace` writes each phase of a stop to stderr.
"""

from __future__ import annotations

import faulthandler
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable

__all__ = ["install", "uninstall", "installed", "requested", "on_stop", "request_stop", "wait",
           "exit_at_once", "trace", "hold", "release", "SIGNALS"]

#: The signals handled: each asks for a stop.
SIGNALS = (signal.SIGINT, signal.SIGTERM)

#: Reentrant: the Python-level handler runs in the main thread between any two bytecodes,
#: also while the main thread holds this lock (e.g. in :func:`request_stop` for the first of
#: two signals sent together); a plain Lock deadlocked the process there.
_lock = threading.RLock()
_requested = threading.Event()
_wakers: list[Callable[[], None]] = []
#: Each signal is counted twice, independently: by the Python-level handler, which the
#: main thread runs only between bytecodes (a signal pending from before :func:`install`
#: included), and by the watcher thread, woken through the wakeup fd even while the main
#: thread is stuck in C. Either reaching 1 asks for the stop; either reaching 3 exits.
_counts = {"handler": 0, "watcher": 0}
_name = "twor_sim"
_installed = False
_before: dict = {}  # what install() replaced: the handlers, the wakeup fd
_exit_at_once = False  # exit_at_once(): during the start-up imports
_exiting = False  # a third signal is ending the process (the other counter says nothing)
_TRACE = bool(os.environ.get("TWOR_SIM_TRACE_STOP"))
_trace_t0: list[float] = []  # monotonic time of the first signal or stop request


def trace(what: str) -> None:
    """With ``TWOR_SIM_TRACE_STOP`` set: ``what`` on stderr, stamped in s since the first
    signal (or stop request; before it, negative: since the first trace)."""
    if not _TRACE:
        return
    now = time.monotonic()
    t0 = _trace_t0[0] if _trace_t0 else now
    thread = threading.current_thread().name
    os.write(2, f"[{_name}] stop {now - t0:+.3f} s (monotonic {now:.3f}) [{thread}]: {what}\n".encode())


def hold() -> None:
    """Hold (block) SIGINT and SIGTERM in the calling thread: one that comes stays pending
    until :func:`release`, also across an ``exec``. The scripts do it as their first
    statement (with the built-in ``_signal``, before any of this runs)."""
    signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)


def release() -> None:
    """Let SIGINT and SIGTERM through again in the calling thread (a pending one is delivered
    at once: to the handler :func:`install` set, if it did)."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)


def installed() -> bool:
    return _installed


def requested() -> bool:
    """Whether a stop was asked for (a signal, or :func:`request_stop`)."""
    return _requested.is_set()


def wait(timeout: float | None = None) -> bool:
    """Wait up to ``timeout`` s for a stop request; whether one came."""
    return _requested.wait(timeout)


def on_stop(wake: Callable[[], None]) -> Callable[[], None]:
    """Call ``wake()`` (from the watcher thread) when a stop is asked for, at once if it
    was already; returns a function that unregisters it. ``wake`` must be quick and
    thread-safe (e.g. a guard condition's ``trigger``)."""
    with _lock:
        _wakers.append(wake)
        already = _requested.is_set()
    if already:
        _call(wake)

    def unregister() -> None:
        with _lock:
            if wake in _wakers:
                _wakers.remove(wake)

    return unregister


def exit_at_once(flag: bool) -> bool:
    """While ``flag``, a first signal ends the process at once with status 0 (the console
    scripts, during their imports: nothing has started, so nothing needs stopping, and an
    import cannot be interrupted). Returns False, and changes nothing, when turning it off
    finds a stop already asked for."""
    global _exit_at_once
    with _lock:
        if not flag and _requested.is_set():
            return False
        _exit_at_once = flag
    return True


def request_stop() -> None:
    """Ask for a stop as a first signal would."""
    with _lock:
        first = not _requested.is_set()
        _requested.set()
        wakers = list(_wakers)
    if first:
        if _TRACE and not _trace_t0:
            _trace_t0.append(time.monotonic())
        trace("stop requested")
        for wake in wakers:
            _call(wake)


def _call(wake: Callable[[], None]) -> None:
    try:
        wake()
    except Exception:  # a waker on something already gone: the stop goes on regardless
        pass


def _count_signal(counter: str, signum: int) -> None:
    global _exiting
    if _TRACE:
        if not _trace_t0:
            _trace_t0.append(time.monotonic())
        trace(f"{signal.Signals(signum).name} seen by the {counter}")
    with _lock:
        _counts[counter] += 1
        count = _counts[counter]
        last = count >= 3 and not _exiting
        _exiting = _exiting or last
    if count == 1:
        if _exit_at_once:  # nothing started yet: nothing to clean up
            trace("exit 0 (during the start-up imports)")
            os._exit(0)
        request_stop()
    elif last:  # (both counters reach 3 for the same signal: one line, once)
        name = signal.Signals(signum).name
        os.write(2, f"[{_name}] {name} again while stopping: exiting now, without cleaning up\n".encode())
        os._exit(128 + signum)


def _watch(sock: socket.socket) -> None:
    with sock:
        while True:
            try:
                data = sock.recv(64)
            except InterruptedError:
                continue
            except OSError:
                return
            if not data:  # uninstall(): the other end closed
                return
            for signum in data:
                if signum in SIGNALS:
                    _count_signal("watcher", signum)


def _handler(signum, frame) -> None:
    """The Python-level handler (main thread, between bytecodes): counts, raises nothing."""
    _count_signal("handler", signum)


def install(name: str = "twor_sim") -> bool:
    """Own SIGINT and SIGTERM (``name`` heads the third signal's line) until
    :func:`uninstall` or the end of the process, and enable :mod:`faulthandler`. Only from
    the main thread (elsewhere: nothing done, False); installed already: True, nothing
    changed."""
    global _installed, _name
    if _installed:
        return True
    if threading.current_thread() is not threading.main_thread():
        return False
    _name = name
    if sys.stderr is not None and not faulthandler.is_enabled():
        try:
            faulthandler.enable()
        except (AttributeError, ValueError, OSError):  # stderr without a file descriptor
            pass
    reader, writer = socket.socketpair()
    writer.setblocking(False)
    threading.Thread(target=_watch, args=(reader,), name="twor_sim_signals", daemon=True).start()
    _before["fd"] = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
    for sig in SIGNALS:
        _before[sig] = signal.signal(sig, _handler)
    _before["writer"] = writer
    _installed = True
    return True


def uninstall() -> None:
    """Put back what :func:`install` replaced and forget any stop request (for an
    in-process ``main()``, e.g. in a test; the executables keep theirs to the end)."""
    global _installed, _exiting
    if not _installed or threading.current_thread() is not threading.main_thread():
        return
    for sig in SIGNALS:
        signal.signal(sig, _before.pop(sig))
    signal.set_wakeup_fd(_before.pop("fd"))
    _before.pop("writer").close()  # the watcher's recv sees the end: it closes its end and returns
    with _lock:
        _installed = False
        _counts.update(handler=0, watcher=0)
        _exiting = False
        _requested.clear()
        _wakers.clear()
