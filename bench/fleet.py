"""Many arms: the processes of the ``fleet`` benchmark part (:func:`bench.fleet_part.bench_fleet`).

    python -m bench.fleet host --arms N [--shared-physics] [--lockstep]
    python -m bench.fleet probe --arms N --window S --out FILE.json [--started FILE]

``host`` runs N simulator + gravity_compensation pairs in the namespaces /arm0 ...
/arm{N-1} (one arm: the root namespace) in one process on one SingleThreadedExecutor,
every node reading config/twor_sim.yaml (as ``ros2 launch ... arms:=N`` and
``make run ARGS="--arms N"`` configure them). Each SimulatorNode runs its own physics
thread (as simulator_node does by default), or with ``--shared-physics`` all share one
:class:`~twor_sim.sim.physics_thread.PhysicsThread` (``SimulatorNode(physics=...)``): the
lever the issue names, one thread for all arms instead of one per arm.

``probe`` measures the fleet from outside while perturbing it as little as it can: it
subscribes (best effort) to every arm's joint_states only long enough to see one message
of each arm, at the start of the window and again at its end, sleeping in between, and
writes per arm the simulated time over the wall time between the two (header stamps over
the publisher's source timestamps), the position, velocity and applied torque at the end.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from twor_sim.ros.demo import find_config
from twor_sim.ros.runtime import spin_until_shutdown


def arm_namespace(k: int, arms: int) -> str:
    """One arm: the root namespace; several: arm0 ... (as the launch file and the demo)."""
    return "" if arms == 1 else f"arm{k}"


def host(args) -> int:
    from twor_sim.ros.gravity_compensation_node import GravityCompensationNode
    from twor_sim.ros.simulator_node import SimulatorNode
    from twor_sim.sim.physics_thread import PhysicsThread

    rclpy.init(args=["--ros-args", "--params-file", str(find_config())])
    nodes = []
    physics = PhysicsThread() if args.shared_physics else None
    overrides = [Parameter("lockstep", value=True), Parameter("real_time_factor", value=0.0)] \
        if args.lockstep else []
    try:
        for k in range(args.arms):
            ns = arm_namespace(k, args.arms)
            nodes += [SimulatorNode(namespace=ns, physics=physics, parameter_overrides=overrides),
                      GravityCompensationNode(namespace=ns)]
        if physics is not None:
            physics.start()  # (its owner starts and stops it)
        executor = SingleThreadedExecutor()
        for n in nodes:
            executor.add_node(n)
        spin_until_shutdown(executor)  # (twor_sim's own: a context going down mid-wait is an exit)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for n in reversed(nodes):
            n.destroy_node()
        if physics is not None:
            physics.stop()
        rclpy.try_shutdown()
    return 0


def _one_message_per_arm(node: Node, executor, arms: int, timeout: float, answered: bool = False) -> list:
    """One joint_states message of each arm (None for an arm not heard within ``timeout``);
    with ``answered``, only messages showing a torque applied (the controller has answered)."""
    got: list = [None] * arms
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)

    def keep(k):
        def cb(msg, info):
            if got[k] is None and (not answered or any(msg.effort)):
                s = msg.header.stamp
                got[k] = {"stamp_ns": s.sec * 1_000_000_000 + s.nanosec,
                          "source_ns": info["source_timestamp"],
                          "position": list(msg.position), "velocity": list(msg.velocity),
                          "effort": list(msg.effort)}
        return cb

    topics = [f"/{arm_namespace(k, arms)}/joint_states".replace("//", "/") for k in range(arms)]
    subs = [node.create_subscription(JointState, t, keep(k), qos) for k, t in enumerate(topics)]
    deadline = time.monotonic() + timeout
    try:
        while any(g is None for g in got) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        for s in subs:
            node.destroy_subscription(s)
    return got


def probe(args) -> int:
    rclpy.init()
    node = Node("fleet_probe")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    out = {"arms": args.arms}
    try:
        first = _one_message_per_arm(node, executor, args.arms, args.wait, answered=True)
        missing = [k for k, g in enumerate(first) if g is None]
        if missing:
            out["error"] = f"arms {missing} not running with their controller within {args.wait:g} s"
            return 0
        time.sleep(args.warmup)  # the start-up of the others (discovery, first commands)
        start = _one_message_per_arm(node, executor, args.arms, 30.0)
        out["wall_start"] = time.monotonic()
        if args.started is not None:
            args.started.touch()
        time.sleep(args.window)
        end = _one_message_per_arm(node, executor, args.arms, 30.0)
        out["wall_end"] = time.monotonic()
        per_arm = []
        for k, (a, b) in enumerate(zip(start, end)):
            if a is None or b is None:
                per_arm.append({"arm": k, "error": "no message in a measuring phase"})
                continue
            wall_ns = b["source_ns"] - a["source_ns"]
            per_arm.append({"arm": k, "sim_per_wall": (b["stamp_ns"] - a["stamp_ns"]) / wall_ns,
                            "wall_s": wall_ns * 1e-9,
                            "start": a, "end": b})
        out["per_arm"] = per_arm
    except (KeyboardInterrupt, ExternalShutdownException):
        out["error"] = "interrupted"
    finally:
        args.out.write_text(json.dumps(out))
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.fleet", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    h = sub.add_parser("host", help="N simulator + controller pairs in one process")
    h.add_argument("--arms", type=int, required=True)
    h.add_argument("--shared-physics", action="store_true", help="one physics thread for all arms")
    h.add_argument("--lockstep", action="store_true", help="lockstep, real_time_factor 0 (needs lockstep)")
    p = sub.add_parser("probe", help="simulated / wall time and the pose of every arm over a window")
    p.add_argument("--arms", type=int, required=True)
    p.add_argument("--window", type=float, required=True, help="wall seconds between the two looks")
    p.add_argument("--warmup", type=float, default=3.0,
                   help="seconds after every arm was first seen with its controller's torque applied")
    p.add_argument("--wait", type=float, default=120.0, help="give up if an arm is not seen within this")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--started", type=Path, default=None, help="touch this file when the window starts")
    args = ap.parse_args(argv)
    return host(args) if args.what == "host" else probe(args)


if __name__ == "__main__":
    sys.exit(main())
