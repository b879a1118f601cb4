"""Many arms: the processes of the ``fleet`` benchmark part (:func:`bench.fleet_part.bench_fleet`).

    python -m bench.fleet host --arms N [--shared-physics] [--lockstep]
    python -m bench.fleet probe --arms N --window S --out FILE.json [--started FILE] [--namespaced]
    python -m bench.fleet lockstep --arms 16 --seconds 5 --out FILE.json
    python -m bench.fleet startup --arms 32 --out FILE.json

``host`` runs N simulator + gravity_compensation pairs in the namespaces /arm0 ...
/arm{N-1} (one arm: the root namespace) in one process on one SingleThreadedExecutor,
every node reading config/twor_sim.yaml (as ``ros2 launch ... arms:=N`` and
``make run ARGS="--arms N"`` configure them). Each SimulatorNode runs its own physics
thread (as simulator_node does by default), or with ``--shared-physics`` all share one
:class:`~twor_sim.sim.physics_thread.PhysicsThread` (``SimulatorNode(physics=...)``): the
lever that matters, one thread for all arms instead of one per arm.

``probe`` measures the fleet from outside while perturbing it as little as it can: it
subscribes (best effort) to every arm's joint_states only long enough to see one message
of each arm, at the start of the window and again at its end, sleeping in between, and
writes per arm the simulated time over the wall time between the two (header stamps over
the publisher's source timestamps), the position, velocity and applied torque at the end.

``lockstep`` runs N arms of one ``fleet_node`` in lockstep as fast as possible and one arm
alone (simulator_node + gravity_compensation_node) on the same moving PD + G loop, records
every sample, and compares them by simulated time, bit for bit; with the simulated seconds
per wall second of both. ``startup`` times a ``fleet_node`` of N arms from its start to
every arm's first sample, and to every arm running with its controller's torque.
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
from twor_sim.ros.process.runtime import spin_until_shutdown


def arm_namespace(k: int, arms: int, namespaced: bool = False) -> str:
    """One arm: the root namespace; several: arm0 ... (as the launch file and the demo);
    ``namespaced`` (fleet_node): always arm0 ..."""
    return "" if arms == 1 and not namespaced else f"arm{k}"


def split(arms: int, processes: int) -> list:
    """(first_arm, arms) of each of ``processes`` fleet processes, as the launch file splits."""
    size, extra = divmod(arms, processes)
    out, first = [], 0
    for i in range(min(processes, arms)):
        n = size + (i < extra)
        out.append((first, n))
        first += n
    return out


def fleet_node_argv(config: str, arms: int, first_arm: int = 0, name: str = "fleet", extra=()) -> list:
    """The interpreter arguments running ``fleet_node`` (its module) as ``ros2 run`` would."""
    return ["-m", "twor_sim.ros.fleet_node", "--ros-args", "-r", f"__node:={name}", "--params-file", config,
            "-p", f"arms:={arms}", "-p", f"first_arm:={first_arm}", *extra]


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


def _one_message_per_arm(node: Node, executor, arms: int, timeout: float, answered: bool = False,
                         namespaced: bool = False) -> list:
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

    topics = [f"/{arm_namespace(k, arms, namespaced)}/joint_states".replace("//", "/") for k in range(arms)]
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
        first = _one_message_per_arm(node, executor, args.arms, args.wait, answered=True,
                                     namespaced=args.namespaced)
        missing = [k for k, g in enumerate(first) if g is None]
        if missing:
            out["error"] = f"arms {missing} not running with their controller within {args.wait:g} s"
            return 0
        time.sleep(args.warmup)  # the start-up of the others (discovery, first commands)
        start = _one_message_per_arm(node, executor, args.arms, 30.0, namespaced=args.namespaced)
        out["wall_start"] = time.monotonic()
        if args.started is not None:
            args.started.touch()
        time.sleep(args.window)
        end = _one_message_per_arm(node, executor, args.arms, 30.0, namespaced=args.namespaced)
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


# ---------------------------------------------------------------- fleet_node processes
#: The moving closed loop of the lockstep comparison (test/ros/test_lockstep.py's): PD + G
#: towards TARGET, so that samples differ from each other (a held arm would be constant).
LOCKSTEP_LOOP = {"kp": [150.0, 100.0], "kd": [40.0, 10.0], "target_positions": [0.8, 0.2]}


def _params_file(path: Path, sections: dict) -> Path:
    import yaml

    path.write_text(yaml.safe_dump({k: {"ros__parameters": v} for k, v in sections.items()}))
    return path


def _popen(argv: list, log: Path):
    """A Python child with the benchmark's environment (bench.procs.ros_env), output in ``log``."""
    import subprocess

    from bench.procs import REPO, ros_env

    with open(log, "w") as out:
        return subprocess.Popen([sys.executable, *argv], env=ros_env(), cwd=REPO, stdin=subprocess.DEVNULL,
                                stdout=out, stderr=subprocess.STDOUT)


