"""Closed loops: the latency at the defaults (``latency``), memory over a fast-mode run
(``memory``), the lockstep loop against the ping-pong floors (``lockstep``) and the
controllers' cost per answer beside a bare echo node (``controllers``)."""

from __future__ import annotations

import json
import os
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from . import nodes
from .nodes import CTRL, FLOORS, SIM, START_TIMEOUT, _cpu_seconds, _load, _pct, _probe, _psutil, _ratio
from .procs import BenchError, Processes, ros_args

EXECUTOR_ENV = "TWOR_SIM_EXECUTOR"  # twor_sim.ros.process.runtime's (read here without rclpy)

__all__ = ["bench_latency", "bench_memory", "bench_lockstep", "bench_controllers", "latency_stats"]

FLEET = "bench.fleet"


def latency_stats(d: dict) -> dict:
    """Closed-loop latency from a probe recording of joint_states and effort_commands.

    For each command, the state it answers is the last joint_states message published
    before the command was (DDS source timestamps: one wall clock, one machine; the
    controller publishes one command per state). A command has been applied once a
    joint_states message carries it in ``effort`` (the torque actually applied in the
    last step before that message); the simulator computes a step just before it
    publishes, so that message's publication time is when the command was applied.

    * ``reaction_ms`` (per command): state published → command published (DDS and the
      controller's turn-around), exact.
    * ``applied_ms`` (per state): state published → first publication showing a command
      computed from that state or a later one, i.e. "joint_states published → the
      controller's answer applied by the simulator", in wall time. A command superseded
      by a newer one before the simulator applied it (``superseded``) is never applied;
      the state it answered counts with the newer command's application.
    * ``sim_lag_ms`` (per state): simulated time from the state's stamp to the start of
      the sample period over which that answer was first applied (0: from the very next
      step, as if the controller were instantaneous).
    """
    rcv = d["received_ns"]
    t_min = rcv[0] + int(nodes.WARMUP * 1e9)
    order = np.argsort(d["source_ns"], kind="stable")
    src, stamp, effort = d["source_ns"][order], d["stamp_ns"][order], d["effort"][order]
    period = float(np.median(np.diff(stamp)))
    n = len(src)
    echo_of_state = np.full(n, n, dtype=np.int64)  # earliest echo of an answer to state k
    reaction = []
    applied_commands = superseded = 0
    for t_cmd, c in zip(d["cmd_source_ns"], d["cmd_data"]):
        k = int(np.searchsorted(src, t_cmd, side="left")) - 1  # last state published before it
        if k < 0:
            continue
        if src[k] >= t_min:
            reaction.append((t_cmd - src[k]) / 1e6)
        later = np.nonzero((src > t_cmd) & np.all(effort == c, axis=1))[0]
        if len(later) == 0:
            superseded += src[k] >= t_min and t_cmd < src[-1]
            continue
        applied_commands += src[k] >= t_min
        echo_of_state[k] = min(echo_of_state[k], int(later[0]))
    first_answer = np.minimum.accumulate(echo_of_state[::-1])[::-1]  # answers to this or a later state
    states = np.nonzero((src >= t_min) & (first_answer < n))[0]
    applied = (src[first_answer[states]] - src[states]) / 1e6
    lag = ((stamp[first_answer[states]] - stamp[states]).astype(float) - period) / 1e6

    def q(xs):
        a = np.asarray(xs, dtype=float)
        if not len(a):
            return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
        return {"p50": _pct(a, 50), "p99": _pct(a, 99), "max": float(a.max())}

    return {"states": int(len(states)), "commands": len(reaction), "applied_commands": int(applied_commands),
            "superseded_commands": int(superseded), "publish_period_ms": period / 1e6,
            "reaction_ms": q(reaction), "applied_ms": q(applied), "sim_lag_ms": q(lag)}


def bench_latency(logdir: Path, seconds: float) -> dict:
    """Closed loop at the simulator's defaults (the arm set moving so every state differs)."""
    sim_params = {"initial_velocities": [1.0, -0.5]}
    runs = {}
    for label, extra in (("defaults", {}), ("publish_1kHz", {"publish_rate": 1000.0})):
        params = {**sim_params, **extra}
        with Processes(logdir) as ps:
            ps.start_module(f"sim_latency_{label}", SIM, params)
            ps.start_module(f"ctrl_latency_{label}", CTRL, {})
            out = _probe(ps, logdir, f"latency_probe_{label}", nodes.WARMUP + seconds, "--commands")
            ps.wait_for_file(Path(str(out) + ".ready"), START_TIMEOUT,
                             watch=(f"sim_latency_{label}", f"ctrl_latency_{label}"))
            data = _load(ps, f"latency_probe_{label}", out, nodes.WARMUP + seconds + 30.0)
            ps.check_alive(f"sim_latency_{label}", f"ctrl_latency_{label}")
        runs[label] = {"params": params, **latency_stats(data)}
    doc = latency_stats.__doc__.split("\n\n", 1)[1]
    return {"method": " ".join(doc.split()), "seconds": seconds, **runs}




