"""Nodes spun by one executor in a background thread, for a test's (or a tool's) thread to
drive them meanwhile. A callback that raises stops the spinning; the exception is kept
(:attr:`Spinner.error`) and handed to ``on_error``. The executor is the executables' own
(:func:`~twor_sim.ros.process.runtime.make_executor`: ``SingleThreadedExecutor``, or rclpy's
``EventsExecutor`` with ``TWOR_SIM_EXECUTOR=events``), unless ``executor`` names one.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

__all__ = ["Spinner"]

#: Wall seconds ``close`` waits for the spinning thread to stop.
JOIN_TIMEOUT = 10.0


class Spinner:
    """An executor on ``context`` (``executor``: ``"single"`` or ``"events"``; None: as
    ``TWOR_SIM_EXECUTOR`` says) and, once :meth:`start` is called, a daemon thread spinning
    it (``spin_once`` every 50 ms at most, so that it notices a stop)."""

    def __init__(self, context, on_error: Callable[[BaseException], None] = lambda e: None,
                 name: str = "twor_sim_executor", executor: str | None = None) -> None:
        from ..ros.process.runtime import make_executor

        self._context, self._on_error, self._name = context, on_error, name
        self.executor = make_executor(executor, context=context)
        self.nodes: list[Node] = []
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def add_node(self, node: Node) -> None:
        self.nodes.append(node)
        self.executor.add_node(node)

    def start(self) -> None:
        self._thread = threading.Thread(target=self._spin, name=self._name, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except ExternalShutdownException:
                break
            except BaseException as e:  # a callback raised: stop, for the driving thread to raise it
                if not self._stop.is_set() and self._context.ok():
                    self.error = e
                    self._on_error(e)
                break

    def close(self) -> list[Exception]:
        """Stop spinning, destroy the nodes (newest first) and the executor; the errors met."""
        from ..ros.process.runtime import attempt, stop_threads

        errors: list[Exception] = []
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=JOIN_TIMEOUT)
            if self._thread.is_alive():
                errors.append(RuntimeError(f"the executor thread did not stop within {JOIN_TIMEOUT:g} s"))
        attempt(errors, stop_threads, list(reversed(self.nodes)))  # the runtime's stop order: physics first
        attempt(errors, self.executor.shutdown)  # (before the nodes go: EventsExecutor holds their entities)
        for node in reversed(self.nodes):
            attempt(errors, self.executor.remove_node, node)
            attempt(errors, node.destroy_node)
        self.nodes = []
        return errors
