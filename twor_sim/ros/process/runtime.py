"""What the executables share: the interface's QoS, and ``main()``: start the nodes, spin, stop
in order (:func:`close`), exit.

Exit status: 0 after a stop (SIGINT / SIGTERM, handled by :mod:`~twor_sim.ros.process.signals`,
not rclpy; nothing on stderr); 2 for invalid parameters or ROS arguments (the reason on one
line, no traceback); 1 when a node reports ``failed``.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from contextlib import contextmanager, suppress

import rclpy
from rclpy.exceptions import NoTypeSupportImportedException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.type_support import check_for_type_support

from ..params.binding import ConfigurationError
from . import signals

#: Wall seconds of each bounded wait of the spin: the longest a lost wake-up delays a stop.
POLL = 1.0
# (Long on purpose: a stop wakes the wait at once, and each wake of an executor is costly,
# as it rebuilds its wait set from every entity of the node.)


#: Every topic's QoS: reliable, depth 10 (the nodes' ``qos=`` takes another profile).
DEFAULT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)

#: The environment variable that selects the executor of the executables and the kit.
EXECUTOR_ENV = "TWOR_SIM_EXECUTOR"
#: The executors it may name: rclpy's ``SingleThreadedExecutor`` (``single``) and
#: ``rclpy.experimental.EventsExecutor`` (``events``).
EXECUTORS = ("single", "events")
#: The executor when :data:`EXECUTOR_ENV` is unset or empty.
DEFAULT_EXECUTOR = "single"


def executor_name(name: str | None = None) -> str:
    """``name``, or :data:`EXECUTOR_ENV`'s value, or :data:`DEFAULT_EXECUTOR`; a name not in
    :data:`EXECUTORS` is a ``ValueError`` that says which are."""
    chosen = (name if name is not None else os.environ.get(EXECUTOR_ENV, "")).strip().lower()
    chosen = chosen or DEFAULT_EXECUTOR
    if chosen not in EXECUTORS:
        raise ValueError(f"{EXECUTOR_ENV}={chosen!r}: choose one of {', '.join(EXECUTORS)}")
    return chosen


def make_executor(name: str | None = None, context=None):
    """A new executor on ``context`` (None: the default): :func:`executor_name` ``(name)``."""
    if executor_name(name) == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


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


def exit_on_configuration_error(node_name: str, error: ValueError) -> None:
    """Print the reason (no traceback) and exit with status 2."""
    print(f"[{node_name}] invalid configuration: {error}", file=sys.stderr)
    raise SystemExit(2)


def register_stop(node, stop: Callable[[], None], ask: Callable[[], None] | None = None) -> None:
    """Have :func:`close` call ``stop()`` before it destroys any node (step 1 of the stop
    order): for a thread or an executor of ``node``'s that could touch ROS. ``stop`` must
    return once that thread has stopped (waiting a bounded time), be idempotent
    (``destroy_node`` may call it too) and not raise. ``ask``: the same stop only asked
    for, without waiting (a flag set, a thread woken); every node's ``ask`` is called
    before the first ``stop``, so that all the threads wind down together and the stops'
    waits overlap instead of adding up (the many nodes of a fleet)."""
    node.__dict__.setdefault("_twor_sim_stop_first", []).append(stop)
    if ask is not None:
        node.__dict__.setdefault("_twor_sim_ask_first", []).append(ask)


def ask_threads(nodes: Iterable) -> None:
    """Every ``ask`` registered on ``nodes`` (:func:`register_stop`): nothing waited for."""
    for node in nodes:
        for ask in list(node.__dict__.get("_twor_sim_ask_first", ())):
            ask()


def stop_threads(nodes: Iterable) -> None:
    """Step 1 of the stop order: every ``ask`` registered on ``nodes``, then every ``stop``, in order."""
    nodes = list(nodes)
    ask_threads(nodes)
    for node in nodes:
        for stop in list(node.__dict__.get("_twor_sim_stop_first", ())):
            stop()
            signals.trace(f"{getattr(stop, '__qualname__', stop)} of {_name(node)} done")


def close(nodes: Sequence, executors: Iterable = (), context=None) -> list[BaseException]:
    """Stop in order, so that nothing of ours touches ROS on a context going down: (1)
    ``nodes``' registered stops (:func:`register_stop`: all asked, then each waited for),
    (2) ``executors`` shut down, (3) ``nodes`` destroyed (last first), (4) ``context``
    (None: the default) shut down. Goes on past an error; returns the errors, first first."""
    errors: list[BaseException] = []
    signals.trace("stopping")
    for node in nodes:
        attempt(errors, ask_threads, [node])
    for node in nodes:
        attempt(errors, stop_threads, [node])
    for executor in executors:
        attempt(errors, executor.shutdown)
    signals.trace("executors shut down")
    for node in reversed(nodes):
        attempt(errors, node.destroy_node)
    signals.trace(f"{len(nodes)} nodes destroyed")
    attempt(errors, lambda: rclpy.try_shutdown(context=context))
    signals.trace("context shut down")
    return errors


def attempt(errors: list, fn: Callable, *args) -> None:
    """``fn(*args)``, its exception (if any) appended to ``errors``: a stop goes on past it."""
    try:
        fn(*args)
    except Exception as e:
        errors.append(e)


def _name(node) -> str:
    try:
        return node.get_fully_qualified_name()
    except Exception:  # destroyed already
        return repr(node)


def spin_until_shutdown(executor, poll: float = POLL, *, until: Callable[[], bool] = lambda: False) -> None:
    """Spin ``executor`` until a stop is asked for (:mod:`~twor_sim.ros.process.signals`), the
    default context shuts down, or ``until()`` is true."""
    while rclpy.ok() and not signals.requested() and not until():
        try:
            executor.spin_once(timeout_sec=poll)
        except ExternalShutdownException:
            break
        except Exception:
            if signals.requested() or not _still_up(rclpy.ok):
                break  # a stop, or the context went down mid-wait (the simulator's failure): an exit
            raise


def _still_up(ok: Callable[[], bool], grace: float = 0.5) -> bool:
    """Whether the context is still up after ``grace`` s: a callback may fail on a context
    another thread shuts down (the simulator's failure) a moment before ``ok()`` says so."""
    deadline = time.monotonic() + grace
    while ok() and time.monotonic() < deadline:
        time.sleep(0.01)
    return ok()


def init_or_exit(name: str, args=None, *, own_signals: bool = True) -> None:
    """``rclpy.init`` (with our signal handling instead of rclpy's: ``own_signals``);
    malformed ROS arguments (a bad ``-p`` rule, an unreadable params file) end the process
    with the reason on one line and status 2, not a traceback."""
    try:
        if own_signals:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        else:
            rclpy.init(args=args)
    except RuntimeError as e:  # rclpy's RCLError: "failed to initialize rcl: Couldn't parse ..."
        reason = str(e).split(", at /")[0].removeprefix("failed to initialize rcl: ")
        print(f"[{name}] invalid ROS arguments: {reason}", file=sys.stderr)
        raise SystemExit(2) from None


def run_node(make_node: Callable[[], Node], name: str, args=None) -> None:
    """An executable's ``main()``: one node (see :func:`run_nodes`)."""
    run_nodes(lambda: [make_node()], name, args)


def run_nodes(make_nodes: Callable[[], Sequence[Node]], name: str, args=None) -> None:
    """Init, build the nodes (``make_nodes()``: if it raises, it destroys what it made
    first), spin them on one executor until a stop (:func:`spin_until_shutdown`), stop in
    order (:func:`close`), exit: status 0, 2 for invalid parameters, 1 when a node reports
    ``failed``."""
    kept = signals.installed()  # (by the console script: for the whole process)
    own = signals.install(name)
    try:
        _run_nodes(make_nodes, name, args, own)
    finally:
        if not kept:
            signals.uninstall()


def warm_up() -> None:
    """Do now the lazy work of building the first nodes: load the type support of every
    message and service type imported so far (rclpy loads each at its first entity) and
    fill :mod:`inspect`'s module cache (rclpy's logger calls ``inspect.getframeinfo``,
    whose first call reads every module's file). The executables call it while a signal
    still ends the process at once (no node exists yet), so that a stop asked for while the
    nodes are built has less to wait for."""
    import inspect

    for module_name, module in list(sys.modules.items()):
        if ".msg._" not in module_name and ".srv._" not in module_name and ".action._" not in module_name:
            continue
        for value in list(vars(module).values()):
            if isinstance(value, type) and not issubclass(value, type):  # a class, not a metaclass
                # rclpy's public loader (what it runs at a type's first entity); not a ROS
                # type, or no type support to load: left to that first entity to report
                with suppress(AttributeError, NoTypeSupportImportedException):
                    check_for_type_support(value)
    inspect.getframeinfo(inspect.currentframe())


def _run_nodes(make_nodes, name: str, args, own: bool) -> None:
    if signals.requested():
        return  # a signal during the imports: nothing started yet, a quiet exit
    init_or_exit(name, args, own_signals=own)
    warm_up()  # (the console scripts: while a signal is still a quiet exit at once)
    if not signals.exit_at_once(False) or signals.requested():
        rclpy.try_shutdown()
        return  # a signal before any node: nothing started, a quiet exit
    signals.trace("starting ROS")
    nodes: list[Node] = []
    try:
        executor = make_executor()
    except ValueError as e:  # a TWOR_SIM_EXECUTOR that names no executor: said on one line
        rclpy.try_shutdown()
        exit_on_configuration_error(name, e)
    wake = _Wake(executor)
    unregister = signals.on_stop(wake.trigger)
    invalid: ConfigurationError | None = None
    failed = False
    try:
        if not signals.requested():  # (a signal while building the nodes is seen by the spin)
            nodes = list(make_nodes())
            for node in nodes:
                executor.add_node(node)
            signals.trace("nodes built, spinning")
            spin_until_shutdown(executor)
            signals.trace("spin left")
    except ConfigurationError as e:
        invalid = e
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # (KeyboardInterrupt: only with rclpy's signal handling, outside the main thread)
    except Exception:
        if not signals.requested() and _still_up(rclpy.ok):
            raise
        # A stop during start-up, or the context shut down by a node's failure: an exit.
    finally:
        unregister()
        wake.destroy()
        failed = any(getattr(n, "failed", False) for n in nodes)
        for error in close(nodes, [executor]):  # (not expected: said on one line, the stop goes on)
            print(f"[{name}] while stopping: {error!r}", file=sys.stderr)
    if invalid is not None:
        exit_on_configuration_error(name, invalid)
    if failed:
        sys.exit(1)


class _Wake:
    """Ends the executor's wait for a stop; safe from any thread until :meth:`destroy`, after
    which it does nothing. A ``SingleThreadedExecutor``: :meth:`Executor.wake` (its own
    guard condition). rclpy's ``EventsExecutor``, whose ``wake()`` only queues a look at the
    nodes' entities, which does not end a ``spin_once``: ``shutdown(timeout_sec=0)``, which
    stops its queue at once (the spin returns) and, when no spin holds it, lets go of the
    nodes' entities (the stop shuts it down next anyway)."""

    def __init__(self, executor) -> None:
        self._lock = threading.Lock()
        self._executor = executor
        self._events = not isinstance(executor, SingleThreadedExecutor)

    def trigger(self) -> None:
        with self._lock:
            if self._executor is not None:
                if self._events:
                    self._executor.shutdown(timeout_sec=0.0)
                else:
                    self._executor.wake()

    def destroy(self) -> None:
        with self._lock:
            self._executor = None
