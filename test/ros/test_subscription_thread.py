"""Threaded subscriptions (twor_sim.ros.process.subscription_thread): a node's hot subscriptions
taken by a thread,
its own or one shared by several nodes (fleet_node's), never by the executor.

Checked with plain rclpy nodes on the test's own context: every message reaches its
callback in the subscription thread (none through the executor, which is never spun here); one
shared thread serves every node attached to it; a stopped path holds no subscription (its
node goes at once and the graph shows no subscriber left); a callback that raises ends its
own path only (on_error gets the exception), and the thread serves the others on; a burst,
and messages queued before the thread starts, all arrive in order.
"""

from __future__ import annotations

import threading

import pytest
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

from conftest import wait_until

pytestmark = pytest.mark.ros

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class _Hosted:
    """A node with one subscription thread on ``topic``, recording (value, thread name) per message."""

    def __init__(self, context, name: str, topic: str, thread=None, fail_on: float | None = None) -> None:
        from twor_sim.ros.process.subscription_thread import ThreadedSubscriptions

        self.node = Node(name, context=context)
        self.got: list[tuple[float, str]] = []
        self.errors: list[BaseException] = []
        self.fail_on = fail_on
        self.path = ThreadedSubscriptions(self.node, f"own_{name}", on_error=self.errors.append,
                                          thread=thread)
        self.path.subscribe(Float64MultiArray, topic, self._on, QOS)
        self.path.start()

    def _on(self, msg) -> None:
        if self.fail_on is not None and msg.data[0] == self.fail_on:
            raise RuntimeError(f"refused {self.fail_on}")
        self.got.append((msg.data[0], threading.current_thread().name))


@pytest.fixture
def talker(ros_context):
    node = Node("answer_path_talker", context=ros_context)
    pubs = {}

    def send(topic: str, value: float, subscribers: int = 1) -> None:
        if topic not in pubs:
            pubs[topic] = node.create_publisher(Float64MultiArray, topic, QOS)
        pub = pubs[topic]
        wait_until(lambda: pub.get_subscription_count() >= subscribers, 10.0, f"a subscriber of {topic}")
        pub.publish(Float64MultiArray(data=[value]))

    send.pubs = pubs
    yield send
    node.destroy_node()


@pytest.fixture
def shared(ros_context):
    from twor_sim.ros.process.subscription_thread import SubscriptionThread

    thread = SubscriptionThread(ros_context, "shared_answers")
    thread.start()
    yield thread
    thread.stop()


def _threads(name: str) -> int:
    return sum(t.name == name for t in threading.enumerate())


def test_a_path_of_its_own_takes_every_message_in_its_own_thread(ros_context, talker):
    a = _Hosted(ros_context, "alone", "alone_in")
    for v in (1.0, 2.0, 3.0):
        talker("alone_in", v)
    wait_until(lambda: len(a.got) == 3, 10.0, "three messages")
    assert a.got == [(1.0, "own_alone"), (2.0, "own_alone"), (3.0, "own_alone")]
    a.path.stop()
    assert not a.path.is_alive and _threads("own_alone") == 0
    a.node.destroy_node()


def test_a_burst_and_the_messages_before_the_start_all_arrive_in_order(ros_context, talker):
    """Eight published back to back, the first three before the thread starts (they wait in the
    subscription's queue of 10): every one is taken, in order, none twice."""
    from twor_sim.ros.process.subscription_thread import ThreadedSubscriptions

    node, got = Node("burst", context=ros_context), []
    path = ThreadedSubscriptions(node, "own_burst")
    path.subscribe(Float64MultiArray, "burst_in", lambda msg: got.append(msg.data[0]), QOS)
    for v in range(8):
        talker("burst_in", float(v))
        if v == 2:
            path.start()
    wait_until(lambda: len(got) >= 8, 10.0, "eight messages")
    assert got == [float(v) for v in range(8)] and path.is_alive
    path.stop()
    node.destroy_node()