# ------------------------------------------------------------------------ memory


def bench_memory(logdir: Path, minutes: float) -> dict:
    """RSS of simulator_node and the controller in fast mode (closed loop) over ``minutes``;
    compares the RSS at the end with the RSS at a tenth of the run (1 min of 10)."""
    psutil = _psutil()
    total = minutes * 60.0
    ref_at = total / 10.0
    interval = max(0.5, min(10.0, total / 60.0))
    params = {"real_time_factor": 0.0, "publish_clock": True}
    series = {"t_s": [], "simulator_node": [], "gravity_compensation_node": []}
    with Processes(logdir) as ps:
        sim = ps.start_module("sim_memory", SIM, params)
        ctrl = ps.start_module("ctrl_memory", CTRL, {})
        procs = {"simulator_node": psutil.Process(sim.pid),
                 "gravity_compensation_node": psutil.Process(ctrl.pid)}
        time.sleep(nodes.WARMUP)
        t0 = time.monotonic()
        sim_cpu0 = _cpu_seconds(procs["simulator_node"])
        while True:
            ps.check_alive("sim_memory", "ctrl_memory")
            t = time.monotonic() - t0
            series["t_s"].append(round(t, 2))
            for name, p in procs.items():
                series[name].append(p.memory_info().rss)
            if t >= total:
                break
            time.sleep(min(interval, max(0.0, total - t)))
        sim_cpu = 100.0 * (_cpu_seconds(procs["simulator_node"]) - sim_cpu0) / (time.monotonic() - t0)
    t = np.array(series["t_s"])
    i_ref = int(np.argmin(np.abs(t - ref_at)))
    out = {"params": params, "minutes": minutes, "reference_at_s": float(t[i_ref]), "end_at_s": float(t[-1]),
           "method": (f"simulator_node (fast mode, /clock) and gravity_compensation_node in closed loop; "
                      f"psutil RSS every {interval:g} s after {nodes.WARMUP:g} s; "
                      "growth = RSS(end) / RSS(ref) - 1"),
           "simulator_cpu_percent": sim_cpu}
    for name in procs:
        rss = np.array(series[name], dtype=float)
        out[name] = {"rss_ref_mib": rss[i_ref] / 2**20, "rss_end_mib": rss[-1] / 2**20,
                     "rss_max_mib": rss.max() / 2**20, "growth_percent": 100.0 * (rss[-1] / rss[i_ref] - 1.0)}
    out["series_mib"] = {"t_s": series["t_s"],
                         **{n: [round(x / 2**20, 2) for x in series[n]] for n in procs}}
    return out


# ---------------------------------------------------------------------- lockstep


@contextmanager
def node_executor(name: str | None):
    """The processes started inside spin their nodes on ``name`` (TWOR_SIM_EXECUTOR, inherited
    through :func:`bench.procs.ros_env`); None: as this process's environment says."""
    old = os.environ.get(EXECUTOR_ENV)
    if name is not None:
        os.environ[EXECUTOR_ENV] = name
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(EXECUTOR_ENV, None)
        else:
            os.environ[EXECUTOR_ENV] = old


def _ping(logdir: Path, label: str, seconds: float, answerer: tuple | None, *flags: str) -> dict:
    """``bench.floors ping`` against ``answerer`` = (name, argv) in a process of its own
    (None: ping and pong in one process); with an answerer, also its CPU time per answer
    over the measured window."""
    out, started = logdir / f"{label}.json", logdir / f"{label}.started"
    args = ["--out", str(out), "--seconds", str(seconds), "--warmup", str(nodes.WARMUP),
            "--wait", str(START_TIMEOUT), "--started", str(started), *flags]
    with Processes(logdir) as ps:
        if answerer is None:
            ps.start(label, ["-m", FLOORS, "pingpong", *args])
        else:
            ps.start(*answerer)
            ps.start(label, ["-m", FLOORS, "ping", *args])
            ps.wait_for_file(started, START_TIMEOUT + nodes.WARMUP + 10.0, watch=(answerer[0], label))
            proc = _psutil().Process(ps.procs[answerer[0]].pid)
            c0 = _cpu_seconds(proc)
        ps.wait(label, START_TIMEOUT + nodes.WARMUP + seconds + 30.0)
        if not out.exists():
            raise BenchError(f"{label} wrote no result:\n{ps.log_tail(label)}")
        result = json.loads(out.read_text())
        if answerer is not None:
            cpu = _cpu_seconds(proc) - c0
            result["answerer_cpu_percent"] = 100.0 * cpu / result["seconds"]
            result["answerer_us_per_answer"] = 1e6 * cpu / max(1, result["round_trips"])
    result["sim_seconds_per_wall_second"] = result["round_trips_per_s"] / 100.0  # the default publish rate
    return result


