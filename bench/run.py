"""Run the whole benchmark suite: ``python -m bench.run [--quick] [--memory-minutes M]``.

(``make bench`` installs bench/requirements.txt and runs this; ``make bench ARGS="..."``
passes flags.) Prints a table — what, figure, baseline, ratio, target, met? — and writes
every figure, with the method and the raw samples, to ``bench/results.json``.

Benchmarks, not tests: figures are medians of several repeats, and each is set beside a
baseline measured in the same run, because these machines (2 cores, shared) are noisy.
A part that cannot run (an optional package missing, a node not written yet) is recorded
as ``{"skipped": reason}`` and the rest still runs.
"""

from __future__ import annotations

import os

# The network rule, before anything can import rclpy: DDS stays on loopback, and the
# benchmark has a ROS domain of its own (43 unless the caller chose one). Every child
# process inherits these (bench.procs.ros_env).
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = os.environ.get("ROS_DOMAIN_ID") or "43"

import argparse  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
from importlib import metadata  # noqa: E402
from pathlib import Path  # noqa: E402

from . import core, nodes  # noqa: E402
from .procs import BenchError  # noqa: E402

HERE = Path(__file__).resolve().parent
SECTIONS = ("step", "batch", "node_cpu", "realtime", "fast", "latency", "memory", "lockstep", "fleet")
BUSY_WARNING = 25.0  # % of all cores used by other people's processes during a part: say so


def _versions() -> dict:
    out = {}
    for dist in ("numpy", "mujoco", "pin", "psutil", "rclpy"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out


def _meta(args, argv: list) -> dict:
    return {
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "command": " ".join(["python -m bench.run"] + argv),
        "argv": argv,
        "quick": args.quick,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "cpu_model": _cpu_model(),
        "ros_domain_id": os.environ["ROS_DOMAIN_ID"],
        "loadavg_at_start": [round(x, 2) for x in os.getloadavg()],
        "versions": _versions(),
    }


def _busy():
    """(busy, total) CPU seconds of the whole machine (all cores, /proc/stat) and the CPU
    seconds of this process and its finished children, or None."""
    try:
        f = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:8]]
    except (OSError, ValueError):
        return None
    hz = os.sysconf("SC_CLK_TCK")
    t = os.times()
    idle = f[3] + f[4]  # idle + iowait
    return (sum(f) - idle) / hz, sum(f) / hz, t.user + t.system + t.children_user + t.children_system


def wait_quiet(max_wait: float, threshold: float = 15.0) -> float | None:
    """Wait (up to ``max_wait`` s) until the other processes use < ``threshold``% of all
    cores over one second; returns the busy % last seen (None without /proc/stat)."""
    deadline = time.monotonic() + max_wait
    while True:
        b0 = _busy()
        time.sleep(1.0)
        b1 = _busy()
        if not (b0 and b1) or b1[1] <= b0[1]:
            return None
        busy = 100.0 * ((b1[0] - b0[0]) - (b1[2] - b0[2])) / (b1[1] - b0[1])
        if busy < threshold or time.monotonic() >= deadline:
            return round(busy, 1)
        print(f"[bench]   machine busy ({busy:.0f}% of all cores used by others): waiting", flush=True)
        time.sleep(4.0)


def _machine(busy0) -> dict:
    """How loaded the machine was during a part, as % of all cores: by everything, and by
    other people's processes (everything less this run and the processes it started and
    waited for), plus the load average at its end. Others' work skews the figures."""
    out = {"loadavg_1min": round(os.getloadavg()[0], 2)}
    busy1 = _busy()
    if busy0 and busy1 and busy1[1] > busy0[1]:
        total = busy1[1] - busy0[1]
        out["all_cpus_busy_percent"] = round(100.0 * (busy1[0] - busy0[0]) / total, 1)
        others = (busy1[0] - busy0[0]) - (busy1[2] - busy0[2])
        out["others_busy_percent"] = round(max(0.0, 100.0 * others / total), 1)
    return out


def _cpu_model() -> str | None:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


# ------------------------------------------------------------------------- table


def _f(x, fmt="{:.3g}") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    return fmt.format(x)


def _met(ok) -> str:
    return "—" if ok is None else ("yes" if ok else "NO")


