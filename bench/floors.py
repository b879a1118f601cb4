"""The floors under the node figures: the least the ROS stack itself costs, measured in the
same run so that every figure can be shown as a ratio to its floor.

    python -m bench.floors cpu                 # CPU floor: a bare rclpy JointState publisher at 100 Hz
    python -m bench.floors cpu_strict          # strict CPU floor: a sleeping thread publishing, no executor
    python -m bench.floors cpu_physics         # ... and stepping the Simulator one sample before each publish
    python -m bench.floors fast                # fast-mode floor: step the Simulator and publish, back to back
    python -m bench.floors ping --out F.json --seconds S [--warmup W]   # ping-pong floor, one side
    python -m bench.floors pong                # ... the other side (its own process)
    python -m bench.floors echo                # answers each JointState with a fixed Float64MultiArray
    python -m bench.floors pingpong --out F.json --seconds S            # both sides in one process

* ``cpu``: an rclpy timer at the simulator's default publish rate (100 Hz) publishing a
  JointState filled as the simulator fills it, spun by a SingleThreadedExecutor (or the
  ``--executor``), nothing else: what any rclpy node publishing at that rate costs here.
* ``cpu_strict``: the least a process publishing joint_states at 100 Hz can cost: one
  thread sleeping to each deadline and publishing one reused JointState (stamp and arrays
  refilled in place), no executor, no timer, nothing else woken.
* ``cpu_physics``: ``cpu_strict`` with the physics a sample needs (the
  :class:`~twor_sim.sim.simulation.Simulator`'s 10 steps at the defaults) before each
  publish: the least a node publishing a *simulated* arm's joint_states at 100 Hz can cost
  in this Python (the node beside it shows what everything else costs).
* ``fast``: one thread running :class:`~twor_sim.sim.simulation.Simulator` one sample (10 steps
  at the defaults) at a time and publishing joint_states and /clock after each, back to
  back, with no executor, no lock and no yields: what fast mode would reach if the node
  cost nothing beyond stepping and publishing.
* ``ping`` / ``pong``: the lockstep round trip with nothing else: ``ping`` publishes a
  JointState, ``pong`` answers each with a Float64MultiArray, and ``ping`` publishes the
  next one when the answer arrives (the topics and QoS of the closed loop; ping sends
  again every 0.1 s until the first answer, as the lockstep simulator does). ``ping``
  writes the round trips per wall second to ``--out`` (JSON). ``pingpong``: both nodes in
  one process on one executor. ``--answer-path``: each side takes its messages on a
  :class:`~twor_sim.ros.process.subscription_thread.ThreadedSubscriptions`
   (a wait set of that one subscription),
  as twor_sim's nodes do: the least this design can do. ``--physics``: ``ping`` also steps the
  Simulator one sample (10 steps at the defaults, the answer as its torque) before each publish
  and sends that state, as the lockstep simulator does: the least the lockstep loop itself can
  do on that path (the loop beside it shows what its nodes cost beyond). ``--started FILE``: ``ping``
  touches it when its measured window starts (after the warm-up), so that the bench can
  sample the answerer's CPU over the same window.
* ``echo``: the least a controller can do per answer: ``pong`` answering every JointState
  with one fixed Float64MultiArray (the same message object each time), the bar beside
  which the controllers' cost per answer is reported.

``--executor single|events`` picks the executor: rclpy's ``SingleThreadedExecutor`` (the
default) or ``rclpy.experimental.EventsExecutor`` (rclpy's C++ executor, which takes each
message from the middleware's on-new-message callback instead of rebuilding a wait set per
wake-up), so that each floor is measured on both. ``fast``, ``cpu_strict`` and
``cpu_physics`` spin no executor by default; with ``--executor`` their loop runs in a thread
of its own while that executor spins the (otherwise idle) node in the main thread, as the
simulator's physics thread runs beside its executor.

Every process exits cleanly on SIGINT / SIGTERM.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path

import rclpy
from builtin_interfaces.msg import Time
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from twor_sim.ros.process.runtime import DEFAULT_QOS, EXECUTORS, make_executor, spin_until_shutdown
from twor_sim.ros.process.subscription_thread import ThreadedSubscriptions
from twor_sim.sim.simulation import SimConfig, Simulator

PUBLISH_RATE = 100.0  # the simulator's default
SAMPLE_STEPS = 10  # physics_rate 1000 / publish_rate 100: steps per sample
NAMES = ["joint1", "joint2"]


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _fill(msg: JointState, sim: Simulator, ns: int) -> None:
    msg.header.stamp = _stamp(ns)
    msg.position = list(sim.positions)
    msg.velocity = list(sim.velocities)
    msg.effort = list(sim.last_applied_effort)


class CpuFloor(Node):
    def __init__(self) -> None:
        super().__init__("cpu_floor")
        self.sim = Simulator(SimConfig())
        self.msg = JointState(name=NAMES)
        self.pub = self.create_publisher(JointState, "joint_states", DEFAULT_QOS)
        self.create_timer(1.0 / PUBLISH_RATE, self.tick)

    def tick(self) -> None:
        _fill(self.msg, self.sim, self.get_clock().now().nanoseconds)
        self.pub.publish(self.msg)


def cpu_strict_floor(node: Node, physics: bool = False) -> None:
    """Publish a reused JointState at 100 Hz from this thread, sleeping to each deadline,
    until the context shuts down (Ctrl-C); with ``physics``, a sample's steps of the
    Simulator (10 at the defaults) before each publish."""
    sim = Simulator(SimConfig())
    steps = SAMPLE_STEPS if physics else 0
    msg = JointState(name=NAMES, position=[0.0, 0.0], velocity=[0.0, 0.0], effort=[0.0, 0.0])
    pub = node.create_publisher(JointState, "joint_states", DEFAULT_QOS)
    period = int(1e9 / PUBLISH_RATE)
    ok, now_ns, stamp = node.context.ok, time.monotonic_ns, msg.header.stamp
    deadline = now_ns()
    while ok():
        deadline += period
        delay = deadline - now_ns()
        if delay > 0:
            time.sleep(delay * 1e-9)
        if steps:
            sim.step(steps)
        ns = time.time_ns()
        stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)
        msg.position[0], msg.position[1] = sim.positions
        msg.velocity[0], msg.velocity[1] = sim.velocities
        msg.effort[0], msg.effort[1] = sim.last_applied_effort
        pub.publish(msg)


def fast_floor(node: Node) -> None:
    """Step and publish back to back until the context shuts down (Ctrl-C)."""
    sim = Simulator(SimConfig(command_timeout=0.0))
    msg, clock = JointState(name=NAMES), Clock()
    js = node.create_publisher(JointState, "joint_states", DEFAULT_QOS)
    ck = node.create_publisher(Clock, "/clock", DEFAULT_QOS)
    ok = node.context.ok
    while ok():
        sim.step(SAMPLE_STEPS)
        _fill(msg, sim, sim.time_ns)
        js.publish(msg)
        clock.clock = msg.header.stamp
        ck.publish(clock)


class _Floor(Node):
    """A floor node whose one subscription is on the executor, or (``answer_path``) on a
    ``ThreadedSubscriptions`` of its own, as twor_sim's nodes take theirs."""

    def __init__(self, name: str, answer_path: bool = False, **kwargs) -> None:
        super().__init__(name, **kwargs)
        self.path = ThreadedSubscriptions(self, "floor_answers") if answer_path else None

    def subscribe(self, msg_type, topic: str, callback) -> None:
        if self.path is None:
            self.create_subscription(msg_type, topic, callback, DEFAULT_QOS)
        else:
            self.path.subscribe(msg_type, topic, callback, DEFAULT_QOS)
            self.path.start()

    def destroy_node(self) -> None:
        if self.path is not None:
            self.path.stop()
        super().destroy_node()


