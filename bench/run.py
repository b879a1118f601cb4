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

from twor_sim import discovery  # noqa: E402

discovery.apply()  # the project's discovery profile (0.5 s announcements), unless one is set

import argparse  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
from importlib import metadata  # noqa: E402
from pathlib import Path  # noqa: E402

from . import fleet_part, nodes  # noqa: E402
from .procs import BenchError  # noqa: E402
from .sections import SECTIONS, Run, table_rows  # noqa: E402
from .table import markdown_table, print_table  # noqa: E402

HERE = Path(__file__).resolve().parent
BUSY_WARNING = 25.0  # % of all cores used by other people's processes during a part: say so


def _versions() -> dict:
    out = {}
    for dist in ("numpy", "mujoco", "gymnasium", "pin", "psutil", "rclpy"):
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


# ------------------------------------------------------------------- the results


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


def with_kept_sections(table: str, path: Path) -> str:
    """``table`` (a run's head of bench/RESULTS.md) followed by the ``## `` sections the file at
    ``path`` already has (written by hand, or by other runs): a run replaces only the head."""
    old = path.read_text() if path.exists() else ""
    start = old.find("\n## ")
    return table if start < 0 else table.rstrip("\n") + "\n" + old[start:]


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
                    help="length of the memory soak (default 2, quick 0.05; the full figure: 10)")
    ap.add_argument("--only", default=",".join(SECTIONS),
                    help=f"comma-separated parts to run (default all: {','.join(SECTIONS)})")
    ap.add_argument("--fleet-seconds", type=float, default=None,
                    help="fleet: wall seconds each arm count must keep real time (default 20, quick 2; "
                         "the full figure: 60)")
    ap.add_argument("--fleet-arms", default=None,
                    help="fleet: comma-separated arm counts to try "
                         "(default 1,2,4,8,12,16,24,32,48; quick 2)")
    ap.add_argument("--fleet-modes", default=",".join(fleet_part.FLEET_MODES),
                    help=f"fleet: ways of hosting the arms (default all: {','.join(fleet_part.FLEET_MODES)})")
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
    try:
        default_arms = "2" if args.quick else "1,2,4,8,12,16,24,32,48"
        fleet_arms = [int(x) for x in (args.fleet_arms or default_arms).split(",")]
    except ValueError:
        ap.error("--fleet-arms must be whole numbers separated by commas")
    if not fleet_arms or min(fleet_arms) < 1:
        ap.error("--fleet-arms must be whole numbers >= 1")
    fleet_modes = [m.strip() for m in args.fleet_modes.split(",") if m.strip()]
    if not fleet_modes or set(fleet_modes) - set(fleet_part.FLEET_MODES):
        ap.error(f"--fleet-modes: choose from {', '.join(fleet_part.FLEET_MODES)}")

    if args.quick:
        nodes.WARMUP = 0.5
    results: dict = {"meta": _meta(args, argv)}
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="twor_bench_") as tmp:
        run = Run(Path(tmp), args.quick, minutes, args.fleet_seconds, fleet_arms, fleet_modes)
        for name, section in SECTIONS.items():
            if name not in only:
                results[name] = {"skipped": "not selected (--only)"}
                continue
            node_reason = nodes.nodes_available() if section.ros else None
            if node_reason:
                results[name] = {"skipped": node_reason}
                print(f"[bench] {name}: skipped ({node_reason})", flush=True)
                continue
            quiet = wait_quiet(args.wait_quiet) if args.wait_quiet > 0 else None
            print(f"[bench] {name} ...", flush=True)
            t0 = time.monotonic()
            busy0 = _busy()
            try:
                results[name] = section.run(run)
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
    rows = table_rows(results)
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
        args.results_md.write_text(with_kept_sections(results_markdown(results, rows), args.results_md))
        print(f"\n[bench] table written to {args.results_md} (its ## sections kept)")
    print(f"\n[bench] {results['meta']['elapsed_s']:.0f} s; results in {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
