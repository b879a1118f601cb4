"""Bench (not a test): how many runs of N of the ros2_control launch end with the arm held by
joint_trajectory_controller (issue 28's race), with the real tools.

    python test/real_ros/race_bench.py --setup ~/.cache/twor_sim/ros-overlay/env.sh \
        --install WS/install [--launch-file PATH] [--runs 20] [--hog 2] [ARG:=VALUE ...]

Each run: ``ros2 launch`` (the installed file, or ``--launch-file``), on a ROS domain of its
own, DDS on loopback; waits for the spawner's "activated joint_trajectory_controller" line,
then until "held" (HOLD_S s at most) = over the last second every simulator sample within
1e-3 rad of the release pose and its applied torque within 2 % of G(pose) (the closed form;
the simulator's own wait_for_command hold applies zero torque); then one SIGINT to the
process group.
Counts per run the simulator's "rejected" lines and the controller's "non-finite" lines.
``--hog K`` runs K busy-loop processes for the whole bench. ``--late S``: the simulator starts
S s after everything else (a launch prefix on it alone, as the forced-order test does).
``--no-profile``: every process on Fast DDS's defaults (an empty profile named, which the
launch file keeps) instead of the project's discovery profile (twor_sim.discovery).
``--shim PATH``: the simulator runs with ``LD_PRELOAD=PATH`` (../shared/tools/discovery/rxshim.so:
its log, in the run's log directory, names each message Fast DDS dropped before its receivers
were registered). Per run: the first torque the simulator applied (s after the activation line),
the simulator's first-match line, the tail of the launch log when not held.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent), str(HERE.parent.parent)]
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", "0")  # conftest's helpers assert one is set; each run claims its own

from real_ros_kit import Probe, RosShell, by_name  # noqa: E402

POSE = (0.3, -0.5)
NAMES = ("joint1", "joint2")
HOLD_S = 20.0  # the deadline for the hold after the activation


def gravity(q, m1=1.0, m2=1.0, l1=1.0, l2=1.0, g=9.81):
    return ((m1 + m2) * l1 * g * math.cos(q[0]) + m2 * g * l2 * math.cos(q[0] + q[1]),
            m2 * g * l2 * math.cos(q[0] + q[1]))


def _off(q) -> float:
    """The largest joint angle from POSE, on the circle (test_real_ros2_control.off_pose)."""
    return max(abs(math.remainder(q[i] - POSE[i], 2 * math.pi)) for i in range(2))


def _busy():
    while True:
        pass


EMPTY_PROFILE = '<?xml version="1.0"?><dds xmlns="http://www.eprosima.com"><profiles/></dds>\n'


def _launch_line(launch: str, args: list[str], late: float, shim: Path | None, logs: Path) -> str:
    line = f"ros2 launch {launch} {' '.join(args)}"
    if late or shim:
        pre = f"sleep {late:g}; " if late else ""
        if shim:
            pre += f"export LD_PRELOAD={shim} RXSHIM_LOG={logs}/rx; "
        prefix = f"""'bash -c "{pre}exec \\"$0\\" \\"$@\\""'"""
        line += f" --launch-prefix {prefix} --launch-prefix-filter simulator_node"
    return line


def one_run(setup: Path, install: Path, launch: str, args: list[str], logs: Path, late: float = 0.0,
            profile: bool = True, shim: Path | None = None) -> dict:
    shell = RosShell(setup, install, logs)
    if not profile:
        (logs / "empty.xml").write_text(EMPTY_PROFILE)
        shell.env = {**shell.env, "FASTDDS_DEFAULT_PROFILES_FILE": str(logs / "empty.xml")}
        shell.env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    probe = Probe(shell.domain_id)
    try:
        rows = probe.joint_states("/twor_sim/joint_states")
        cmd = shell.start(_launch_line(launch, args, late, shim, logs))
        t0 = time.monotonic()
        deadline = t0 + 60
        while "activated joint_trajectory_controller" not in cmd.log():
            if time.monotonic() > deadline or cmd.proc.poll() is not None:
                return {"held": False, "why": "no activation", "log": cmd.log()[-2000:]}
            time.sleep(0.05)
        t_act = time.monotonic() - t0
        g = gravity(POSE)

        def held_now():
            last = [by_name(r, NAMES) for r in probe.since("/twor_sim/joint_states", time.monotonic() - 1.0)]
            return len(last) > 50 and all(
                _off(q) < 1e-3
                and all(abs(tau[i] - g[i]) < 0.02 * abs(g[i]) for i in range(2)) for q, _, tau in last), last

        deadline = time.monotonic() + HOLD_S
        held, last = held_now()
        while not held and time.monotonic() < deadline:
            time.sleep(0.1)
            held, last = held_now()
        t_held = round(time.monotonic() - t0 - t_act, 2) if held else None
        log = cmd.log()
        rc = cmd.ctrl_c(timeout=20)
        worst = max((_off(q) for q, _, _ in last), default=math.nan)
        # The sag: from the controller's first torque, the largest deviation and when the arm
        # came back within 1e-3 rad for good (receive times, wall).
        data = [(r[0], *by_name(r, NAMES)) for r in rows]
        first = next((i for i, d in enumerate(data) if d[3] != (0.0, 0.0)), None)
        sag = settle = None
        if first is not None:
            errs = [(t, _off(q), q) for t, q, _, _ in data[first:]]
            sag = max(errs, key=lambda e: e[1])
            out = [t for t, e, _ in errs if e >= 1e-3]
            settle = round((out[-1] if out else errs[0][0]) - errs[0][0], 2)
            sag = [round(v, 4) for v in sag[2]]
        return {"held": held, "activated_s": round(t_act, 2), "held_after_s": t_held, "worst_err": worst,
                "rc": rc,
                "sag_pose": sag, "settle_s": settle,
                "rejected": log.count("rejected"), "non_finite": log.count("non-finite"),
                "samples": len(rows),
                "first_torque_after_activation_s": (round(data[first][0] - t0 - t_act, 2)
                                                    if first is not None else None),
                "first_match": [ln.split("]: ", 1)[-1] for ln in log.splitlines()
                                if "first subscriber matched" in ln],
                "dropped_before_receivers": sum(p.read_text().count("UNREGISTERED_RX")
                                                for p in logs.glob("rx.*")),
                **({} if held else {"log": log[-4000:]})}
    finally:
        probe.close()
        shell.close()


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--setup", type=Path, required=True)
    ap.add_argument("--install", type=Path, required=True)
    ap.add_argument("--launch-file", default="twor_sim twor_sim_ros2_control.launch.py")
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--hog", type=int, default=0)
    ap.add_argument("--late", type=float, default=0.0, help="start the simulator this many s late")
    ap.add_argument("--no-profile", dest="profile", action="store_false",
                    help="Fast DDS's defaults instead of the project's discovery profile")
    ap.add_argument("--shim", type=Path, default=None, help="LD_PRELOAD this into the simulator")
    ap.add_argument("args", nargs="*")
    a = ap.parse_args()
    hogs = [multiprocessing.Process(target=_busy, daemon=True) for _ in range(a.hog)]
    for h in hogs:
        h.start()
    results = []
    try:
        for i in range(a.runs):
            with tempfile.TemporaryDirectory() as logs:
                r = one_run(a.setup, a.install, a.launch_file, a.args, Path(logs), a.late, a.profile,
                            a.shim)
            results.append(r)
            print(json.dumps({"run": i, **{k: v for k, v in r.items() if k != "log"}}), flush=True)
            if "log" in r:
                print(r["log"], flush=True)
    finally:
        for h in hogs:
            h.terminate()
    held = sum(r["held"] for r in results)
    print(f"HELD {held} of {len(results)} (hog={a.hog}, late={a.late}, profile={a.profile}, "
          f"launch={a.launch_file}, args={a.args})", flush=True)
    return 0 if held == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
