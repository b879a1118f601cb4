"""Profile the lockstep loop, both processes at once, with py-spy (bench/requirements.txt):

    python -m bench.profile [--seconds 12] [--rate 200] [--out DIR] [--top 12]

Starts simulator_node (``lockstep: true``, ``real_time_factor: 0``) and
gravity_compensation_node as two processes (:mod:`bench.procs`: DDS on loopback, the
benchmark's domain), lets the loop run ``--settle`` s (8), then records both with ``py-spy record
--threads`` (on-CPU samples only; needs ptrace rights: root, or ``ptrace_scope`` 0) for
``--seconds`` and prints, per process, the share of samples in each thread and in the
functions that hold the most samples (inclusive: anywhere on the stack; self: on top).
The raw collapsed stacks are left in ``--out`` for flame graphs.
"""

from __future__ import annotations

import argparse
import collections
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from twor_sim import discovery

from .nodes import CTRL, SIM
from .procs import Processes, ros_args

#: Frames every sample of a node's main thread has (start-up and spin loop): left out of "inclusive".
OUTER = {"_run_module_as_main (<frozen runpy>)", "_run_code (<frozen runpy>)", "run_node (runtime.py)",
         "_run_node (runtime.py)", "spin_until_shutdown (runtime.py)"}


def summarize(collapsed: str, top: int) -> dict:
    """Shares (% of all samples) by thread, by function anywhere on the stack and on top."""
    total, threads, inclusive, own = 0, collections.Counter(), collections.Counter(), collections.Counter()
    for line in collapsed.splitlines():
        stack, _, count = line.rpartition(" ")
        if not stack:
            continue
        n = int(count)
        frames = stack.split(";")
        total += n
        threads[frames[0]] += n
        names = [_name(f) for f in frames[1:]]
        for name in set(names) - OUTER:
            inclusive[name] += n
        if names:
            own[names[-1]] += n

    def pct(c):
        return [(k, round(100.0 * v / total, 1)) for k, v in c.most_common(top)]

    return {"samples": total, "threads": pct(threads), "inclusive": pct(inclusive), "self": pct(own)}


def _name(frame: str) -> str:
    """``func (path/file.py:12)`` -> ``func (file.py)``; ``<module>`` frames keep their file."""
    func, _, where = frame.partition(" (")
    return f"{func} ({where.split(':')[0].rsplit('/', 1)[-1]})" if where else func


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.profile", description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=int, default=12)
    ap.add_argument("--rate", type=int, default=200, help="samples per second")
    ap.add_argument("--out", type=Path, default=None, help="directory for the collapsed stacks")
    ap.add_argument("--top", type=int, default=12)
    ap.add_argument("--settle", type=float, default=8.0, help="seconds of the loop before recording")
    args = ap.parse_args(argv)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = os.environ.get("ROS_DOMAIN_ID") or "43"
    discovery.apply()  # the project's discovery profile, unless one is set
    spy = shutil.which("py-spy") or str(Path(sys.executable).parent / "py-spy")
    out = args.out or Path(tempfile.mkdtemp(prefix="twor_profile_"))
    out.mkdir(parents=True, exist_ok=True)
    with Processes(out) as ps:
        procs = {"simulator": ps.start("simulator", ["-m", SIM, *ros_args(
                     {"lockstep": True, "real_time_factor": 0.0, "publish_clock": True})]),
                 "controller": ps.start("controller", ["-m", CTRL])}
        time.sleep(args.settle)  # start-up (imports, discovery) out of the profile
        ps.check_alive()
        spies = {name: subprocess.Popen(
            [spy, "record", "--pid", str(p.pid), "--rate", str(args.rate), "--duration", str(args.seconds),
             "--threads", "--format", "raw", "--output", str(out / f"{name}.txt"), "--nonblocking"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for name, p in procs.items()}
        for name, s in spies.items():
            _, err = s.communicate(timeout=args.seconds + 60.0)
            if s.returncode != 0:
                print(f"py-spy on {name} failed: {err.decode(errors='replace')[-500:]}", file=sys.stderr)
                return 1
    for name in procs:
        r = summarize((out / f"{name}.txt").read_text(), args.top)
        print(f"\n== {name}: {r['samples']} on-CPU samples at {args.rate} Hz over {args.seconds:g} s")
        for title in ("threads", "inclusive", "self"):
            print(f"  {title}:")
            for k, v in r[title]:
                print(f"    {v:5.1f} %  {k}")
    print(f"\ncollapsed stacks in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
