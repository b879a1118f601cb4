"""The answer path: a node's few hot subscriptions served by a thread of their own.

rclpy's executor rebuilds its wait set on every wake-up from every entity of a node (the
parameter services, the node's services and timers, each publisher's and subscription's
QoS event handlers) and takes messages through its task machinery; for a node whose job
is to answer one message with another (the simulator in lockstep: command in, next
sample out; a controller: JointState in, command out) that is most of the round trip.
An :class:`AnswerPath` waits on exactly its subscriptions (and one guard condition to stop
it) in an rclpy wait set built once, takes each message and calls its callback in its own
thread; everything else of the node (parameters, services, timers, other topics) stays on
the executor the node is spun by. Its subscriptions belong to a callback group no executor
runs, so the executor never waits on them.

Callbacks run in the answer path's thread, concurrently with the executor's: they share
state with the node's other callbacks under the node's own lock. The path starts with
:meth:`start` and stops with :meth:`stop` (one of the node's registered first stops,
:func:`~twor_sim.ros.runtime.register_stop`, and in its ``destroy_node``: before the node's
entities go; :meth:`ask_stop` only asks, so that many paths wind down together); it also
ends when the context shuts down. An exception from a callback that is not a shutdown is
handed to ``on_error`` and ends the path.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from contextlib import ExitStack

from rclpy.callback_groups import CallbackGroup
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile

from ..sim.physics_thread import STOP_WAIT

__all__ = ["AnswerPath", "NO_PUBLISHER_EVENTS"]

#: For ``create_publisher(event_callbacks=...)``: no QoS event handlers (rclpy makes an
#: incompatible-QoS and an incompatible-type handler per publisher by default, each one more
#: entity in every executor wait set).
NO_PUBLISHER_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)


class _TakenElsewhere(CallbackGroup):
    """A callback group no executor runs (nor waits on): the answer path takes its entities."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


class AnswerPath:
    """Subscriptions of ``node`` served by one thread of their own (named ``name``)."""

    def __init__(self, node: Node, name: str,
                 on_error: Callable[[BaseException], None] | None = None) -> None:
        self._node = node
        self._name = name
        self._on_error = on_error
        self._group = _TakenElsewhere()
        self._subs: list = []
        self._stop = threading.Event()
        self._guard: GuardCondition | None = None
        self._thread: threading.Thread | None = None

    def subscribe(self, msg_type, topic: str, callback: Callable[[object], None], qos: QoSProfile):
        """A subscription of the node whose messages this path takes (before :meth:`start`)."""
        if self._thread is not None:
            raise RuntimeError("subscribe before start()")
        sub = self._node.create_subscription(
            msg_type, topic, callback, qos, callback_group=self._group,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        self._subs.append(sub)
        return sub

    @property
    def is_alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        if self._thread is not None:
            return
        context = self._node.context
        self._guard = GuardCondition(None, None, context=context)
        context.on_shutdown(self._wake)
        self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
        self._thread.start()

    def _wake(self) -> None:
        guard = self._guard
        if guard is not None:
            try:
                guard.trigger()
            except Exception:  # already destroyed (stopped): nothing to wake
                pass

    def ask_stop(self) -> None:
        """Ask the thread to end, without waiting (see :meth:`stop`): it ends once the
        callback in flight, if any, returns."""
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

    def _run(self) -> None:
        context, stop, guard = self._node.context, self._stop, self._guard
        try:
            with ExitStack() as held:  # the handles stay valid while the thread waits on them
                held.enter_context(context.handle)
                held.enter_context(guard.handle)
                entries = []
                for sub in self._subs:
                    held.enter_context(sub.handle)
                    entries.append((sub.handle.pointer, sub.handle, sub.msg_type, sub.raw, sub.callback))
                wait_set = _rclpy.WaitSet(len(entries), 1, 0, 0, 0, 0, context.handle)
                while not stop.is_set():
                    wait_set.clear_entities()
                    for _, handle, _, _, _ in entries:
                        wait_set.add_subscription(handle)
                    wait_set.add_guard_condition(guard.handle)
                    wait_set.wait(-1)
                    if stop.is_set() or not context.ok():
                        return
                    ready = wait_set.get_ready_entities("subscription")
                    for pointer, handle, msg_type, raw, callback in entries:
                        if pointer in ready:
                            while (taken := handle.take_message(msg_type, raw)) is not None:
                                callback(taken[0])
        except Exception as e:
            if stop.is_set() or not context.ok():
                return  # shutting down: a consequence of that (e.g. a take on a closed context)
            if self._on_error is None:
                raise
            self._on_error(e)