def _record_lockstep(logdir: Path, name: str, seconds: float, argv: list, others: tuple = (),
                     diagnostics: bool = True) -> dict:
    """The loop's simulated s per wall s: from the simulator's /diagnostics reports (1 Hz: nothing
    else on joint_states, as nothing else is on the floors' topics), or (not ``diagnostics``, for
    windows too short for that) from a best-effort joint_states subscriber's receive times."""
    psutil = _psutil()
    with Processes(logdir) as ps:
        for other, other_argv in others:
            ps.start(other, other_argv)
        node = ps.start(f"sim_{name}", argv)
        out = _probe(ps, logdir, f"{name}_probe", nodes.WARMUP + seconds,
                     "--diagnostics" if diagnostics else "--best-effort")
        ps.wait_for_file(Path(str(out) + ".ready"), START_TIMEOUT, watch=(f"sim_{name}", f"{name}_probe"))
        procs = [psutil.Process(node.pid)] + [psutil.Process(ps.procs[o].pid) for o, _ in others]
        c0, t0 = [_cpu_seconds(p) for p in procs], time.monotonic()
        data = _load(ps, f"{name}_probe", out, nodes.WARMUP + seconds + 30.0)
        wall = time.monotonic() - t0
        cpu = [100.0 * (_cpu_seconds(p) - c) / wall for p, c in zip(procs, c0)]
        ps.check_alive(f"sim_{name}")
    return {"sim_seconds_per_wall_second": nodes.realtime_stats(data)["sim_per_wall"],
            "cpu_percent": [round(c, 1) for c in cpu]}


def _median(runs: list, key: str) -> float:
    return float(np.median([r[key] for r in runs]))


#: The lockstep part's floors, each run every round: (key, ping-pong flags, answerer's flags or
#: None for both sides in one process). ``_events``: the same on rclpy's EventsExecutor.
LOCKSTEP_FLOORS = (
    ("floor_two_processes", (), ()),
    ("floor_two_processes_events", ("--executor", "events"), ("--executor", "events")),
    ("floor_answer_path", ("--answer-path",), ("--answer-path",)),
    ("floor_answer_path_physics", ("--answer-path", "--physics"), ("--answer-path",)),
    ("floor_one_process", (), None),
    ("floor_one_process_events", ("--executor", "events"), None),
)
#: The lockstep loops, each run every round: (key, the floors it is held to: the faster of them
#: in each round, and each one's ratio beside). ``_events``: both nodes on the EventsExecutor.
LOCKSTEP_LOOPS = {
    "two_processes": ("floor_two_processes", "floor_two_processes_events"),
    "two_processes_events": ("floor_two_processes", "floor_two_processes_events"),
    "one_process": ("floor_one_process", "floor_one_process_events"),
}


def _lockstep_run(logdir: Path, key: str, k: int, seconds: float, params: dict) -> dict:
    name, diagnostics = f"lockstep_{key}_{k}", seconds >= 5.0
    if key.startswith("one_process"):
        return _record_lockstep(logdir, name, seconds, ["-m", FLEET, "host", "--arms", "1", "--lockstep"],
                                diagnostics=diagnostics)
    with node_executor("events" if key.endswith("_events") else "single"):
        return _record_lockstep(logdir, name, seconds, ["-m", SIM, *ros_args(params)],
                                others=(("ctrl_lockstep", ["-m", CTRL]),), diagnostics=diagnostics)