class Ping(_Floor):
    """Publishes the next JointState as soon as the answer to the last one arrives."""

    def __init__(self, physics: bool = False, **kwargs) -> None:
        super().__init__("ping_floor", **kwargs)
        self.sim = Simulator(SimConfig(command_timeout=0.0)) if physics else None
        self.k = 0
        self.answers = 0
        self.first_answer: float | None = None
        self.msg = JointState(name=NAMES, position=[0.0, 0.0], velocity=[0.0, 0.0], effort=[0.0, 0.0])
        self.pub = self.create_publisher(JointState, "joint_states", DEFAULT_QOS)
        self.kick = self.create_timer(0.1, self.send)  # until the first answer (matching takes a moment)
        self.subscribe(Float64MultiArray, "effort_commands", self.on_answer)

    def send(self) -> None:
        self.msg.header.stamp = _stamp(self.k * 10_000_000)
        self.pub.publish(self.msg)

    def on_answer(self, msg: Float64MultiArray) -> None:
        if self.first_answer is None:
            self.first_answer = time.monotonic()
            self.kick.cancel()
        self.answers += 1
        self.k += 1
        sim = self.sim
        if sim is not None:
            sim.set_command(msg.data)
            sim.step(SAMPLE_STEPS)
            m = self.msg
            m.position[0], m.position[1] = sim.positions
            m.velocity[0], m.velocity[1] = sim.velocities
            m.effort[0], m.effort[1] = sim.last_applied_effort
        self.send()


class Pong(_Floor):
    """Answers every JointState with one Float64MultiArray at once."""

    def __init__(self, **kwargs) -> None:
        super().__init__("pong_floor", **kwargs)
        self.out = Float64MultiArray(data=[0.0, 0.0])
        self.pub = self.create_publisher(Float64MultiArray, "effort_commands", DEFAULT_QOS)
        self.subscribe(JointState, "joint_states", self.on_state)

    def on_state(self, msg: JointState) -> None:
        self.out.data = [msg.position[0], msg.position[1]]
        self.pub.publish(self.out)