def table(r: dict) -> list:
    """Rows of the summary table: what, figure, baseline, ratio, target, met."""
    rows = []

    def row(what, figure, baseline="—", ratio="—", target="—", met=None):
        rows.append({"what": what, "figure": figure, "baseline": baseline, "ratio": ratio,
                     "target": target, "met": _met(met)})

    def skipped(what, sec):
        row(what, "skipped: " + sec.get("skipped", "failed: " + sec.get("error", "?").splitlines()[0]))

    s = r.get("step", {})
    if "us_per_step" in s:
        us = s["us_per_step"]
        twor = us["twor_sim"]["median"]
        base = []
        if "mujoco" in us:
            base.append(f"MuJoCo mj_step {us['mujoco']['median']:.2f} µs")
        if "pinocchio" in us:
            base.append(f"Pinocchio aba-RK4 {us['pinocchio']['median']:.2f} µs")
        ratio = s.get("ratio_vs_mujoco")
        row("RK4 step, one arm (µs)", f"{twor:.2f}", "; ".join(base) or "—",
            _f(ratio, "{:.2f}× MuJoCo"), "≤ 0.75× MuJoCo", None if ratio is None else ratio <= 0.75)
        if "pinocchio" in us:
            row("  vs Pinocchio aba-RK4", f"{twor:.2f}", f"{us['pinocchio']['median']:.2f} µs",
                _f(s.get("ratio_vs_pinocchio"), "{:.2f}×"))
        if "mujoco_nstep" in us:
            row("  vs MuJoCo mj_step(nstep) C loop", f"{twor:.2f}", f"{us['mujoco_nstep']['median']:.2f} µs",
                _f(s.get("ratio_vs_mujoco_nstep"), "{:.2f}×"))
        tc = s["trajectory_check"]
        devs = [f"{k} {v['position_rad']:.1e} rad" for k, v in tc.items() if isinstance(v, dict)]
        row("  same arm? max |Δθ| over 1 s", ", ".join(devs) or "—", "twor_sim RK4", "—",
            f"≤ {tc['tolerance']:.0e} rad", tc["same_arm"])
        for name, label in (("simulator_step_1000", "Simulator.step(1000), per step (µs)"),
                            ("simulator_step_1", "Simulator.step(1), per call (µs)")):
            v = us[name]["median"]
            row(label, f"{v:.2f}", f"raw RK4 step {twor:.2f} µs", f"{v / twor:.2f}×")
    else:
        skipped("RK4 step, one arm (µs)", s)

    b = r.get("batch", {})
    if "by_n_arms" in b:
        single = b["single_arm_loop_arm_steps_per_s"]
        for n, v in b["by_n_arms"].items():
            target = "≥ 2e6 arm-steps/s" if n == "100000" else "—"
            met = v["arm_steps_per_s"] >= 2e6 if n == "100000" else None
            row(f"batch RK4, N = {int(n):,} (arm-steps/s)", f"{v['arm_steps_per_s']:.3g}",
                f"single-arm loop {single:.3g}", f"{v['ratio_vs_single_arm_loop']:.3g}×", target, met)
    else:
        skipped("batch RK4 (arm-steps/s)", b)

    c = r.get("node_cpu", {})
    if "simulator_node" in c:
        sim, naive = c["simulator_node"]["cpu_percent"], c["naive_node"]["cpu_percent"]
        ratio = c["ratio_vs_naive"]
        row("simulator_node CPU at defaults (% of a core)", f"{sim:.1f}", f"naive node {naive:.1f}",
            f"{ratio:.3f} (1/{1 / ratio:.1f})" if ratio > 0 else "0", "≤ 5 and ≤ 1/8 of naive",
            sim <= 5.0 and ratio <= 1 / 8)
        if "cpu_floor" in c:
            fr = c["ratio_vs_floor"]
            row("  vs CPU floor: bare rclpy JointState publisher, 100 Hz", f"{sim:.1f}",
                f"floor {c['cpu_floor']['cpu_percent']:.1f}", f"{fr:.2f}× floor", "≤ 1.25× floor", fr <= 1.25)
    else:
        skipped("simulator_node CPU (% of a core)", c)

    rt = r.get("realtime", {})
    if "sim_per_wall" in rt:
        row("real time, 10 kHz physics / 1 kHz pub: sim/wall", f"{rt['sim_per_wall']:.5f}", "wall clock",
            "—", "1.000 ± 0.001", abs(rt["sim_per_wall"] - 1.0) <= 0.001)
        p99 = rt["interval_ms"]["p99"]
        floor = rt["timer_floor"]["interval_ms"]["p99"]
        row("  p99 interval between messages, received (ms)", f"{p99:.3f}",
            f"bare 1 kHz sleep loop p99 {floor:.3f}", f"{p99 / floor:.2f}×", "≤ 1.1", p99 <= 1.1)
        row("  p99 interval, at the publisher (ms)", f"{rt['interval_ms_source']['p99']:.3f}",
            f"p50 {rt['interval_ms_source']['p50']:.3f}, max {rt['interval_ms_source']['max']:.2f}")
    else:
        skipped("real-time ceiling", rt)

    f = r.get("fast", {})
    if "sim_seconds_per_wall_second" in f:
        v = f["sim_seconds_per_wall_second"]
        row("fast mode (rtf 0, /clock): sim s per wall s", f"{v:.1f}", "real time 1.0", f"{v:.1f}×", "≥ 100",
            v >= 100)
        if "floor" in f:
            fr = f["ratio_vs_floor"]
            row("  vs fast-mode floor: step + publish back to back, one thread", f"{v:.1f}",
                f"floor {f['floor']['sim_seconds_per_wall_second']:.1f}", f"{fr:.2f}× floor", "≥ 0.8× floor",
                fr >= 0.8)
    else:
        skipped("fast mode", f)

    ls = r.get("lockstep", {})
    if "floor_two_processes" in ls:
        for key, label in (("floor_two_processes", "two processes"), ("floor_one_process", "one process")):
            fl = ls[key]
            row(f"ping-pong, {label}: round trips per wall s", f"{fl['round_trips_per_s']:.0f}",
                f"= {fl['sim_seconds_per_wall_second']:.2f} sim s/wall s at 100 Hz", "—", "reported")
        lk = ls.get("lockstep", {})
        if "skipped" in lk:
            row("lockstep loop (rtf 0): sim s per wall s", "skipped: " + lk["skipped"])
        elif "two_processes" in lk:
            floor = ls["floor_two_processes"]["sim_seconds_per_wall_second"]
            for key, label in (("two_processes", "controller out of process"),
                               ("one_process", "controller in process")):
                v = lk[key]
                row(f"lockstep loop (rtf 0), {label}: sim s per wall s",
                    f"{v['sim_seconds_per_wall_second']:.2f}", f"ping-pong floor {floor:.2f}",
                    f"{v['ratio_vs_floor']:.2f}× floor", "≥ 0.8× floor", v["ratio_vs_floor"] >= 0.8)
    else:
        skipped("lockstep / ping-pong floor", ls)

    fl = r.get("fleet", {})
    if "modes" in fl:
        for mode in fl["modes"]:
            m = fl.get(mode, {})
            if "largest_n_kept" not in m:
                continue
            n = m["largest_n_kept"]
            tried = ", ".join(f"{k}{'✔' if v['ok'] else '✘'}" for k, v in m["runs"].items())
            best = m["runs"].get(str(n), {})
            cpu = best.get("cpu_percent_of_one_core")
            row(f"fleet, {mode.replace('_', ' ')}: most arms in real time, all held", str(n),
                f"tried {tried}" + (f"; CPU {cpu:.0f}% of a core at {n}" if cpu is not None else ""),
                "—", "≥ 16 arms", n >= 16)
    else:
        skipped("fleet (many arms)", fl)

    la = r.get("latency", {})
    if "defaults" in la:
        for label in ("defaults", "publish_1kHz"):
            v = la[label]
            a, re_ = v["applied_ms"], v["reaction_ms"]
            pub = 1000.0 / v["params"].get("publish_rate", 100.0)
            row(f"closed loop, {label}: state published → applied (ms)",
                f"p50 {a['p50']:.2f}, p99 {a['p99']:.2f}",
                f"publish period {pub:g}", f"{a['p50'] / pub:.2f}×", "reported")
            row("  state published → command published (ms)", f"p50 {re_['p50']:.2f}, p99 {re_['p99']:.2f}",
                f"{v['commands']} commands, {v['superseded_commands']} superseded", "—", "reported")
    else:
        skipped("closed-loop latency", la)

    m = r.get("memory", {})
    if "simulator_node" in m:
        for name in ("simulator_node", "gravity_compensation_node"):
            v = m[name]
            row(f"RSS {name}, {m['end_at_s'] / 60:.3g} min vs {m['reference_at_s'] / 60:.2g} min fast (MiB)",
                f"{v['rss_end_mib']:.1f}", f"{v['rss_ref_mib']:.1f}", f"{v['growth_percent']:+.2f}%",
                "within 5%", abs(v["growth_percent"]) <= 5.0)
    else:
        skipped("memory (RSS growth)", m)
    return rows


