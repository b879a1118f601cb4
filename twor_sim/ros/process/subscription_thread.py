"""Threaded subscriptions: a node's few hot subscriptions served by a thread, not by the executor.

A :class:`SubscriptionThread` waits on exactly the subscriptions of the
:class:`ThreadedSubscriptions` attached to it (one node's, or several nodes' of one context)
and calls each callback in its own thread, concurrently with the executor: callbacks share
state with the node's other callbacks under the node's own lock. Everything else of the node
stays on its executor. A callback's exception (not a shutdown) goes to that path's
``on_error`` and ends that path only.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from contextlib import ExitStack

from rclpy.callback_groups import CallbackGroup
from rclpy.context import Context
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile

from ...sim.physics_thread import STOP_WAIT

__all__ = ["ThreadedSubscriptions", "SubscriptionThread", "NO_PUBLISHER_EVENTS"]

#: For ``create_publisher(event_callbacks=...)``: no QoS event handlers (rclpy makes an
#: incompatible-QoS and an incompatible-type handler per publisher by default, each one more
#: entity in every executor wait set).
NO_PUBLISHER_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)


class _TakenElsewhere(CallbackGroup):
    """A callback group no executor runs (nor waits on): the subscription thread takes its entities."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


class SubscriptionThread:
    """One thread (named ``name``) serving the subscriptions of every :class:`ThreadedSubscriptions`
    attached to it, all nodes of ``context``. Started by :meth:`start`, stopped by :meth:`stop`
    or when the context shuts down."""

    def __init__(self, context: Context, name: str) -> None:
        self._context = context
        self._name = name
        self._paths: list[ThreadedSubscriptions] = []
        self._changed = threading.Condition()  # guards _paths, _version, _built
        self._version = 0  # bumped by every change of the paths
        self._built = -1  # the version whose subscriptions the thread holds now (released the older)
        self._stop = threading.Event()
        self._guard: GuardCondition | None = None
        self._thread: threading.Thread | None = None

    @property
    def is_alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        if self._thread is not None:
            return
        self._guard = GuardCondition(None, None, context=self._context)
        self._context.on_shutdown(self._wake)
        self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
        self._thread.start()

    def _wake(self) -> None:
        guard = self._guard
        if guard is not None:
            try:
                guard.trigger()
            except Exception:  # already destroyed (stopped): nothing to wake
                pass

    def attach(self, path: ThreadedSubscriptions) -> None:
        """Take ``path``'s messages from now on (the thread rebuilds its wait set)."""
        with self._changed:
            if path not in self._paths:
                self._paths = [*self._paths, path]
                self._version += 1
        self._wake()

    def detach(self, path: ThreadedSubscriptions, timeout: float = STOP_WAIT) -> None:
        """Take no more of ``path``'s messages; returns once the thread holds none of its
        subscriptions (or it has ended, or after ``timeout`` s)."""
        with self._changed:
            if path not in self._paths:
                return
            self._paths = [p for p in self._paths if p is not path]
            self._version += 1
            version = self._version
        self._wake()
        if threading.current_thread() is self._thread:
            return  # (from a callback: released when it returns)
        with self._changed:
            self._changed.wait_for(lambda: self._built >= version or not self.is_alive, timeout)

    def ask_stop(self) -> None:
        """Ask the thread to end, without waiting (see :meth:`stop`): it ends once the
        callback in flight, if any, returns. Many threads asked first wind down together."""
        self._stop.set()
        self._wake()

    def stop(self, timeout: float = STOP_WAIT) -> None:
        """End the thread (waits up to ``timeout`` s for it) and free the guard condition."""
        self.ask_stop()
        thread = self._thread
        if thread is not None and thread.is_alive() and threading.current_thread() is not thread:
            thread.join(timeout)
        if self._guard is not None and (thread is None or not thread.is_alive()):
            self._guard.destroy()
            self._guard = None
        with self._changed:
            self._changed.notify_all()

    def _run(self) -> None:
        context, stop, guard = self._context, self._stop, self._guard
        try:
            with context.handle, guard.handle:  # valid while the thread waits on them
                while not stop.is_set():
                    self._serve(context, stop, guard)
        except Exception as e:
            if stop.is_set() or not context.ok():
                return  # shutting down: a consequence of that (e.g. a wait on a closed context)
            paths = [p for p in self._paths if not p.failed]
            if not paths or any(p.on_error is None for p in paths):
                raise
            for path in paths:  # the thread is gone: every path it served has ended
                path.failed = True
                path.fail(e)
        finally:
            with self._changed:
                self._changed.notify_all()

    def _serve(self, context: Context, stop: threading.Event, guard: GuardCondition) -> None:
        """Wait on the paths of one version until they change (or a stop)."""
        with self._changed:
            paths, version = self._paths, self._version
        with ExitStack() as held:  # the handles stay valid while the thread waits on them
            entries, handles = {}, []
            for path in paths:
                for sub in path.subscriptions:
                    held.enter_context(sub.handle)
                    handles.append(sub.handle)
                    entries[sub.handle.pointer] = (sub.handle, sub.msg_type, sub.raw, sub.callback, path)
            wait_set = _rclpy.WaitSet(len(handles), 1, 0, 0, 0, 0, context.handle)
            with self._changed:
                self._built = version
                self._changed.notify_all()
            # (bound once: this loop runs per wake-up, re-adding every subscription, as rcl_wait
            # empties the wait set of what was not ready)
            clear, add, add_guard, wait = (wait_set.clear_entities, wait_set.add_subscription,
                                           wait_set.add_guard_condition, wait_set.wait)
            ready, guard_handle, stopping = wait_set.get_ready_entities, guard.handle, stop.is_set
            while not stopping() and self._version == version:
                clear()
                for handle in handles:
                    add(handle)
                add_guard(guard_handle)
                wait(-1)
                if stopping() or not context.ok():
                    return
                for pointer in ready("subscription"):
                    handle, msg_type, raw, callback, path = entries[pointer]
                    if path.failed:
                        continue
                    try:  # one message: a subscription with more is ready again at the next wait
                        taken = handle.take_message(msg_type, raw)
                        if taken is not None:
                            callback(taken[0])
                    except Exception as e:
                        if stop.is_set() or not context.ok():
                            return  # shutting down: a consequence of that (e.g. a take on a closed context)
                        path.failed = True
                        self.detach(path)  # (this thread: the wait set is rebuilt without it)
                        path.fail(e)


