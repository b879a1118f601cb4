"""Node benchmarks: the simulator and controller as separate processes, measured from outside.

Each benchmark starts its processes (:mod:`bench.procs`), records with
:mod:`bench.probe` (a subscriber in a process of its own) and samples CPU time and RSS
of the node processes with psutil. Nothing here runs inside the measured processes.

* ``node_cpu``: CPU % of one core, simulator_node at its defaults vs the naive baseline
  (:mod:`bench.naive_node`), each with one subscriber, measured one after the other.
* ``realtime``: physics_rate 10 kHz, publish_rate 1 kHz: simulated / wall time (header
  stamps vs DDS receive times) and the intervals between messages.
* ``fast``: real_time_factor 0 with /clock: simulated seconds per wall second.
* ``latency``: simulator + gravity_compensation + probe; see :func:`latency_stats`.
* ``memory``: simulator + controller in fast mode, closed loop; RSS over time.
* floors (:mod:`bench.floors`), measured in the same part as the figure they are under:
  ``node_cpu`` beside a bare rclpy JointState publisher at 100 Hz, ``fast`` beside a
  back-to-back stepping-and-publishing loop, ``lockstep`` beside the ping-pong round trip.
* ``lockstep``: the lockstep loop (real_time_factor 0) in simulated s per wall s,
  controller out of process and in process, against the ping-pong floor (skipped while
  the simulator has no ``lockstep`` parameter).
* ``fleet``: the largest number of arms (simulator + controller each) that keep real time
  with every arm held, separate processes vs one process (:mod:`bench.fleet`).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .procs import BenchError, Processes

__all__ = ["nodes_available", "bench_node_cpu", "bench_realtime", "bench_fast", "bench_latency",
           "bench_memory", "bench_lockstep", "bench_fleet", "lockstep_available", "realtime_stats",
           "latency_stats", "fleet_verdict"]

SIM = "twor_sim.ros.simulator_node"
CTRL = "twor_sim.ros.gravity_compensation_node"
NAIVE = "bench.naive_node"
PROBE = "bench.probe"
FLOORS = "bench.floors"
FLEET = "bench.fleet"
START_TIMEOUT = 30.0  # s for a node to come up and publish its first message
WARMUP = 2.0  # s discarded after the first message (discovery, caches, first allocations); run.py
#               shortens it for --quick


#: The parts that run ROS nodes (they need psutil to measure them).
NODE_PARTS = ("node_cpu", "realtime", "fast", "latency", "memory", "lockstep", "fleet")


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


def _pct(x: np.ndarray, q: float) -> float:
    return float(np.percentile(x, q)) if len(x) else float("nan")


# --------------------------------------------------------------------------- CPU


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
        t0, c0, p0 = time.monotonic(), _cpu_seconds(proc), _cpu_seconds(probe_proc)
        per_second = []
        last_t, last_c = t0, c0
        while time.monotonic() - t0 < seconds:
            time.sleep(min(1.0, max(0.0, seconds - (time.monotonic() - t0))))
            now, c = time.monotonic(), _cpu_seconds(proc)
            if now > last_t:
                per_second.append(100.0 * (c - last_c) / (now - last_t))
            last_t, last_c = now, c
        ps.check_alive(label)
        wall = last_t - t0
        return {
            "cpu_percent": 100.0 * (last_c - c0) / wall,
            "cpu_percent_median_1s": float(np.median(per_second)),
            "probe_cpu_percent": 100.0 * (_cpu_seconds(probe_proc) - p0) / wall,
            "rss_mib": proc.memory_info().rss / 2**20,
            "threads": proc.num_threads(),
            "seconds": wall,
        }


def bench_node_cpu(logdir: Path, seconds: float) -> dict:
    """CPU % of one core of simulator_node at defaults vs the naive node and vs the CPU
    floor (a bare rclpy JointState publisher at 100 Hz), one subscriber each."""
    naive = _measure_cpu(logdir, "naive_node", NAIVE, {}, seconds)
    floor = _measure_cpu(logdir, "cpu_floor", FLOORS, {}, seconds, extra=["cpu"])
    sim = _measure_cpu(logdir, "simulator_node", SIM, {}, seconds)
    return {
        "method": (f"psutil user+system CPU time of the node process over {seconds:g} s, after "
                   f"{WARMUP:g} s warm-up; one reliable joint_states subscriber (bench.probe) in its "
                   "own process; naive node, CPU floor (bench.floors cpu: an rclpy timer publishing a "
                   "JointState at 100 Hz), then simulator_node, one at a time"),
        "simulator_node": sim,
        "naive_node": naive,
        "cpu_floor": floor,
        "ratio_vs_naive": sim["cpu_percent"] / naive["cpu_percent"],
        "ratio_vs_floor": sim["cpu_percent"] / floor["cpu_percent"],
    }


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


def bench_fast(logdir: Path, seconds: float) -> dict:
    """Fast mode vs its floor (bench.floors fast: step and publish back to back in one
    thread), measured the same way one after the other."""
    params = {"real_time_factor": 0.0, "publish_clock": True}
    floor_data, floor_cpu = _record_simulator(logdir, "fast_floor", {}, seconds, "--best-effort",
                                              argv=["-m", FLOORS, "fast"])
    data, cpu = _record_simulator(logdir, "fast", params, seconds, "--best-effort")
    st, fl = realtime_stats(data), realtime_stats(floor_data)
    return {"params": params,
            "method": (f"one best-effort joint_states subscriber records {seconds:g} s after {WARMUP:g} s "
                       "warm-up (it may drop messages; only the stamps of the first and last count); "
                       "simulated time from header stamps over DDS receive time; the floor (bench.floors "
                       "fast) first, then simulator_node"),
            "sim_seconds_per_wall_second": st["sim_per_wall"],
            "received_messages": st["messages"], "sim_seconds": st["sim_seconds"],
            "wall_seconds": st["wall_seconds"], "simulator_cpu_percent": cpu,
            "floor": {"sim_seconds_per_wall_second": fl["sim_per_wall"], "received_messages": fl["messages"],
                      "cpu_percent": floor_cpu},
            "ratio_vs_floor": st["sim_per_wall"] / fl["sim_per_wall"]}


# ----------------------------------------------------------------------- latency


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
    t_min = rcv[0] + int(WARMUP * 1e9)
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
            out = _probe(ps, logdir, f"latency_probe_{label}", WARMUP + seconds, "--commands")
            ps.wait_for_file(Path(str(out) + ".ready"), START_TIMEOUT,
                             watch=(f"sim_latency_{label}", f"ctrl_latency_{label}"))
            data = _load(ps, f"latency_probe_{label}", out, WARMUP + seconds + 30.0)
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
        time.sleep(WARMUP)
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
                      f"psutil RSS every {interval:g} s after {WARMUP:g} s; "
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


def lockstep_available() -> bool:
    """True once the simulator declares the ``lockstep`` parameter (docs/interface.md, "Lockstep")."""
    from twor_sim.ros.simulator_params import SPECS

    return any(spec.name == "lockstep" for spec in SPECS)


def _ping_pong(logdir: Path, seconds: float, in_process: bool) -> dict:
    label = "pingpong_one_process" if in_process else "pingpong_two_processes"
    out = logdir / f"{label}.json"
    args = ["--out", str(out), "--seconds", str(seconds), "--warmup", str(WARMUP),
            "--wait", str(START_TIMEOUT)]
    with Processes(logdir) as ps:
        if in_process:
            ps.start(label, ["-m", FLOORS, "pingpong", *args])
        else:
            ps.start(f"{label}_pong", ["-m", FLOORS, "pong"])
            ps.start(label, ["-m", FLOORS, "ping", *args])
        ps.wait(label, START_TIMEOUT + WARMUP + seconds + 30.0)
        if not out.exists():
            raise BenchError(f"{label} wrote no result:\n{ps.log_tail(label)}")
    return json.loads(out.read_text())


def bench_lockstep(logdir: Path, seconds: float) -> dict:
    """The ping-pong floor (two bare rclpy nodes answering each other's JointState /
    Float64MultiArray as fast as they can), in two processes and in one, and the lockstep
    loop (real_time_factor 0, the other parameters at their defaults) with the controller
    out of process and in process, in simulated s per wall s against it."""
    out = {"method": (f"round trips counted by the pinging side over {seconds:g} s after {WARMUP:g} s; "
                      "lockstep: a best-effort joint_states subscriber records the simulator's stamps over "
                      "DDS receive time; floor in simulated s per wall s = round trips per s / publish_rate "
                      "(one answered sample per round trip)"),
           "floor_two_processes": _ping_pong(logdir, seconds, in_process=False),
           "floor_one_process": _ping_pong(logdir, seconds, in_process=True)}
    publish_rate = 100.0  # the simulator's default
    for key in ("floor_two_processes", "floor_one_process"):
        out[key]["sim_seconds_per_wall_second"] = out[key]["round_trips_per_s"] / publish_rate
    if not lockstep_available():
        out["lockstep"] = {"skipped": "the simulator has no lockstep parameter yet"}
        return out
    params = {"lockstep": True, "real_time_factor": 0.0}
    data, cpu = _record_simulator(logdir, "lockstep_two_processes", params, seconds, "--best-effort",
                                  others=(("ctrl_lockstep", ["-m", CTRL]),))
    two = realtime_stats(data)["sim_per_wall"]
    data, cpu_one = _record_simulator(logdir, "lockstep_one_process", {}, seconds, "--best-effort",
                                      argv=["-m", FLEET, "host", "--arms", "1", "--lockstep"])
    one = realtime_stats(data)["sim_per_wall"]
    floor2 = out["floor_two_processes"]["sim_seconds_per_wall_second"]
    floor1 = out["floor_one_process"]["sim_seconds_per_wall_second"]
    out["lockstep"] = {
        "params": params,
        "two_processes": {"sim_seconds_per_wall_second": two, "simulator_cpu_percent": cpu,
                          "ratio_vs_floor": two / floor2},
        # The floor is the two-process ping-pong (the target's); the one-process ping-pong runs
        # both sides on one executor thread, where the in-process lockstep has two threads
        # (physics and executor), so it is reported beside, not used as a floor.
        "one_process": {"sim_seconds_per_wall_second": one, "process_cpu_percent": cpu_one,
                        "ratio_vs_floor": one / floor2, "ratio_vs_one_process_ping_pong": one / floor1},
    }
    return out


# ------------------------------------------------------------------------- fleet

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
    return {"arms": arms, **verdict, "cpu_percent_of_one_core": cpu, "cpu_percent_per_arm": cpu / arms,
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
                      f"{FLEET_DRIFT:g} and the controller's G applied; CPU = all the fleet's processes"),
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
