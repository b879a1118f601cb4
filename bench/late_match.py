"""Bench (not a test): how late a subscriber that is up first gets a new simulator's samples
(issue 35, docs/networking.md "The late match").

    python -m bench.late_match [--runs 50] [--modes profile,none] [--hog 0] [--domains 110-209]

Each run, on a ROS domain of its own (DDS on loopback): a plain rclpy process subscribes to
``/joint_states`` and says so; after a random 0.5-3.5 s (so the start falls anywhere in its
announcement period) ``simulator_node`` starts with ``publish_clock:=true`` (stamps are then
simulated seconds from 0 at its first sample); the subscriber prints the stamp of the first
sample it receives: how long after the simulator's first sample it got its first, measured by
the simulator's own clock. Then both are stopped. Modes, run in turn in the same sitting:
``profile``: both processes with the project's environment (twor_sim.discovery: the 0.5 s
announcement profile); ``none``: without it (Fast DDS's 3 s). The simulator's log is checked
for a catch-up warning (stamps would then run behind the wall clock: such runs are counted),
and its first-match line is printed beside the measurement (the same gap, by the wall clock).
Prints per mode the distribution and how many runs are within ``--bound`` (1.0 s).
``--hog K`` runs K busy-loop processes for the whole bench.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import random
import re
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from twor_sim import discovery  # noqa: E402
from twor_sim.testing.domain import claim_domain_id  # noqa: E402

SUBSCRIBER = r"""
import sys, rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
rclpy.init()
node = Node("late_match_subscriber")
first = []
def on_sample(msg):
    if not first:
        first.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
node.create_subscription(JointState, "/joint_states", on_sample, 10)
print("ready", flush=True)
while rclpy.ok() and not first:
    rclpy.spin_once(node, timeout_sec=0.05)
print(f"first {first[0]:.6f}", flush=True)
node.destroy_node()
rclpy.shutdown()
"""
#: The simulator's warning when it drops simulated time after a stall (docs/interface.md "Time").
CATCH_UP = "fell behind real time"


def _env(mode: str, domain: int) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in discovery.PROFILE_VARIABLES}
    path = [str(REPO), *filter(None, env.get("PYTHONPATH", "").split(os.pathsep))]
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1",
               PYTHONPATH=os.pathsep.join(path))
    if mode == "profile":
        discovery.apply(env)
        assert discovery.PROFILE_VARIABLES[0] in env, "the profile was not found"
    return env


def _stop(proc: subprocess.Popen) -> str:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out or ""


def _readline(proc: subprocess.Popen, want: str, deadline: float) -> str | None:
    """The first line of ``proc``'s stdout starting with ``want`` (None: it ended or timed out)."""
    os.set_blocking(proc.stdout.fileno(), True)
    import selectors

    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    while time.monotonic() < deadline:
        if not sel.select(timeout=max(0.0, deadline - time.monotonic())):
            break
        line = proc.stdout.readline()
        if not line:
            return None
        if line.startswith(want):
            return line
    return None


def one_run(mode: str, domains: range, rng: random.Random, timeout: float) -> dict:
    with claim_domain_id(domains) as claim:
        env = _env(mode, claim.id)
        sub = subprocess.Popen([sys.executable, "-c", SUBSCRIBER], env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
        sim = None
        row: dict = {"mode": mode}
        try:
            if _readline(sub, "ready", time.monotonic() + 60) is None:
                row["error"] = "subscriber did not start: " + _stop(sub)[-500:]
                return row
            wait = rng.uniform(0.5, 3.5)
            time.sleep(wait)  # a bench's spacing, not a test's wait: puts the start anywhere in the period
            sim = subprocess.Popen([sys.executable, "-m", "twor_sim.ros.simulator_node", "--ros-args",
                                    "-p", "publish_clock:=true"], env=env, stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, text=True)
            t0 = time.monotonic()
            line = _readline(sub, "first", t0 + timeout)
            wall = time.monotonic() - t0
            row.update(wait=wait, domain=claim.id)
            if line is None:
                row["error"] = f"no sample within {timeout} s"
            else:
                row.update(late_s=float(line.split()[1]), exec_to_first_s=wall)
            return row
        finally:
            _stop(sub)
            if sim is not None:
                log = _stop(sim)
                row["catch_up"] = CATCH_UP in log
                said = re.search(r"first subscriber matched ([0-9.]+) s after the first sample", log)
                row["sim_says_s"] = float(said.group(1)) if said else None  # its own log line


def _busy():
    while True:
        pass


def summary(rows: list[dict], bound: float) -> dict:
    late = sorted(r["late_s"] for r in rows if "late_s" in r)
    errors = sum("error" in r for r in rows)
    if not late:
        return {"runs": len(rows), "errors": errors}
    q = statistics.quantiles(late, n=10, method="inclusive") if len(late) > 1 else late * 9
    return {"runs": len(rows), "errors": errors, "within_bound": sum(v <= bound for v in late),
            "min": late[0], "p10": q[0], "median": statistics.median(late), "p90": q[-1], "max": late[-1],
            "over_0.4": sum(v > 0.4 for v in late),
            "catch_up_runs": sum(bool(r.get("catch_up")) for r in rows)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.late_match", description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=50, help="runs per mode (default 50)")
    ap.add_argument("--modes", default="profile,none", help="profile, none or both (default profile,none)")
    ap.add_argument("--hog", type=int, default=0, help="busy-loop processes for the whole bench")
    ap.add_argument("--domains", default="110-209",
                    help="ROS domain ids each run claims one of (default: the testing kit's, 110-209)")
    ap.add_argument("--bound", type=float, default=1.0, help="the bound reported (default 1.0 s)")
    ap.add_argument("--timeout", type=float, default=30.0, help="s to wait for a run's first sample")
    ap.add_argument("--seed", type=int, default=35)
    ap.add_argument("--json", type=Path, default=None, help="write every run here")
    args = ap.parse_args(argv)
    lo, hi = (int(x) for x in args.domains.split("-"))
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    rng = random.Random(args.seed)
    hogs = [multiprocessing.Process(target=_busy, daemon=True) for _ in range(args.hog)]
    for h in hogs:
        h.start()
    rows: list[dict] = []
    try:
        for i in range(args.runs):
            for mode in modes:  # in turn: both modes see the same load
                row = one_run(mode, range(lo, hi + 1), rng, args.timeout)
                rows.append(row)
                print(f"{i + 1:3d} {mode:8s} " + (f"late {row['late_s']:.3f} s  exec->first "
                      f"{row['exec_to_first_s']:.2f} s  (the simulator's log: {row.get('sim_says_s')} s)"
                      if "late_s" in row else row["error"]), flush=True)
    finally:
        for h in hogs:
            h.terminate()
    print(f"\nload average {os.getloadavg()[0]:.1f}; hog {args.hog}; bound {args.bound} s")
    result = {}
    for mode in modes:
        s = summary([r for r in rows if r["mode"] == mode], args.bound)
        result[mode] = s
        print(mode + ": " + ", ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}"
                                      for k, v in s.items()))
    if args.json:
        args.json.write_text(json.dumps({"summary": result, "runs": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
