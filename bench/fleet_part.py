"""The ``fleet`` part: the largest number of arms (simulator + controller each) that keep
real time with every arm held, in each way of hosting them (:data:`FLEET_MODES`); its
processes are :mod:`bench.fleet`'s."""

from __future__ import annotations

import json
import time
from pathlib import Path

from .nodes import CTRL, SIM, _cpu_seconds, _psutil
from .procs import BenchError, Processes

__all__ = ["FLEET_MODES", "bench_fleet", "fleet_verdict"]

FLEET = "bench.fleet"

#: The fleet part's ways of running N arms: how each arm's two nodes are hosted.
FLEET_MODES = {
    "processes": "every node its own process (2N processes, as ros2 launch ... arms:=N)",
    "one_process": "all arms in one process on one executor, one physics thread per arm "
                   "(make run ARGS=\"--arms N\")",
    "shared_physics": "all arms in one process on one executor and ONE physics thread "
                      "(SimulatorNode(physics=PhysicsThread()) shared)",
    "fleet_node": "all arms in one fleet_node process (ros2 run twor_sim fleet_node -p arms:=N)",
    "fleet_node_2": "two fleet_node processes, the arms split evenly with first_arm "
                    "(ros2 launch ... arms:=N on 2 cores)",
}
FLEET_RTF = 0.99  # every arm: simulated / wall time over the window at least this
FLEET_DRIFT = 1e-6  # rad (and rad/s): every arm still held at its configured pose


def _fleet_expectation():
    """(pose, G at the pose) from config/twor_sim.yaml: where every held arm must be and
    the torque its controller applies there."""
    import yaml

    from twor_sim.model.dynamics import ArmParams, gravity
    from twor_sim.ros.demo import find_config

    cfg = yaml.safe_load(find_config().read_text())
    model = cfg["/**"]["ros__parameters"]
    pose = cfg["/**/simulator"]["ros__parameters"]["initial_positions"]
    p = ArmParams(*model["masses"], *model["lengths"], g=model["gravity"])
    return [float(x) for x in pose], [float(x) for x in gravity(pose, p)]


def fleet_verdict(per_arm: list, pose, g) -> dict:
    """Real time kept with every arm held: each arm's simulated / wall time >= FLEET_RTF,
    its position within FLEET_DRIFT of the pose, at rest, and the controller's G applied."""
    worst_rtf, worst_drift, bad = float("inf"), 0.0, []
    for a in per_arm:
        if "error" in a:
            bad.append(f"arm{a['arm']}: {a['error']}")
            continue
        end = a["end"]
        drift = max(max(abs(q - p) for q, p in zip(end["position"], pose)),
                    max(abs(v) for v in end["velocity"]))
        torque_off = max(abs(t - x) for t, x in zip(end["effort"], g))
        worst_rtf, worst_drift = min(worst_rtf, a["sim_per_wall"]), max(worst_drift, drift)
        if a["sim_per_wall"] < FLEET_RTF:
            bad.append(f"arm{a['arm']}: real-time factor {a['sim_per_wall']:.4f}")
        if drift >= FLEET_DRIFT:
            bad.append(f"arm{a['arm']}: drifted {drift:.2e} from the pose")
        if torque_off >= FLEET_DRIFT:
            bad.append(f"arm{a['arm']}: applied torque {end['effort']} is not the controller's G")
    return {"ok": not bad and bool(per_arm), "worst_rtf": worst_rtf, "worst_drift": worst_drift,
            "problems": bad[:8]}


