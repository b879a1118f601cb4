"""A recording subscriber, run as its own process by the node benchmarks.

    python -m bench.probe --out FILE.npz --duration S [--commands] [--best-effort] [--diagnostics]

Subscribes to ``joint_states`` (and with ``--commands`` to ``effort_commands``) and keeps,
per message, the DDS timestamps rclpy hands over (``source_timestamp``: the publisher's
wall clock when it published; ``received_timestamp``: this process's wall clock when DDS
received it, before the executor runs the callback, so this process's own scheduling
delays stay out of the figures) and the payload. Records for ``duration`` seconds after
the first joint_states message, then writes the arrays to ``--out`` (numpy ``.npz``) and
exits. It touches ``FILE.npz.ready`` when the first message arrives. Bounded in time: it
gives up ``--wait`` seconds after start if nothing comes.

``--diagnostics``: no joint_states subscription; the simulated time of each ``/diagnostics``
report (once per wall second) in ``stamp_ns`` instead, from the first one past 0 s (the loop
is running): a loop's speed measured without a third process on its hot topic.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

NAN2 = (math.nan, math.nan)


class Probe(Node):
    def __init__(self, commands: bool, best_effort: bool, diagnostics: bool = False) -> None:
        super().__init__("bench_probe")
        qos = QoSProfile(depth=10)
        if best_effort:
            qos.reliability = ReliabilityPolicy.BEST_EFFORT
        self.js: list = []
        self.cmd: list = []
        self.first_wall: float | None = None
        if diagnostics:
            self.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, qos)
        else:
            self.create_subscription(JointState, "joint_states", self.on_joint_states, qos)
        if commands:
            self.create_subscription(Float64MultiArray, "effort_commands", self.on_command, qos)

    def on_joint_states(self, msg: JointState, info) -> None:
        if self.first_wall is None:
            self.first_wall = time.monotonic()
        s = msg.header.stamp
        e = tuple(msg.effort[:2]) if len(msg.effort) >= 2 else NAN2
        q = tuple(msg.position[:2]) if len(msg.position) >= 2 else NAN2
        self.js.append((s.sec * 1_000_000_000 + s.nanosec, info["source_timestamp"],
                        info["received_timestamp"], *e, *q))

    def on_diagnostics(self, msg: DiagnosticArray, info) -> None:
        sim = [kv.value for st in msg.status for kv in st.values if kv.key == "simulated time (s)"]
        if sim and float(sim[0]) > 0.0:
            self.first_wall = self.first_wall or time.monotonic()
            self.js.append((round(float(sim[0]) * 1e9), info["source_timestamp"],
                            info["received_timestamp"], *NAN2, *NAN2))

    def on_command(self, msg: Float64MultiArray, info) -> None:
        d = tuple(msg.data[:2]) if len(msg.data) >= 2 else NAN2
        self.cmd.append((info["source_timestamp"], info["received_timestamp"], *d))


def _save(path: Path, probe: Probe) -> None:
    js = probe.js
    cmd = probe.cmd
    np.savez(
        path,
        stamp_ns=np.array([r[0] for r in js], dtype=np.int64),
        source_ns=np.array([r[1] for r in js], dtype=np.int64),
        received_ns=np.array([r[2] for r in js], dtype=np.int64),
        effort=np.array([r[3:5] for r in js], dtype=float).reshape(-1, 2),
        position=np.array([r[5:7] for r in js], dtype=float).reshape(-1, 2),
        cmd_source_ns=np.array([r[0] for r in cmd], dtype=np.int64),
        cmd_received_ns=np.array([r[1] for r in cmd], dtype=np.int64),
        cmd_data=np.array([r[2:4] for r in cmd], dtype=float).reshape(-1, 2),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--duration", type=float, required=True, help="seconds to record after the first message")
    ap.add_argument("--wait", type=float, default=30.0, help="give up after this long without a message")
    ap.add_argument("--commands", action="store_true", help="also record effort_commands")
    ap.add_argument("--best-effort", action="store_true", help="best-effort QoS (never slows a publisher)")
    ap.add_argument("--diagnostics", action="store_true", help="the simulated time of /diagnostics only")
    args = ap.parse_args()

    rclpy.init()
    probe = Probe(args.commands, args.best_effort, args.diagnostics)
    executor = SingleThreadedExecutor()
    executor.add_node(probe)
    start = time.monotonic()
    ready = Path(str(args.out) + ".ready")
    try:
        while True:
            executor.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            if probe.first_wall is None:
                if now - start > args.wait:
                    break
                continue
            if not ready.exists():
                ready.touch()
            if now - probe.first_wall >= args.duration:
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        _save(args.out, probe)
        probe.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