def bench_lockstep(logdir: Path, seconds: float, rounds: int = 2, quick: bool = False) -> dict:
    """The lockstep loop (real_time_factor 0, the other parameters at their defaults) in
    simulated s per wall s, the controller out of process against the two-process
    ping-pong floors (two bare rclpy nodes answering each other's JointState /
    Float64MultiArray as fast as they can, on SingleThreadedExecutor and on EventsExecutor),
    and in process against the one-process ones; the out-of-process loop with both nodes on
    each executor (TWOR_SIM_EXECUTOR). ``rounds`` interleaved rounds (each: every floor, then
    every loop); figures are medians, and each ratio the median of the rounds' ratios to the
    floor measured in that round: ``ratio_vs_floor`` to the faster of the two executors'.
    ``quick``: the in-process loop against the SingleThreadedExecutor floor only, and the
    out-of-process loop on SingleThreadedExecutor only (the smoke run's time)."""
    floor_set = [f for f in LOCKSTEP_FLOORS if not (quick and f[0] == "floor_one_process_events")]
    loops = {k: tuple(f for f in v if not (quick and f == "floor_one_process_events"))
             for k, v in LOCKSTEP_LOOPS.items() if not (quick and k == "two_processes_events")}
    out = {"method": (f"{rounds} interleaved rounds; round trips counted by the pinging side over "
                      f"{seconds:g} s after {nodes.WARMUP:g} s; lockstep: the simulated time of the "
                      "simulator's /diagnostics reports (1 Hz) over their DDS receive time (windows under "
                      "5 s: a best-effort joint_states subscriber's); floor in simulated s "
                      "per wall s = round trips per s / publish_rate (one answered sample per round trip); "
                      "each floor on SingleThreadedExecutor and (_events) on "
                      "rclpy.experimental.EventsExecutor; "
                      "ratio_vs_floor: to the faster of the two in the same round; "
                      "cpu_percent: simulator (and controller) processes, % of a core; medians over rounds"),
           "rounds": []}
    params = {"lockstep": True, "real_time_factor": 0.0}
    for k in range(rounds):
        rnd: dict = {}
        for key, flags, answerer_flags in floor_set:
            answerer = None if answerer_flags is None else (
                "pingpong_pong", ["-m", FLOORS, "pong", *answerer_flags])
            rnd[key] = _ping(logdir, f"ping{key}_{k}", seconds, answerer, *flags)
        for key, floor_keys in loops.items():
            run = _lockstep_run(logdir, key, k, seconds, params)
            floors = {f: rnd[f]["sim_seconds_per_wall_second"] for f in floor_keys}
            fastest = max(floors, key=floors.get)
            run["floor"] = fastest
            run["ratio_vs_floor"] = _ratio(run["sim_seconds_per_wall_second"], floors[fastest])
            for f, v in floors.items():
                run[f"ratio_vs_{f}"] = _ratio(run["sim_seconds_per_wall_second"], v)
            if key.startswith("two_processes"):
                for f in ("floor_answer_path", "floor_answer_path_physics"):
                    run[f"ratio_vs_{f}"] = _ratio(run["sim_seconds_per_wall_second"],
                                                  rnd[f]["sim_seconds_per_wall_second"])
            rnd[key] = run
        out["rounds"].append(rnd)
    for key, _flags, _answerer in floor_set:
        runs = [r[key] for r in out["rounds"]]
        out[key] = {"round_trips_per_s": _median(runs, "round_trips_per_s"),
                    "sim_seconds_per_wall_second": _median(runs, "sim_seconds_per_wall_second")}
    out["lockstep"] = {"params": params}
    for key in loops:
        runs = [r[key] for r in out["rounds"]]
        out["lockstep"][key] = {k: _median(runs, k) for k in runs[0] if k.startswith(("ratio_", "sim_"))}
        out["lockstep"][key]["floors"] = [r["floor"] for r in runs]
    return out


# ------------------------------------------------------------------- controllers

#: The answerers of the ``controllers`` part, each its own process driven by ``bench.floors ping``.
ANSWERERS = {"echo": ["-m", FLOORS, "echo"],
             "gravity_compensation": ["-m", CTRL],
             "computed_torque": ["-m", "twor_sim.ros.computed_torque_node"]}


def bench_controllers(logdir: Path, seconds: float, rounds: int = 2) -> dict:
    """Each controller's CPU time per answer, and the round trips per second it allows,
    driven by a bare pinging process, beside a bare echo node driven the same way
    (``rounds`` interleaved rounds; medians)."""
    out = {"method": (f"bench.floors ping publishes a JointState (joint1, joint2) and the next one as "
                      f"soon as an effort_commands answer arrives, for {seconds:g} s after "
                      f"{nodes.WARMUP:g} s; the answerer's psutil CPU time over that window / answers; "
                      f"{rounds} interleaved rounds (echo, then each controller), medians"),
           "rounds": [{name: _ping(logdir, f"answers_{name}_{k}", seconds, (f"answerer_{name}", argv))
                       for name, argv in ANSWERERS.items()} for k in range(rounds)]}
    for name in ANSWERERS:
        runs = [r[name] for r in out["rounds"]]
        out[name] = {key: _median(runs, key) for key in
                     ("answerer_us_per_answer", "answerer_cpu_percent", "round_trips_per_s")}
        out[name]["ratio_vs_echo"] = float(np.median(
            [_ratio(r[name]["answerer_us_per_answer"], r["echo"]["answerer_us_per_answer"])
             for r in out["rounds"]]))
    return out
