"""Node benchmarks: the simulator as a process of its own, measured from outside, and the
helpers every node part shares (starting a probe, loading its recording, CPU time).

Each benchmark starts its processes (:mod:`bench.procs`), records with
:mod:`bench.probe` (a subscriber in a process of its own) and samples CPU time and RSS
of the node processes with psutil. Nothing here runs inside the measured processes.

* ``node_cpu``: CPU % of one core, simulator_node at its defaults vs the naive baseline
  (:mod:`bench.naive_node`) and the two CPU floors (:mod:`bench.floors` ``cpu``: an rclpy
  timer node; ``cpu_strict``: a sleeping thread publishing, no executor, interleaved
  with the simulator's runs), each with one subscriber, measured one after the other.
* ``realtime``: physics_rate 10 kHz, publish_rate 1 kHz: simulated / wall time (header
  stamps vs DDS receive times) and the intervals between messages.
* ``fast``: real_time_factor 0 with /clock: simulated seconds per wall second, beside a
  back-to-back stepping-and-publishing loop (:mod:`bench.floors` ``fast``), each under a
  best-effort subscriber (which never slows a publisher) and under a reliable one (the
  subscriber attached: the publisher serves it), the floor and the node interleaved.
The closed loops (latency, memory, lockstep, the controllers' cost per answer) are in
:mod:`bench.loops`, the many arms in :mod:`bench.fleet_part`.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .procs import BenchError, Processes

__all__ = ["nodes_available", "bench_node_cpu", "bench_realtime", "bench_fast", "realtime_stats"]

SIM = "twor_sim.ros.simulator_node"
CTRL = "twor_sim.ros.gravity_compensation_node"
NAIVE = "bench.naive_node"
PROBE = "bench.probe"
FLOORS = "bench.floors"
#: The executors the node parts run the nodes on (TWOR_SIM_EXECUTOR), and the physics floors
#: of ``node_cpu``: suffix -> bench.floors flags ("": no executor at all).
EXECUTOR_CASES = ("single", "events")
PHYSICS_CASES = {"": (), "_single": ("--executor", "single"), "_events": ("--executor", "events")}
START_TIMEOUT = 30.0  # s for a node to come up and publish its first message
WARMUP = 2.0  # s discarded after the first message (discovery, caches, first allocations); run.py
#               shortens it for --quick


def nodes_available() -> str | None:
    """None if the node parts can run, else why not."""
    try:
        _psutil()
    except BenchError as e:
        return str(e)
    return None


def _psutil():
    try:
        import psutil
    except ImportError:
        raise BenchError("psutil not installed (pip install -r bench/requirements.txt)") from None
    return psutil


def _cpu_seconds(proc) -> float:
    t = proc.cpu_times()
    return t.user + t.system


def _probe(ps: Processes, logdir: Path, name: str, duration: float, *flags: str) -> Path:
    out = logdir / f"{name}.npz"
    for old in (out, Path(str(out) + ".ready")):  # a run of the same name before: its ready file
        old.unlink(missing_ok=True)  # would let the next measure a process still starting
    ps.start(name, ["-m", PROBE, "--out", str(out), "--duration", str(duration),
                    "--wait", str(START_TIMEOUT), *flags])
    return out


def _load(ps: Processes, name: str, out: Path, timeout: float) -> dict:
    ps.wait(name, timeout)
    if not out.exists():
        raise BenchError(f"{name} wrote no data:\n{ps.log_tail(name)}")
    with np.load(out) as z:
        data = {k: z[k] for k in z.files}
    if len(data["stamp_ns"]) < 3:
        raise BenchError(f"{name} received {len(data['stamp_ns'])} joint_states messages")
    return data


def _ratio(a: float, b: float) -> float:
    """a / b, NaN when b is 0 (a 1-s --quick window can read no CPU time at all: 10 ms ticks)."""
    return a / b if b > 0 else float("nan")


def _pct(x: np.ndarray, q: float) -> float:
    return float(np.percentile(x, q)) if len(x) else float("nan")


# --------------------------------------------------------------------------- CPU


def _wakeups(pid: int) -> dict:
    """Voluntary context switches so far (a thread going to sleep: one per wake-up) of each
    thread of ``pid``, summed by thread name (Linux /proc; {} elsewhere)."""
    out: dict = {}
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            name = (task / "comm").read_text().strip()
            for line in (task / "status").read_text().splitlines():
                if line.startswith("voluntary_ctxt_switches:"):
                    out[name] = out.get(name, 0) + int(line.split()[1])
        except (OSError, ValueError):
            continue  # a thread that ended meanwhile
    return out


def _measure_cpu(logdir: Path, label: str, module: str, params: dict, seconds: float,
                 extra: list | None = None) -> dict:
    psutil = _psutil()
    with Processes(logdir) as ps:
        node = ps.start_module(label, module, params, extra)
        out = _probe(ps, logdir, f"{label}_probe", WARMUP + seconds + 30.0)
        ps.wait_for_file(Path(str(out) + ".ready"), START_TIMEOUT, watch=(label, f"{label}_probe"))
        time.sleep(WARMUP)
        proc = psutil.Process(node.pid)
        probe_proc = psutil.Process(ps.procs[f"{label}_probe"].pid)
        t0, c0, p0, w0 = time.monotonic(), _cpu_seconds(proc), _cpu_seconds(probe_proc), _wakeups(node.pid)
        per_second = []
        last_t, last_c = t0, c0
        while time.monotonic() - t0 < seconds:
            time.sleep(min(1.0, max(0.0, seconds - (time.monotonic() - t0))))
            now, c = time.monotonic(), _cpu_seconds(proc)
            if now > last_t:
                per_second.append(100.0 * (c - last_c) / (now - last_t))
            last_t, last_c = now, c
        w1 = _wakeups(node.pid)
        ps.check_alive(label)
        wall = last_t - t0
        wakeups = {k: round((w1[k] - w0.get(k, 0)) / wall, 1) for k in w1}
        return {
            "wakeups_per_s": sum(wakeups.values()),
            "wakeups_per_s_by_thread": {k: v for k, v in wakeups.items() if v > 0},
            "cpu_percent": 100.0 * (last_c - c0) / wall,
            "cpu_percent_median_1s": float(np.median(per_second)),
            "probe_cpu_percent": 100.0 * (_cpu_seconds(probe_proc) - p0) / wall,
            "rss_mib": proc.memory_info().rss / 2**20,
            "threads": proc.num_threads(),
            "seconds": wall,
        }


def _with_executor(name: str | None):
    """The processes started inside spin their nodes on ``name`` (see :func:`bench.loops.node_executor`)."""
    from .loops import node_executor

    return node_executor(name)


def bench_node_cpu(logdir: Path, seconds: float, rounds: int = 2, quick: bool = False) -> dict:
    """CPU % of one core of simulator_node at defaults vs the naive node and vs the CPU
    floors (an rclpy timer node publishing a JointState at 100 Hz, on SingleThreadedExecutor
    and on EventsExecutor; a sleeping thread doing the same with no executor; that thread
    also stepping the physics of each sample, with no executor and beside an idle executor of
    each kind), one subscriber each; and the wake-ups per second of each one's threads. The
    simulator runs ``rounds`` times on each executor (TWOR_SIM_EXECUTOR), interleaved with the
    strict floor (floor, physics floors, simulator, ..., floor): each simulator run is held to
    the mean of the floor runs either side of it and to the physics floors of its round (the
    machine's load drifts), and the ratio given is the median of those; the simulator's
    figures are those of its median run. ``quick``: no physics floor beside an idle
    SingleThreadedExecutor (the smoke run's time)."""
    cases = {k: v for k, v in PHYSICS_CASES.items() if not (quick and k == "_single")}
    naive = _measure_cpu(logdir, "naive_node", NAIVE, {}, seconds)
    floor = _measure_cpu(logdir, "cpu_floor", FLOORS, {}, seconds, extra=["cpu"])
    floor_events = _measure_cpu(logdir, "cpu_floor_events", FLOORS, {}, seconds,
                                extra=["cpu", "--executor", "events"])
    strict = [_measure_cpu(logdir, "cpu_strict_floor_0", FLOORS, {}, seconds, extra=["cpu_strict"])]
    sims: dict = {ex: [] for ex in EXECUTOR_CASES}
    physics: dict = {ex: [] for ex in cases}
    for i in range(rounds):
        for case, flags in cases.items():
            physics[case].append(_measure_cpu(logdir, f"cpu_physics_floor{case}_{i}", FLOORS, {}, seconds,
                                              extra=["cpu_physics", *flags]))
        for ex in EXECUTOR_CASES:
            with _with_executor(ex):
                sims[ex].append(_measure_cpu(logdir, f"simulator_node_{ex}_{i}", SIM, {}, seconds))
        strict.append(_measure_cpu(logdir, f"cpu_strict_floor_{i + 1}", FLOORS, {}, seconds,
                                   extra=["cpu_strict"]))
    strict_pct = sum(s["cpu_percent"] for s in strict) / len(strict)
    beside = [0.5 * (strict[i]["cpu_percent"] + strict[i + 1]["cpu_percent"]) for i in range(rounds)]

    def median_run(runs):
        return sorted(runs, key=lambda r: r["cpu_percent"])[(len(runs) - 1) // 2]

    def node(ex: str) -> dict:
        runs = sims[ex]
        sim = median_run(runs)
        out = {**sim, "runs": runs,
               "ratio_vs_naive": _ratio(sim["cpu_percent"], naive["cpu_percent"]),
               "ratio_vs_floor": _ratio(sim["cpu_percent"], floor["cpu_percent"]),
               "ratio_vs_floor_events": _ratio(sim["cpu_percent"], floor_events["cpu_percent"]),
               "ratio_vs_strict_floor": float(np.median([_ratio(r["cpu_percent"], beside[i])
                                                         for i, r in enumerate(runs)])),
               "ratios_vs_strict_floor": [_ratio(r["cpu_percent"], beside[i]) for i, r in enumerate(runs)]}
        for case in cases:
            out[f"ratio_vs_physics_floor{case}"] = float(np.median(
                [_ratio(r["cpu_percent"], physics[case][i]["cpu_percent"]) for i, r in enumerate(runs)]))
        return out

    default = node("single")
    result = {
        "method": (f"psutil user+system CPU time of the node process over {seconds:g} s, after "
                   f"{WARMUP:g} s warm-up; one reliable joint_states subscriber (bench.probe) in its "
                   "own process; naive node, CPU floor (bench.floors cpu: an rclpy timer publishing a "
                   "JointState at 100 Hz) on SingleThreadedExecutor and (cpu_floor_events) on "
                   "EventsExecutor, then the strict CPU floor (bench.floors cpu_strict: a sleeping "
                   "thread publishing a reused JointState at 100 Hz, no executor), the physics floors "
                   "(bench.floors cpu_physics: the same thread stepping the Simulator one sample, 10 steps, "
                   "before each publish; with no executor, and (_single, _events) beside an idle executor "
                   "of each kind in the main thread) and simulator_node on each executor (TWOR_SIM_EXECUTOR) "
                   f"interleaved, {rounds} rounds between {rounds + 1} strict floor runs, one at a time; "
                   "ratio to the strict floor: median over the simulator's runs of its CPU over the mean "
                   "of the two floor runs beside it; to a physics floor: median over the rounds; simulator "
                   "figures: its median run; wake-ups: voluntary context switches per s"),
        "simulator_node": default,
        "simulator_node_runs": sims["single"],
        "simulator_node_events": node("events"),
        "naive_node": naive,
        "cpu_floor": floor,
        "cpu_floor_events": floor_events,
        "cpu_strict_floor": {"cpu_percent": strict_pct, "runs": strict},
        "ratio_vs_naive": default["ratio_vs_naive"],
        "ratio_vs_floor": default["ratio_vs_floor"],
        "ratio_vs_strict_floor": default["ratio_vs_strict_floor"],
        "ratios_vs_strict_floor": default["ratios_vs_strict_floor"],
        "ratio_vs_physics_floor": default["ratio_vs_physics_floor"],
    }
    for case in cases:
        runs = physics[case]
        result[f"cpu_physics_floor{case}"] = {"cpu_percent": sum(p["cpu_percent"] for p in runs) / len(runs),
                                              "runs": runs}
        result[f"physics_floor{case}_vs_strict_floor"] = float(np.median(
            [_ratio(p["cpu_percent"], beside[i]) for i, p in enumerate(runs)]))
    return result


# --------------------------------------------------------------------- real time


def realtime_stats(d: dict) -> dict:
    """Simulated / wall time and intervals between messages from a probe recording.

    Wall time is the DDS receive time in the subscriber (``received_timestamp``); the
    same figures from the publisher's ``source_timestamp`` are given beside.
    """
    rcv = d["received_ns"]
    keep = rcv >= rcv[0] + int(WARMUP * 1e9)
    stamp, src, rcv = d["stamp_ns"][keep], d["source_ns"][keep], rcv[keep]
    sim_span = float(stamp[-1] - stamp[0])
    period = np.diff(stamp)
    nominal = float(np.median(period)) if len(period) else float("nan")
    di_rcv = np.diff(rcv) / 1e6
    di_src = np.diff(src) / 1e6
    return {
        "messages": int(len(stamp)),
        "sim_seconds": sim_span / 1e9,
        "wall_seconds": float(rcv[-1] - rcv[0]) / 1e9,
        "sim_per_wall": sim_span / float(rcv[-1] - rcv[0]),
        "sim_per_wall_source": sim_span / float(src[-1] - src[0]),
        "stamp_period_ms": nominal / 1e6,
        "missing_messages": int(round(sim_span / nominal)) + 1 - len(stamp) if nominal > 0 else None,
        "interval_ms": {"p50": _pct(di_rcv, 50), "p99": _pct(di_rcv, 99), "p99.9": _pct(di_rcv, 99.9),
                        "max": float(di_rcv.max())},
        "interval_ms_source": {"p50": _pct(di_src, 50), "p99": _pct(di_src, 99), "p99.9": _pct(di_src, 99.9),
                               "max": float(di_src.max())},
    }


def timer_floor(seconds: float, period_s: float = 1e-3) -> dict:
    """What a thread that sleeps to a 1 kHz deadline gets on this machine, no ROS at all:
    the floor under any sleeping publisher's intervals (vCPU wake-up latency)."""
    period = int(period_s * 1e9)
    n = max(10, int(seconds / period_s))
    wakes = np.empty(n, dtype=np.int64)
    t0 = time.monotonic_ns() + period
    for k in range(n):
        delay = (t0 + k * period - time.monotonic_ns()) * 1e-9
        if delay > 0:
            time.sleep(delay)
        wakes[k] = time.monotonic_ns()
    late = (wakes - (t0 + np.arange(n) * period)) / 1e3
    iv = np.diff(wakes) / 1e6
    return {"what": f"Python thread sleeping to 1 kHz deadlines for {seconds:g} s, no ROS",
            "late_us": {"p50": _pct(late, 50), "p99": _pct(late, 99), "max": float(late.max())},
            "interval_ms": {"p50": _pct(iv, 50), "p99": _pct(iv, 99), "max": float(iv.max())}}


def _record_simulator(logdir: Path, name: str, params: dict, seconds: float, *probe_args,
                      argv: list | None = None, others: tuple = ()) -> tuple[dict, float]:
    """Start simulator_node with ``params`` (process ``sim_<name>``; or the process
    ``argv``, plus the processes ``others`` = ((name, argv), ...) first) and a probe
    recording its joint_states for ``seconds`` after the warm-up; return (the recording,
    the simulator process's CPU % of a core over it)."""
    psutil = _psutil()
    sim, probe = f"sim_{name}", f"{name}_probe"
    with Processes(logdir) as ps:
        for other, other_argv in others:
            ps.start(other, other_argv)
        node = ps.start(sim, argv) if argv else ps.start_module(sim, SIM, params)
        out = _probe(ps, logdir, probe, WARMUP + seconds, *probe_args)
        ps.wait_for_file(Path(str(out) + ".ready"), START_TIMEOUT, watch=(sim, probe))
        proc = psutil.Process(node.pid)
        c0, t0 = _cpu_seconds(proc), time.monotonic()
        data = _load(ps, probe, out, WARMUP + seconds + 30.0)
        cpu = 100.0 * (_cpu_seconds(proc) - c0) / (time.monotonic() - t0)
        ps.check_alive(sim)
    return data, cpu


def bench_realtime(logdir: Path, seconds: float) -> dict:
    params = {"physics_rate": 10000.0, "publish_rate": 1000.0}
    data, cpu = _record_simulator(logdir, "realtime", params, seconds)
    stats = realtime_stats(data)
    floor = timer_floor(min(seconds, 5.0))
    return {"params": params, "timer_floor": floor,
            "method": f"probe records {seconds:g} s after {WARMUP:g} s warm-up; "
            "simulated time from header stamps, wall time from DDS receive timestamps",
            "simulator_cpu_percent": cpu, **stats}


# -------------------------------------------------------------------------- fast


FAST_PARAMS = {"real_time_factor": 0.0, "publish_clock": True}
#: The fast part's two subscribers: bench.probe's flags for each.
FAST_SUBSCRIBERS = {"best_effort": ("--best-effort",), "subscriber_attached": ()}


def _fast_run(logdir: Path, name: str, seconds: float, flags: tuple, floor: tuple | None) -> dict:
    """One fast-mode run of the node (``floor`` None) or its floor (``floor``: bench.floors
    flags) under one probe: rate from the stamps received over their DDS receive times, and
    the process's CPU per simulated second."""
    argv = ["-m", FLOORS, "fast", *floor] if floor is not None else None
    params = {} if floor is not None else FAST_PARAMS
    data, cpu = _record_simulator(logdir, name, params, seconds, *flags, argv=argv)
    st = realtime_stats(data)
    rate = st["sim_per_wall"]
    return {"sim_seconds_per_wall_second": rate, "received_messages": st["messages"],
            "sim_seconds": st["sim_seconds"], "wall_seconds": st["wall_seconds"], "cpu_percent": cpu,
            "cpu_ms_per_sim_second": _ratio(10.0 * cpu, rate)}


def _median_run(rs: list) -> dict:
    return sorted(rs, key=lambda r: r["sim_seconds_per_wall_second"])[(len(rs) - 1) // 2]


def _fast_case(runs: list, floors: dict) -> dict:
    """The median run of the node and of each floor, and the medians of the rounds' ratios:
    to the faster floor of each round (``ratio_vs_floor``) and to each floor."""
    node = _median_run(runs)
    out = {**node, "runs": runs}
    fastest = [max(floors, key=lambda f: floors[f][i]["sim_seconds_per_wall_second"])
               for i in range(len(runs))]
    for key, fl in floors.items():
        out[key] = {**_median_run(fl), "runs": fl}
        out[f"ratio_vs_{key}"] = float(np.median([_ratio(n["sim_seconds_per_wall_second"],
                                                         f["sim_seconds_per_wall_second"])
                                                  for n, f in zip(runs, fl)]))
    best = [floors[f][i] for i, f in enumerate(fastest)]
    rate_ratios = [_ratio(n["sim_seconds_per_wall_second"], f["sim_seconds_per_wall_second"])
                   for n, f in zip(runs, best)]
    cpu_ratios = [_ratio(f["cpu_ms_per_sim_second"], n["cpu_ms_per_sim_second"]) for n, f in zip(runs, best)]
    out.update({"faster_floor": fastest,
                "ratio_vs_floor": float(np.median(rate_ratios)), "ratios_vs_floor": rate_ratios,
                "cpu_ratio_vs_floor": float(np.median(cpu_ratios)), "cpu_ratios_vs_floor": cpu_ratios})
    return out


#: The fast part's floors: key -> bench.floors flags (no executor; beside an idle one of each kind).
FAST_FLOORS = {"floor": (), "floor_single": ("--executor", "single"),
               "floor_events": ("--executor", "events")}


def bench_fast(logdir: Path, seconds: float, rounds: int = 2, quick: bool = False) -> dict:
    """Fast mode vs its floors (bench.floors fast: step and publish back to back in one
    thread; with no executor, and beside an idle SingleThreadedExecutor or EventsExecutor
    spinning the node, as the simulator runs), with the node on each executor
    (TWOR_SIM_EXECUTOR), each under one subscriber of its own process: a best-effort one, and
    a reliable one (the subscriber attached); ``rounds`` rounds of the floors then the nodes.
    The ratios are medians over the rounds of the node's figure over the faster floor of its
    round: simulated s per wall s, and (load-robust) the floor's CPU per simulated second
    over the node's. ``quick``: no floor beside an idle SingleThreadedExecutor, and the
    reliable subscriber's case on SingleThreadedExecutor with no executor's floor only (the
    smoke run's time)."""
    fast_floors = {k: v for k, v in FAST_FLOORS.items() if not (quick and k == "floor_single")}
    runs: dict = {(case, ex): [] for case in FAST_SUBSCRIBERS for ex in EXECUTOR_CASES}
    floors: dict = {case: {key: [] for key in fast_floors
                           if not (quick and case != "best_effort" and key != "floor")}
                    for case in FAST_SUBSCRIBERS}
    for i in range(rounds):
        for case, flags in FAST_SUBSCRIBERS.items():
            brief = quick and case != "best_effort"  # --quick: the executors' cases best-effort only
            for key, floor_flags in fast_floors.items():
                if brief and key != "floor":
                    continue
                floors[case][key].append(_fast_run(logdir, f"fast_{key}_{case}_{i}", seconds, flags,
                                                   floor=floor_flags))
            for ex in EXECUTOR_CASES[:1] if brief else EXECUTOR_CASES:
                with _with_executor(ex):
                    runs[case, ex].append(_fast_run(logdir, f"fast_{ex}_{case}_{i}", seconds, flags,
                                                    floor=None))
    best_effort = _fast_case(runs["best_effort", "single"], floors["best_effort"])
    return {"params": FAST_PARAMS,
            "method": (f"one joint_states subscriber (bench.probe) in its own process records {seconds:g} s "
                       f"after {WARMUP:g} s warm-up: best-effort (it may drop messages; only the stamps of "
                       "the first and last count) and, as subscriber_attached, reliable (depth 10, the "
                       "simulator's QoS); simulated time from the header stamps received over their DDS "
                       "receive times; CPU: psutil user+system time of the publishing process over the "
                       "recording, per simulated second; the floors (bench.floors fast: with no executor, "
                       "and "
                       "beside an idle SingleThreadedExecutor / EventsExecutor) and simulator_node on each "
                       f"executor one after the other under each subscriber, {rounds} round(s); figures: the "
                       "median run; ratios: median over the rounds of node / the faster floor of its round "
                       "(CPU: floor / node); _events: the node on EventsExecutor"),
            **best_effort,
            "events": _fast_case(runs["best_effort", "events"], floors["best_effort"]),
            "subscriber_attached": _fast_case(runs["subscriber_attached", "single"],
                                              floors["subscriber_attached"]),
            **({} if quick else {"subscriber_attached_events": _fast_case(
                runs["subscriber_attached", "events"], floors["subscriber_attached"])})}