class ThreadedSubscriptions:
    """Subscriptions of ``node`` served by a :class:`SubscriptionThread`: its own (named
    ``name``, stopped with this path), or ``thread``, shared with other nodes of the same
    context (stopped by its owner). ``on_error`` gets a callback's exception; without it,
    the exception ends the thread."""

    def __init__(self, node: Node, name: str,
                 on_error: Callable[[BaseException], None] | None = None,
                 thread: SubscriptionThread | None = None) -> None:
        self._node = node
        self.on_error = on_error
        self._group = _TakenElsewhere()
        self._subs: list = []
        self._own = thread is None
        self._thread = SubscriptionThread(node.context, name) if thread is None else thread
        self._started = False
        self.failed = False  # a callback raised: the path ended

    def subscribe(self, msg_type, topic: str, callback: Callable[[object], None], qos: QoSProfile):
        """A subscription of the node whose messages this path takes (before :meth:`start`)."""
        if self._started:
            raise RuntimeError("subscribe before start()")
        sub = self._node.create_subscription(
            msg_type, topic, callback, qos, callback_group=self._group,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        # Out of the node's list of subscriptions, which is what every executor reads: rclpy's
        # EventsExecutor takes each subscription the node lists and ignores callback groups
        # (its C++ sets a new-message callback on each), so the group above keeps only a
        # SingleThreadedExecutor away. The path destroys it (:meth:`stop`), the node does not.
        node = self._node
        node._subscriptions.remove(sub)
        self._subs.append(sub)
        return sub

    @property
    def subscriptions(self) -> list:
        return list(self._subs)

    @property
    def is_alive(self) -> bool:
        """True while the path's messages are taken (started, not stopped, not failed)."""
        return self._started and not self.failed and self._thread.is_alive

    def start(self) -> None:
        if self._started:
            return
        self._started = True
        self._thread.attach(self)
        if self._own:
            self._thread.start()

    def ask_stop(self) -> None:
        """Ask an own thread to end, without waiting (a shared thread is its owner's to stop)."""
        if self._own:
            self._thread.ask_stop()

    def stop(self, timeout: float = STOP_WAIT) -> None:
        """Take no more messages and destroy the path's subscriptions; returns once the
        thread holds none of them (an own thread: once it has ended), or after ``timeout``
        s (a subscription still held then goes when the thread lets it go)."""
        if self._own:
            self._thread.stop(timeout)
        else:
            self._thread.detach(self, timeout)
        subs, self._subs = self._subs, []
        for sub in subs:
            sub.destroy()  # (rclpy's: once no thread holds its handle)

    def fail(self, error: BaseException) -> None:
        """A callback raised ``error`` (called in its except block): hand it to ``on_error``."""
        if self.on_error is None:
            raise error
        self.on_error(error)
