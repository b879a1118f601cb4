"""What the node tests listen with: one small recorder per kind of topic, instead of a
recorder class per test file.

* :class:`Messages`: every message of one topic, in order of arrival (``messages``).
* :class:`JointStates`: the same for a JointState topic, and by stamp (``samples``: a copy
  republished with the same stamp and values collapses into its sample; ``replaced``: stamps
  that came again with other values, as a lockstep reset's state does), with the views the
  tests need (:meth:`~JointStates.indexed` by sample, :meth:`~JointStates.arrays`).
* :class:`Commands`: ``effort_commands`` (or any Float64MultiArray topic) as tuples.
* :func:`wait_for`: spin until a condition, failing at once if a process it depends on exits.

The subscriptions are reliable and deep (:data:`RECORD_QOS`), so that a fast publisher
loses nothing; callbacks run in the executor the node is spun by. For a user's controller
against the simulated arm, the kit's ``Arm`` records for itself (``arm.trajectory``).
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import spin_until

#: Reliable and deep enough for as-fast-as-possible runs.
RECORD_QOS_DEPTH = 5000


def record_qos():
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=RECORD_QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)


def stamp_ns(msg) -> int:
    """A message's ``header.stamp`` in integer nanoseconds (exact)."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class Messages:
    """Every ``msg_type`` message on ``topic`` that ``node`` receives, in order: ``messages``."""

    def __init__(self, node, msg_type, topic: str, qos=None) -> None:
        self.messages: list = []
        self.subscription = node.create_subscription(msg_type, topic, self._on, qos or record_qos())

    def _on(self, msg) -> None:
        self.messages.append(msg)

    def __len__(self) -> int:
        return len(self.messages)


class JointStates(Messages):
    """A JointState topic: ``messages`` in order, and by stamp ``samples`` {stamp ns:
    (position, velocity, effort)}, ``order`` (stamps in order of first arrival) and
    ``replaced`` (stamps whose sample came again with other values)."""

    def __init__(self, node, topic: str = "joint_states", qos=None) -> None:
        from sensor_msgs.msg import JointState

        self.samples: dict[int, tuple] = {}
        self.order: list[int] = []
        self.replaced: list[int] = []
        super().__init__(node, JointState, topic, qos)

    def _on(self, msg) -> None:
        ns = stamp_ns(msg)
        row = (tuple(msg.position), tuple(msg.velocity), tuple(msg.effort))
        if ns not in self.samples:
            self.order.append(ns)
        elif self.samples[ns] != row:
            self.replaced.append(ns)
        self.samples[ns] = row
        super()._on(msg)

    def last_ns(self) -> int:
        """The stamp of the latest new sample (-1: none yet)."""
        return self.order[-1] if self.order else -1

    def indexed(self, period_ns: int, start_ns: int = 0) -> dict[int, tuple]:
        """{sample index k: (θ, θ̇, τ)}, k = (stamp − ``start_ns``) / ``period_ns``; every
        stamp must lie on that grid."""
        out = {}
        for ns, row in self.samples.items():
            k, r = divmod(ns - start_ns, period_ns)
            assert r == 0, f"stamp {ns} is not on a sample boundary"
            out[k] = row
        return out

    def arrays(self):
        """(stamps in integer ns, θ, θ̇, applied τ) of every message so far, in order of
        arrival (copies included), as numpy arrays (the stamps exact: float64 would round)."""
        msgs = list(self.messages)
        stamps = np.array([stamp_ns(m) for m in msgs], dtype=np.int64)
        a = np.array([(*m.position, *m.velocity, *m.effort) for m in msgs], dtype=float).reshape(-1, 6)
        return stamps, a[:, 0:2], a[:, 2:4], a[:, 4:6]


class Commands(Messages):
    """A Float64MultiArray topic (``effort_commands`` by default): ``commands``, each
    message's ``data`` as a tuple, in order."""

    def __init__(self, node, topic: str = "effort_commands", qos=None) -> None:
        from std_msgs.msg import Float64MultiArray

        self.commands: list[tuple[float, ...]] = []
        super().__init__(node, Float64MultiArray, topic, qos)

    def _on(self, msg) -> None:
        self.commands.append(tuple(msg.data))
        super()._on(msg)


def wait_for(executor, predicate, timeout: float, what: str, alive=()) -> None:
    """Spin ``executor`` until ``predicate()``, with a deadline; fail at once, with its
    stderr, if a process in ``alive`` (``subprocess.Popen``) exits meanwhile."""

    def check():
        for proc in alive:
            if proc.poll() is not None:
                _, err = proc.communicate()
                pytest.fail(f"{proc.args[0]} exited ({proc.returncode}) while waiting for {what}:\n{err}")
        return predicate()

    spin_until(executor, check, timeout=timeout, what=what)
