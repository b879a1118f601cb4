"""What both executables share: the interface's QoS, and ``main()``: start one node, spin it,
exit cleanly.

* invalid parameters: the reason on one line, exit status 2, no traceback;
* Ctrl-C (SIGINT) and SIGTERM: status 0, no traceback; once shutting down, further SIGINTs
  and SIGTERMs are ignored (a double Ctrl-C, or ``ros2 launch`` forwarding one more), so the
  shutdown finishes and the status stays 0;
* a node that reports ``failed`` (e.g. the simulator's physics thread died; it shuts the
  context down itself): status 1.

Spins with a bounded ``spin_once`` instead of ``executor.spin()``, whose wait has no
timeout: on SIGTERM rclpy wakes the executor and shuts the context down from another
thread, and when the wake-up is consumed before the shutdown lands ``spin()`` waits
forever (seen about 1 run in 20). A bounded wait re-checks ``rclpy.ok()``.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from .binding import ConfigurationError

#: docs/interface.md: every topic of both nodes is reliable, depth 10 (their constructors take
#: ``qos=`` to use another profile, e.g. in tests or for a lossy link).
DEFAULT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class CountedLock:
    """A lock that knows how many callers wait for it (:attr:`waiting`), counting those
    that take it with :meth:`counted`: a thread that holds it for long stretches (the
    simulator's physics thread in fast mode) sees that an executor callback waits and hands
    it over at the next sample boundary. ``with lock:`` takes it uncounted."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._count_lock = threading.Lock()
        self.waiting = 0

    def __enter__(self) -> CountedLock:
        self._lock.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self._lock.release()

    @contextmanager
    def counted(self):
        with self._count_lock:
            self.waiting += 1
        try:
            self._lock.acquire()
        finally:
            with self._count_lock:
                self.waiting -= 1
        try:
            yield
        finally:
            self._lock.release()


def exit_on_configuration_error(node_name: str, error: ConfigurationError) -> None:
    """Print the reason (no traceback) and exit with status 2."""
    print(f"[{node_name}] invalid configuration: {error}", file=sys.stderr)
    raise SystemExit(2)


def spin_until_shutdown(executor, poll: float = 0.2, *, until: Callable[[], bool] = lambda: False) -> None:
    """Spin ``executor`` until the default context shuts down (or ``until()`` is true)."""
    while rclpy.ok() and not until():
        try:
            executor.spin_once(timeout_sec=poll)
        except Exception:
            if _still_up():
                raise
            break  # the context went down mid-wait (signal): a normal exit


def _still_up(grace: float = 0.5) -> bool:
    """Whether the default context is still up after ``grace`` s: a signal shuts it down
    from rclpy's handler thread, and a callback may fail on the dying context (e.g. a take
    from a subscription) a moment before ``rclpy.ok()`` says so."""
    deadline = time.monotonic() + grace
    while rclpy.ok() and time.monotonic() < deadline:
        time.sleep(0.01)
    return rclpy.ok()


def init_or_exit(name: str, args=None) -> None:
    """``rclpy.init``; malformed ROS arguments (a bad ``-p`` rule, an unreadable params
    file) end the process with the reason on one line and status 2, not a traceback."""
    try:
        rclpy.init(args=args)
    except RuntimeError as e:  # rclpy's RCLError: "failed to initialize rcl: Couldn't parse ..."
        reason = str(e).split(", at /")[0].removeprefix("failed to initialize rcl: ")
        print(f"[{name}] invalid ROS arguments: {reason}", file=sys.stderr)
        raise SystemExit(2) from None


def ignore_further_signals() -> None:
    """From now on SIGINT and SIGTERM do nothing (we are already shutting down).

    Set at the Python level: rclpy's ``try_shutdown`` later puts Python's own C handler
    back, and that one consults this table, so the signals stay ignored (one pending from
    before is dropped too)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)


def run_node(make_node: Callable[[], Node], name: str, args=None) -> None:
    try:
        _run_node(make_node, name, args)
    except KeyboardInterrupt:  # a signal's, landed before ours were ignored: shutting down anyway
        ignore_further_signals()
        rclpy.try_shutdown()


def _run_node(make_node: Callable[[], Node], name: str, args=None) -> None:
    init_or_exit(name, args)
    node = executor = None
    failed = False
    try:
        executor = SingleThreadedExecutor()
        node = make_node()
        executor.add_node(node)
        spin_until_shutdown(executor)
    except ConfigurationError as e:
        exit_on_configuration_error(name, e)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if _still_up():
            raise
        # A signal during start-up shut the context down under us (e.g. between creating
        # the node and the executor, rclpy raises RCLError "context is not valid"): a
        # normal exit.
    finally:
        ignore_further_signals()  # first thing on the way out, however we got here
        if executor is not None:
            executor.shutdown()
        if node is not None:
            failed = bool(getattr(node, "failed", False))
            node.destroy_node()
        rclpy.try_shutdown()
    if failed:
        sys.exit(1)