def print_table(rows: list, file=sys.stdout) -> None:
    cols = ("what", "figure", "baseline", "ratio", "target", "met")
    widths = {c: max(len(c), *(len(str(r[c])) for r in rows)) for c in cols}
    line = "  ".join(c.ljust(widths[c]) for c in cols)
    print(line, file=file)
    print("  ".join("-" * widths[c] for c in cols), file=file)
    for r in rows:
        print("  ".join(str(r[c]).ljust(widths[c]) for c in cols), file=file)


def markdown_table(rows: list) -> str:
    cols = ("what", "figure", "baseline", "ratio", "target", "met")
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        out.append("| " + " | ".join(str(r[c]).replace("|", "\\|") for c in cols) + " |")
    return "\n".join(out)


def _regenerate_args(argv: list) -> str:
    """The flags that shaped a run, less where it wrote its files."""
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a in ("--output", "--results-md"):
            skip = True
        elif not a.startswith(("--output=", "--results-md=")):
            out.append(a)
    return " ".join(out)


def results_markdown(results: dict, rows: list) -> str:
    """bench/RESULTS.md: the table of one run, with the machine and how to regenerate it."""
    m = results["meta"]
    v = m["versions"]
    args = _regenerate_args(m["argv"])
    return f"""# twor_sim benchmark results

Machine: {m['cpu_count']} cores ({m['cpu_model'] or m['machine']}), {m['platform']}, Python {m['python']};
numpy {v['numpy']}, mujoco {v['mujoco']}, pin {v['pin']}, rclpy {v['rclpy']} (ROS 2 Kilted wheels).
Date: {m['date']}. Run took {m['elapsed_s']:.0f} s; load average at start {m['loadavg_at_start']}.

Regenerate: `make bench ARGS="{args} --results-md bench/RESULTS.md"` (writes bench/results.json with every
figure, its method and samples; `make bench` alone runs the normal 2-minute memory soak).

{markdown_table(rows)}

Figures are medians of interleaved repeats; every ratio is against a baseline measured
in the same run. "—" under met? means reported only (no target).
"""