class Echo(Node):
    """Answers every JointState with the same fixed Float64MultiArray."""

    def __init__(self, **kwargs) -> None:
        super().__init__("echo_floor", **kwargs)
        self.out = Float64MultiArray(data=[0.0, 0.0])
        self.pub = self.create_publisher(Float64MultiArray, "effort_commands", DEFAULT_QOS)
        self.create_subscription(JointState, "joint_states", lambda _msg: self.pub.publish(self.out),
                                 DEFAULT_QOS)


def _until_shutdown(loop) -> None:
    """``loop()``, a context shutting down under it being its end."""
    try:
        loop()
    except Exception:
        if rclpy.ok():
            raise


def _measure_ping(executor, ping: Ping, seconds: float, warmup: float, wait: float,
                  started: Path | None = None) -> dict:
    start = time.monotonic()
    while ping.first_answer is None:
        if time.monotonic() - start > wait:
            raise SystemExit(f"no answer from pong within {wait:g} s")
        executor.spin_once(timeout_sec=0.05)
    t_end = ping.first_answer + warmup
    while time.monotonic() < t_end:
        executor.spin_once(timeout_sec=0.05)
    a0, t0 = ping.answers, time.monotonic()
    if started is not None:
        started.touch()
    while time.monotonic() - t0 < seconds:
        executor.spin_once(timeout_sec=0.05)
    wall = time.monotonic() - t0
    return {"round_trips": ping.answers - a0, "seconds": wall,
            "round_trips_per_s": (ping.answers - a0) / wall}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.floors", description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("cpu", "cpu_strict", "cpu_physics", "fast", "ping", "pong", "echo",
                                     "pingpong"))
    ap.add_argument("--out", type=Path, help="ping / pingpong: JSON file for the result")
    ap.add_argument("--seconds", type=float, default=10.0, help="ping / pingpong: seconds measured")
    ap.add_argument("--warmup", type=float, default=2.0,
                    help="ping / pingpong: seconds after the first answer")
    ap.add_argument("--wait", type=float, default=30.0, help="ping / pingpong: give up without an answer")
    ap.add_argument("--answer-path", action="store_true",
                    help="ping / pong / pingpong: take the messages on a thread, not the executor")
    ap.add_argument("--physics", action="store_true",
                    help="ping: step the Simulator one sample before each publish (the lockstep's physics)")
    ap.add_argument("--started", type=Path, default=None,
                    help="ping / pingpong: touch this file when the measured window starts")
    ap.add_argument("--executor", choices=EXECUTORS, default=None,
                    help="the executor that spins the node(s): SingleThreadedExecutor (single, the default "
                         "of cpu / ping / pong / echo / pingpong) or rclpy.experimental.EventsExecutor "
                         "(events); fast / cpu_strict / cpu_physics have none unless given one (then their "
                         "loop runs in a thread of its own while the executor spins the node in the main "
                         "thread, as the simulator runs)")
    args = ap.parse_args(argv)
    rclpy.init()
    executor = make_executor(args.executor or "single")
    nodes = []
    try:
        if args.what in ("fast", "cpu_strict", "cpu_physics"):
            nodes.append(Node(f"{args.what}_floor"))
            if args.what == "fast":
                loop = lambda: fast_floor(nodes[0])  # noqa: E731
            else:
                loop = lambda: cpu_strict_floor(nodes[0], physics=args.what == "cpu_physics")  # noqa: E731
            if args.executor is None:
                loop()  # (no executor at all: the loop in the main thread)
                return 0
            # as the node runs: the loop in a thread of its own, the executor in the main thread
            worker = threading.Thread(target=_until_shutdown, args=(loop,), name="floor_loop", daemon=True)
            executor.add_node(nodes[0])
            worker.start()
            spin_until_shutdown(executor)
            rclpy.try_shutdown()  # (ends the loop's ok())
            worker.join(5.0)
            return 0
        if args.what == "cpu":
            nodes.append(CpuFloor())
        if args.what in ("pong", "pingpong"):
            nodes.append(Pong(answer_path=args.answer_path))
        if args.what == "echo":
            nodes.append(Echo())
        if args.what in ("ping", "pingpong"):
            nodes.append(Ping(answer_path=args.answer_path, physics=args.physics))
        for n in nodes:
            executor.add_node(n)
        if args.what in ("ping", "pingpong"):
            result = _measure_ping(executor, nodes[-1], args.seconds, args.warmup, args.wait, args.started)
            args.out.write_text(json.dumps(result))
            return 0
        spin_until_shutdown(executor)  # (twor_sim's own: a context going down mid-wait is an exit)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()  # (first: an EventsExecutor holds callbacks on the nodes' entities)
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
