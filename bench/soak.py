"""Soak (a benchmark, not a test): the closed loop in lockstep, as fast as possible, for a
long time. ``python -m bench.soak --minutes 30``.

``simulator_node`` (lockstep, real_time_factor 0, publish_clock) and
``gravity_compensation_node`` (PD to a target that this script switches every 30 s through
the controller's parameter service, so the arm keeps moving) run as separate processes of
this checkout. Every 10 s the script samples each process's RSS and CPU time (psutil) and
the simulator's /diagnostics (simulated time, lockstep timeouts, level); it counts the
joint_states it receives (best effort, so it never slows the loop) and the non-finite
numbers in them.

Verdicts: RSS and CPU of both processes, first window vs last window (after a
warm-up minute), within 5 %; zero non-finite samples; zero lockstep timeouts. CPU is
given as a share of a core and, steadier on a shared machine, per simulated second.
Writes the figures as JSON (``--out``) and prints them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", "97")

from bench.procs import BenchError, Processes  # noqa: E402

SAMPLE_S = 10.0
TARGETS = ([0.8, 0.2], [-0.5, 1.0])
SIM = dict(lockstep=True, real_time_factor=0.0, publish_clock=True, initial_positions=[0.3, -0.5])
CTL = dict(kp=[20.0, 10.0], kd=[20.0, 5.0], target_positions=TARGETS[0])


def _window(rows: list, t0: float, t1: float) -> dict:
    """Means over the rows in [t0, t1] (s since the start): RSS (MB), CPU (share of a
    core), simulated seconds per wall second, CPU seconds per simulated second."""
    rows = [r for r in rows if t0 <= r["t"] <= t1]
    if len(rows) < 2:
        raise BenchError(f"too few samples in [{t0:.0f}, {t1:.0f}] s")
    a, b = rows[0], rows[-1]
    wall, simulated = b["t"] - a["t"], b["sim_time"] - a["sim_time"]
    out = {"from_s": a["t"], "to_s": b["t"], "simulated_per_wall": simulated / wall}
    for p in ("simulator", "controller"):
        cpu = b[f"{p}_cpu"] - a[f"{p}_cpu"]
        out[f"{p}_rss_mb"] = sum(r[f"{p}_rss"] for r in rows) / len(rows) / 2**20
        out[f"{p}_cpu_share"] = cpu / wall
        out[f"{p}_cpu_per_simulated_s"] = cpu / simulated if simulated > 0 else math.nan
    return out


def soak(minutes: float, window_min: float, warmup_s: float, logdir: Path) -> dict:
    import psutil
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("twor_sim_soak")
    seen = {"samples": 0, "nonfinite": 0, "diag": None}

    def on_js(m):
        seen["samples"] += 1
        if not all(math.isfinite(x) for x in (*m.position, *m.velocity, *m.effort)):
            seen["nonfinite"] += 1

    def on_diag(m):
        for s in m.status:
            if s.hardware_id == "twor_sim":
                level = int.from_bytes(s.level, "little") if isinstance(s.level, bytes) else int(s.level)
                seen["diag"] = (level, s.message, {kv.key: kv.value for kv in s.values})

    node.create_subscription(JointState, "joint_states", on_js,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    params = AsyncParameterClient(node, "gravity_compensation")
    rows, levels = [], {}
    try:
        with Processes(logdir) as ps:
            ctl = ps.start_module("controller", "twor_sim.ros.gravity_compensation_node", CTL)
            sim = ps.start_module("simulator", "twor_sim.ros.simulator_node", SIM)
            procs = {"simulator": psutil.Process(sim.pid), "controller": psutil.Process(ctl.pid)}
            t_start = time.monotonic()
            next_sample, next_target, k = t_start, t_start + 30.0, 0
            while time.monotonic() - t_start < minutes * 60.0:
                rclpy.spin_once(node, timeout_sec=0.05)
                ps.check_alive()
                now = time.monotonic()
                if now >= next_target:
                    k += 1
                    params.set_parameters([Parameter("target_positions", value=TARGETS[k % 2])])
                    next_target += 30.0
                if now >= next_sample and seen["diag"] is not None:
                    level, message, values = seen["diag"]
                    levels[message] = levels.get(message, 0) + 1
                    row = {"t": now - t_start, "sim_time": float(values["simulated time (s)"]),
                           "lockstep_timeouts": int(values["lockstep timeouts"]), "level": level,
                           "samples": seen["samples"], "nonfinite": seen["nonfinite"]}
                    for name, p in procs.items():
                        cpu = p.cpu_times()
                        row[f"{name}_cpu"] = cpu.user + cpu.system
                        row[f"{name}_rss"] = p.memory_info().rss
                    rows.append(row)
                    next_sample += SAMPLE_S
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    end = rows[-1]["t"]
    first = _window(rows, warmup_s, warmup_s + window_min * 60.0)
    last = _window(rows, end - window_min * 60.0, end)
    change = {key: last[key] / first[key] - 1.0 for key in first
              if key.endswith(("_rss_mb", "_cpu_share", "_cpu_per_simulated_s"))}
    return {
        "minutes": minutes, "window_minutes": window_min, "warmup_s": warmup_s,
        "simulated_s": rows[-1]["sim_time"], "samples_received": rows[-1]["samples"],
        "nonfinite_samples": rows[-1]["nonfinite"], "lockstep_timeouts": rows[-1]["lockstep_timeouts"],
        "statuses": levels, "first": first, "last": last, "change": change,
        "rss_within_5pct": all(abs(v) <= 0.05 for key, v in change.items() if key.endswith("_rss_mb")),
        "cpu_within_5pct": all(abs(v) <= 0.05 for key, v in change.items() if key.endswith("_cpu_share")),
        "rows": rows,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--window", type=float, default=5.0, help="minutes compared, first vs last")
    ap.add_argument("--warmup", type=float, default=60.0, help="seconds before the first window")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "soak.json")
    args = ap.parse_args(argv)
    logdir = Path(tempfile.mkdtemp(prefix="twor_sim_soak_"))
    try:
        r = soak(args.minutes, args.window, args.warmup, logdir)
    except BenchError as e:
        print(f"soak failed: {e}", file=sys.stderr)
        return 1
    args.out.write_text(json.dumps(r, indent=1))
    summary = {k: v for k, v in r.items() if k != "rows"}
    print(json.dumps(summary, indent=1))
    print(f"logs: {logdir}")
    ok = r["rss_within_5pct"] and r["nonfinite_samples"] == 0 and r["lockstep_timeouts"] == 0
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