# -------------------------------------------------------------------------- main


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.run", description="twor_sim benchmark suite")
    ap.add_argument("--quick", action="store_true", help="smoke run: every part, very short (seconds)")
    ap.add_argument("--memory-minutes", type=float, default=None,
                    help="length of the memory soak (default 2, quick 0.05; the issue's figure: 10)")
    ap.add_argument("--only", default=",".join(SECTIONS),
                    help=f"comma-separated parts to run (default all: {','.join(SECTIONS)})")
    ap.add_argument("--fleet-seconds", type=float, default=None,
                    help="fleet: wall seconds each arm count must keep real time (default 20, quick 2; "
                         "the issue's figure: 60)")
    ap.add_argument("--fleet-arms", default=None,
                    help="fleet: comma-separated arm counts to try "
                         "(default 1,2,4,8,12,16,24,32,48; quick 2)")
    ap.add_argument("--fleet-modes", default=",".join(nodes.FLEET_MODES),
                    help=f"fleet: ways of hosting the arms (default all: {','.join(nodes.FLEET_MODES)})")
    ap.add_argument("--output", type=Path, default=HERE / "results.json", help="JSON file to write")
    ap.add_argument("--wait-quiet", type=float, default=0.0, metavar="S",
                    help="before each part, wait up to S seconds for the machine to be idle "
                         "(shared machines)")
    ap.add_argument("--markdown", action="store_true", help="also print the table as Markdown")
    ap.add_argument("--results-md", type=Path, default=None,
                    help="also write the table, with the machine and the command, to this Markdown file "
                         "(bench/RESULTS.md holds the reference run)")
    argv = sys.argv[1:] if argv is None else list(argv)
    args = ap.parse_args(argv)
    only = [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = set(only) - set(SECTIONS)
    if unknown:
        ap.error(f"unknown parts: {', '.join(sorted(unknown))}")
    minutes = args.memory_minutes if args.memory_minutes is not None else (0.05 if args.quick else 2.0)
    q = args.quick
    durations = {"node_cpu": 1.0 if q else 20.0, "realtime": 1.0 if q else 30.0,
                 "fast": 1.0 if q else 10.0, "latency": 1.0 if q else 10.0, "lockstep": 1.0 if q else 10.0,
                 "fleet": args.fleet_seconds if args.fleet_seconds is not None else (2.0 if q else 20.0)}
    try:
        default_arms = "2" if q else "1,2,4,8,12,16,24,32,48"
        fleet_arms = [int(x) for x in (args.fleet_arms or default_arms).split(",")]
    except ValueError:
        ap.error("--fleet-arms must be whole numbers separated by commas")
    if not fleet_arms or min(fleet_arms) < 1:
        ap.error("--fleet-arms must be whole numbers >= 1")
    fleet_modes = [m.strip() for m in args.fleet_modes.split(",") if m.strip()]
    if not fleet_modes or set(fleet_modes) - set(nodes.FLEET_MODES):
        ap.error(f"--fleet-modes: choose from {', '.join(nodes.FLEET_MODES)}")

    if q:
        nodes.WARMUP = 0.5
    results: dict = {"meta": _meta(args, argv)}
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="twor_bench_") as tmp:
        logdir = Path(tmp)
        jobs = {
            "step": lambda: core.bench_step(q),
            "batch": lambda: core.bench_batch(q),
            "node_cpu": lambda: nodes.bench_node_cpu(logdir, durations["node_cpu"]),
            "realtime": lambda: nodes.bench_realtime(logdir, durations["realtime"]),
            "fast": lambda: nodes.bench_fast(logdir, durations["fast"]),
            "latency": lambda: nodes.bench_latency(logdir, durations["latency"]),
            "memory": lambda: nodes.bench_memory(logdir, minutes),
            "lockstep": lambda: nodes.bench_lockstep(logdir, durations["lockstep"]),
            "fleet": lambda: nodes.bench_fleet(logdir, durations["fleet"], fleet_arms, fleet_modes,
                                               start_at=1 if q else 8),
        }
        for name in SECTIONS:
            if name not in only:
                results[name] = {"skipped": "not selected (--only)"}
                continue
            node_reason = nodes.nodes_available() if name in nodes.NODE_PARTS else None
            if node_reason:
                results[name] = {"skipped": node_reason}
                print(f"[bench] {name}: skipped ({node_reason})", flush=True)
                continue
            quiet = wait_quiet(args.wait_quiet) if args.wait_quiet > 0 else None
            print(f"[bench] {name} ...", flush=True)
            t0 = time.monotonic()
            busy0 = _busy()
            try:
                results[name] = jobs[name]()
            except BenchError as e:
                results[name] = {"error": str(e)}
                print(f"[bench] {name} failed: {e}", flush=True)
            except Exception as e:  # keep going: one broken part must not lose the others
                results[name] = {"error": f"{type(e).__name__}: {e}", "traceback": traceback.format_exc()}
                print(f"[bench] {name} failed:\n{traceback.format_exc()}", flush=True)
            results[name]["elapsed_s"] = round(time.monotonic() - t0, 2)
            results[name]["machine"] = _machine(busy0)
            if quiet is not None:
                results[name]["machine"]["others_busy_percent_before"] = quiet
    results["meta"]["elapsed_s"] = round(time.monotonic() - started, 1)
    rows = table(results)
    results["table"] = rows
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(results, indent=2, default=float) + "\n")
    print()
    print_table(rows)
    if args.markdown:
        print()
        print(markdown_table(rows))
    busy = {name: results[name]["machine"].get("others_busy_percent", 0.0) for name in SECTIONS
            if "machine" in results.get(name, {})}
    loaded = [f"{name} {pct:.0f}%" for name, pct in busy.items() if pct > BUSY_WARNING]
    if loaded:
        print(f"\n[bench] other processes used a large share of the cores during: {', '.join(loaded)}; "
              "those figures are unreliable (rerun on a quieter machine, or with --wait-quiet 120)")
    if args.results_md is not None:
        args.results_md.write_text(results_markdown(results, rows))
        print(f"\n[bench] table written to {args.results_md}")
    print(f"\n[bench] {results['meta']['elapsed_s']:.0f} s; results in {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