def test_one_shared_thread_serves_every_node_attached(ros_context, talker, shared):
    hosted = [_Hosted(ros_context, f"hosted{k}", f"in{k}", thread=shared) for k in range(3)]
    for k in range(3):
        for v in range(4):
            talker(f"in{k}", 10.0 * k + v)
    wait_until(lambda: all(len(h.got) == 4 for h in hosted), 10.0, "four messages per node")
    for k, h in enumerate(hosted):
        assert h.got == [(10.0 * k + v, "shared_answers") for v in range(4)]
        assert h.path.is_alive
    assert _threads("shared_answers") == 1
    assert not any(_threads(f"own_hosted{k}") for k in range(3))  # no thread per node
    for h in hosted:
        h.path.stop()
        h.node.destroy_node()


def test_a_stopped_path_holds_nothing_and_the_others_go_on(ros_context, talker, shared):
    a = _Hosted(ros_context, "goes", "goes_in", thread=shared)
    b = _Hosted(ros_context, "stays", "stays_in", thread=shared)
    talker("goes_in", 1.0)
    wait_until(lambda: len(a.got) == 1, 10.0, "a's first message")
    a.path.stop()  # returns once the thread holds none of a's subscriptions
    a.node.destroy_node()  # so the subscription goes now, not when the thread lets it go
    wait_until(lambda: talker.pubs["goes_in"].get_subscription_count() == 0, 10.0,
               "a's subscription to leave the graph")
    talker("stays_in", 2.0)
    wait_until(lambda: len(b.got) == 1, 10.0, "b's message after a left")
    assert b.got == [(2.0, "shared_answers")] and a.got == [(1.0, "shared_answers")]
    b.path.stop()
    b.node.destroy_node()


def test_a_failing_callback_ends_its_own_path_only(ros_context, talker, shared):
    bad = _Hosted(ros_context, "bad", "bad_in", thread=shared, fail_on=2.0)
    good = _Hosted(ros_context, "good", "good_in", thread=shared)
    talker("bad_in", 1.0)
    talker("bad_in", 2.0)
    wait_until(lambda: bad.errors, 10.0, "the failing callback's error")
    assert [str(e) for e in bad.errors] == ["refused 2.0"]
    assert not bad.path.is_alive and good.path.is_alive and shared.is_alive
    talker("bad_in", 3.0)
    talker("good_in", 4.0)
    wait_until(lambda: len(good.got) == 1, 10.0, "the other path's message")
    assert bad.got == [(1.0, "shared_answers")]  # 3.0 not taken: that path has ended
    for h in (bad, good):
        h.path.stop()
        h.node.destroy_node()


def test_stopping_the_shared_thread_ends_it_and_every_path(ros_context, talker, shared):
    hosted = [_Hosted(ros_context, f"stop{k}", f"stop_in{k}", thread=shared) for k in range(2)]
    talker("stop_in0", 1.0)
    wait_until(lambda: len(hosted[0].got) == 1, 10.0, "a message before the stop")
    shared.stop()
    assert not shared.is_alive and _threads("shared_answers") == 0
    for h in hosted:
        assert not h.path.is_alive
        h.path.stop()  # (returns at once: nothing to wait for)
        h.node.destroy_node()


@pytest.mark.parametrize("executor", ["single", "events"])
def test_no_executor_spinning_the_node_takes_a_message_of_the_path(ros_context, talker, executor):
    """rclpy's EventsExecutor ignores callback groups and takes every subscription the node
    lists: the path's must not be listed, so that every message still reaches the path's
    thread while either executor spins the node (a service call needs it spun)."""
    from twor_sim.ros.process.runtime import make_executor

    a = _Hosted(ros_context, f"spun_{executor}", f"spun_in_{executor}")
    ex_taken = lambda: any(name != f"own_spun_{executor}" for _v, name in a.got)  # noqa: E731
    ex = make_executor(executor, context=ros_context)
    ex.add_node(a.node)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.05)

    spinner = threading.Thread(target=spin, name="the_executor", daemon=True)
    spinner.start()
    try:
        for v in range(20):  # one at a time (a keep-last queue of 10 could drop a burst)
            talker(f"spun_in_{executor}", float(v))
            wait_until(lambda n=v + 1: len(a.got) == n or ex_taken(), 10.0, f"message {v}")
        assert a.got == [(float(v), f"own_spun_{executor}") for v in range(20)]
    finally:
        stop.set()
        spinner.join(5.0)
        a.path.stop()
        ex.shutdown()
        a.node.destroy_node()
    assert not list(a.node.subscriptions)