def _stop(proc, grace: float = 20.0) -> int:
    import signal
    import subprocess

    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(grace)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5.0)
    return proc.returncode


def _record(node, executor, topics: list, until, timeout: float, on_first=None) -> list:
    """Every sample of each topic, {stamp_ns: (position, velocity, effort, wall time)}, spun
    until ``until(records)`` or ``timeout``; ``on_first()`` is called once every topic has
    given a sample (e.g. to start the controller of a lockstep simulator, whose first
    sample waits, republished, until answered)."""
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    records = [{} for _ in topics]

    def keep(k):
        def cb(m):
            s = m.header.stamp
            records[k][s.sec * 1_000_000_000 + s.nanosec] = (tuple(m.position), tuple(m.velocity),
                                                              tuple(m.effort), time.monotonic())
        return cb

    subs = [node.create_subscription(JointState, t, keep(k), qos) for k, t in enumerate(topics)]
    deadline = time.monotonic() + timeout
    try:
        while not until(records) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            if on_first is not None and all(records):
                on_first()
                on_first = None
    finally:
        for sub in subs:
            node.destroy_subscription(sub)
    return records


def lockstep(args) -> int:
    """N arms of one fleet_node in lockstep as fast as possible, against one arm alone
    (simulator_node + gravity_compensation_node, as separate processes) on the same moving
    loop: every sample of every arm must equal the lone arm's of the same simulated time,
    bit for bit; aggregate simulated seconds per wall second beside the lone arm's."""
    import tempfile

    config = str(find_config())
    span_ns = round(args.seconds * 1e9)
    rclpy.init()
    node = Node("fleet_lockstep_recorder")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    out = {"arms": args.arms, "simulated_seconds": args.seconds}

    def reached(records):
        return all(r and max(r) - min(r) >= span_ns for r in records)

    def rate(records):
        """(simulated s per wall s of the slowest arm, aggregate of all arms, samples)."""
        walls = [max(v[3] for v in r.values()) - min(v[3] for v in r.values()) for r in records]
        sims = [(max(r) - min(r)) * 1e-9 for r in records]
        total_wall = (max(max(v[3] for v in r.values()) for r in records)
                      - min(min(v[3] for v in r.values()) for r in records))
        return min(s / w for s, w in zip(sims, walls)), sum(sims) / total_wall

    try:
        with tempfile.TemporaryDirectory(prefix="twor_fleet_lockstep_") as tmp:
            tmp = Path(tmp)
            params = str(_params_file(tmp / "lockstep.yaml", {
                # publish_clock: stamps are simulated time itself (0 at the start), the same for all
                "/**/simulator": {"lockstep": True, "real_time_factor": 0.0, "lockstep_timeout": 10.0,
                                  "publish_clock": True},
                "/**/gravity_compensation": LOCKSTEP_LOOP}))
            # One arm alone: the two usual executables, in /alone; the controller started once
            # the recorder has the simulator's first sample (so it misses none).
            def alone_node(mod, i):
                return _popen(["-m", mod, "--ros-args", "-r", "__ns:=/alone", "--params-file", config,
                               "--params-file", params], tmp / f"alone_{i}.log")

            alone = [alone_node("twor_sim.ros.simulator_node", 0)]
            try:
                (one,) = _record(node, executor, ["/alone/joint_states"], reached, args.timeout,
                                 on_first=lambda: alone.append(alone_node(
                                     "twor_sim.ros.gravity_compensation_node", 1)))
            finally:
                for p in alone:
                    _stop(p)
            fleet = _popen(fleet_node_argv(config, args.arms, extra=("--params-file", params)),
                           tmp / "fleet.log")
            try:
                many = _record(node, executor, [f"/arm{k}/joint_states" for k in range(args.arms)], reached,
                               args.timeout)
            finally:
                out["fleet_exit_status"] = _stop(fleet)
        if not reached([one]) or not reached(many):
            out["error"] = f"not every arm simulated {args.seconds:g} s within {args.timeout:g} s"
            return 0
        reference = {ns: v[:3] for ns, v in one.items()}
        compared = mismatched = 0
        for r in many:  # (a fleet arm's first samples may be missed while the recorder matches)
            for ns, v in r.items():
                if ns in reference:
                    compared += 1
                    mismatched += reference[ns] != v[:3]
        one_rate, _ = rate([one])
        slowest, aggregate = rate(many)
        out.update({"samples_compared": compared, "samples_differing": mismatched,
                    "lone_arm_samples": len(reference), "lone_arm_first_stamp_s": min(one) * 1e-9,
                    "fleet_first_stamps_s": sorted({min(r) * 1e-9 for r in many}),
                    "bit_identical": compared > 0 and mismatched == 0,
                    "lone_arm_sim_s_per_wall_s": one_rate, "fleet_slowest_arm_sim_s_per_wall_s": slowest,
                    "fleet_aggregate_sim_s_per_wall_s": aggregate})
    except (KeyboardInterrupt, ExternalShutdownException):
        out["error"] = "interrupted"
    finally:
        args.out.write_text(json.dumps(out, indent=1))
        print(json.dumps(out, indent=1))
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def startup(args) -> int:
    """Wall time from starting a fleet_node process of N arms to every arm's first sample,
    and to every arm's first sample carrying its controller's torque (running)."""
    import tempfile

    config = str(find_config())
    rclpy.init()
    node = Node("fleet_startup_probe")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    out = {"arms": args.arms}
    try:
        with tempfile.TemporaryDirectory(prefix="twor_fleet_startup_") as tmp:
            t0 = time.monotonic()
            fleet = _popen(fleet_node_argv(config, args.arms), Path(tmp) / "fleet.log")
            try:
                records = _record(node, executor, [f"/arm{k}/joint_states" for k in range(args.arms)],
                                  lambda rs: all(any(any(v[2]) for v in r.values()) for r in rs),
                                  args.timeout)
            finally:
                out["fleet_exit_status"] = _stop(fleet)
        firsts = [min((v[3] for v in r.values()), default=None) for r in records]
        running = [min((v[3] for v in r.values() if any(v[2])), default=None) for r in records]
        if any(x is None for x in running):
            out["error"] = f"not every arm running within {args.timeout:g} s"
        else:
            out.update({"to_every_first_sample_s": max(firsts) - t0,
                        "to_first_arm_first_sample_s": min(firsts) - t0,
                        "to_every_arm_running_s": max(running) - t0})
    finally:
        args.out.write_text(json.dumps(out, indent=1))
        print(json.dumps(out, indent=1))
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
    p.add_argument("--namespaced", action="store_true", help="arms in /arm0 ... even when one (fleet_node)")
    lk = sub.add_parser("lockstep", help="N fleet_node arms in lockstep against one arm alone, bit for bit")
    lk.add_argument("--arms", type=int, default=16)
    lk.add_argument("--seconds", type=float, default=5.0, help="simulated seconds recorded per arm")
    lk.add_argument("--timeout", type=float, default=300.0)
    lk.add_argument("--out", type=Path, required=True)
    st = sub.add_parser("startup", help="fleet_node start to every arm's first sample")
    st.add_argument("--arms", type=int, default=32)
    st.add_argument("--timeout", type=float, default=120.0)
    st.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    return {"host": host, "probe": probe, "lockstep": lockstep, "startup": startup}[args.what](args)


if __name__ == "__main__":
    sys.exit(main())