def _fleet_run(logdir: Path, mode: str, arms: int, seconds: float) -> dict:
    psutil = _psutil()
    from twor_sim.ros.demo import find_config

    config = str(find_config())
    tag = f"fleet_{mode}_{arms}"
    out = logdir / f"{tag}.json"
    with Processes(logdir) as ps:
        names = []
        if mode == "processes":
            for k in range(arms):
                ns = ["-r", f"__ns:=/arm{k}"] if arms > 1 else []
                for exe, mod in (("sim", SIM), ("ctrl", CTRL)):
                    names.append(f"{tag}_{exe}{k}")
                    ps.start(names[-1], ["-m", mod, "--ros-args", *ns, "--params-file", config])
        elif mode.startswith("fleet_node"):
            from bench.fleet import fleet_node_argv, split

            for i, (first, n) in enumerate(split(arms, 2 if mode == "fleet_node_2" else 1)):
                names.append(f"{tag}_fleet{i}")
                ps.start(names[-1], fleet_node_argv(config, n, first, name=f"fleet{i}"))
        else:
            names.append(f"{tag}_host")
            ps.start(names[-1], ["-m", FLEET, "host", "--arms", str(arms)]
                     + (["--shared-physics"] if mode == "shared_physics" else []))
        probe = f"{tag}_probe"
        ps.start(probe, ["-m", FLEET, "probe", "--arms", str(arms), "--window", str(seconds),
                         "--out", str(out), "--started", str(out) + ".started"]
                 + (["--namespaced"] if mode.startswith("fleet_node") else []))
        ps.wait_for_file(Path(str(out) + ".started"), 180.0, watch=tuple(names) + (probe,))
        procs = [psutil.Process(ps.procs[n].pid) for n in names]
        c0, t0 = sum(_cpu_seconds(p) for p in procs), time.monotonic()
        ps.wait(probe, seconds + 120.0)
        cpu = 100.0 * (sum(_cpu_seconds(p) for p in procs) - c0) / (time.monotonic() - t0)
        ps.check_alive(*names)
        logs = "\n".join((logdir / f"{n}.log").read_text(errors="replace") for n in names)
    result = json.loads(out.read_text())
    if "error" in result:
        raise BenchError(f"fleet {mode} with {arms} arms: {result['error']}")
    pose, g = _fleet_expectation()
    verdict = fleet_verdict(result["per_arm"], pose, g)
    simulated = sum(a.get("sim_per_wall", 0.0) for a in result["per_arm"])  # arm-seconds per wall s
    return {"arms": arms, **verdict, "cpu_percent_of_one_core": cpu, "cpu_percent_per_arm": cpu / arms,
            # CPU per simulated second of one arm: what an arm costs, whether or not the fleet
            # kept up (a fleet that falls behind simulates less, so its CPU per wall second drops)
            "cpu_ms_per_simulated_arm_second": 10.0 * cpu / simulated if simulated > 0 else None,
            "fell_behind_warnings": logs.count("fell behind"),
            "rtf_per_arm": [round(a.get("sim_per_wall", float("nan")), 5) for a in result["per_arm"]]}


def bench_fleet(logdir: Path, seconds: float, arms_list: list, modes: list, start_at: int = 8) -> dict:
    """For each mode, the largest N of ``arms_list`` that keeps real time with every arm
    held: from ``start_at`` up while it holds, or down until it does."""
    arms_list = sorted(set(arms_list))
    out = {"method": (f"N simulator + gravity_compensation pairs with config/twor_sim.yaml (arm held at its "
                      f"pose) in /arm0 ... /arm{{N-1}}; bench.fleet probe looks at every arm's joint_states "
                      f"(best effort) at the start and the end of a {seconds:g}-s window and sleeps in "
                      f"between; kept: every arm's simulated/wall >= {FLEET_RTF}, |θ - pose|, |θ̇| < "
                      f"{FLEET_DRIFT:g} and the controller's G applied; CPU = all the fleet's processes "
                      f"(per simulated arm-second: CPU over the sum of the arms' simulated/wall)"),
           "seconds": seconds, "modes": {m: FLEET_MODES[m] for m in modes}}
    for mode in modes:
        runs = {}
        i = min(range(len(arms_list)), key=lambda j: abs(arms_list[j] - start_at))
        step = None
        while 0 <= i < len(arms_list):
            n = arms_list[i]
            print(f"[bench]   fleet {mode}: {n} arms ...", flush=True)
            try:
                runs[n] = _fleet_run(logdir, mode, n, seconds)
            except BenchError as e:
                runs[n] = {"arms": n, "ok": False, "problems": [str(e).splitlines()[0]]}
            ok = runs[n]["ok"]
            print(f"[bench]   fleet {mode}: {n} arms {'kept real time' if ok else 'did NOT'} "
                  f"(worst RTF {runs[n].get('worst_rtf', float('nan')):.4f})", flush=True)
            if step is None:
                step = 1 if ok else -1
            elif (step == 1) != ok:
                break  # going up it failed, or going down it held: the answer is known
            i += step
        kept = [n for n, r in runs.items() if r["ok"]]
        out[mode] = {"largest_n_kept": max(kept) if kept else 0,
                     "runs": {str(n): r for n, r in sorted(runs.items())}}
    return out
