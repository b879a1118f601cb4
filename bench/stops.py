"""Stops by the hundred: the installed executables started and stopped at seeded random
moments under a CPU hog on both cores, every exit checked (``python -m bench.stops``).

A stop is *clean* when the process is gone within ``exit_limit`` s (5 s: under the hog) of
the first signal, with status 0 and nothing on stdout or stderr a user would read as a crash
(:data:`CRASH_WORDS`). Each stop draws, from one seeded ``random.Random``: a scenario
(:data:`SCENARIOS`: the simulator at its defaults, as fast as possible with ``/clock``, in
lockstep with no controller, in lockstep with a controller answering; the two controllers
fed by a simulator; the viewer with a page open), the moment (half of them 0.1–3 s after
exec: under load mostly during the start-up imports, before the first sample; half 0–1.5 s
after the node is up, i.e. has logged its first line), and the signals (SIGINT,
SIGTERM, or two of them 0–50 ms apart). A few workers run side by side, each in namespaces
of its own; the partners a scenario needs (the simulator feeding a controller, the
controller answering a lockstep simulator) run for the whole run and are stopped, and
checked, at the end.

Here "after exec" counts from the moment the process has set its own signal handling (read
from /proc: it catches SIGTERM), recorded per stop and reported as a maximum; the moments
before it are :func:`early_stops`'. The executables set it first thing (the signals held
from the scripts' sh header on, then :mod:`twor_sim.ros.process.signals`, standard library
only): on a quiet machine within about 30 ms of exec.

:func:`early_stops` counts from exec itself: one signal 0–0.5 s after exec of each start
(the issue's figure, ``--early 100``: the executables ``pip install``-ed into a venv of their
own, :func:`pip_install`), every one a clean exit 0 or, when it came before the interpreter
held or caught it (the scripts' sh header), the signal's default death, never a traceback.

The driver (:func:`run_stops`) is also the stop-stress test's (test/ros/test_stop_stress.py).
Here: ``python -m bench.stops --stops 1000`` builds the package with colcon into a temporary
workspace (or takes ``--install PREFIX``), runs the stops under the hog (then
``--fleet-stops`` of a 16-arm ``fleet_node``, :data:`FLEET_16`), prints the count of bad
exits and the slowest stop, and with ``--results-md`` replaces its section of that file.
"""

from __future__ import annotations

import argparse
import os
import random
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from twor_sim import discovery

REPO = Path(__file__).resolve().parent.parent

__all__ = ["CRASH_WORDS", "SCENARIOS", "FLEET_16", "Stop", "StopReport", "cpu_hog", "run_stops",
           "colcon_build", "installed_env", "EXECUTABLES", "EarlyStop", "early_stops", "pip_install"]

#: What a user reads as a crash, on stdout or stderr.
CRASH_WORDS = ("Traceback", "Segmentation", "Fatal Python error", "Exception ignored", "core dumped")
#: Wall seconds from the first signal to the process gone (the limit under a two-core hog).
EXIT_LIMIT = 5.0
#: Wall seconds a node may take to come up (its first log line) under the hog.
UP_TIMEOUT = 30.0


@dataclass(frozen=True)
class Scenario:
    name: str
    executable: str
    params: tuple[str, ...] = ()
    partner: tuple[str, tuple[str, ...]] | None = None  # (executable, params) run beside it
    page: bool = False  # open the viewer's page (a viser client) as soon as it serves
    after_exec: float = 3.0  # the latest moment (s after exec) of a signal counted from exec


SCENARIOS = (
    Scenario("simulator_defaults", "simulator_node"),
    Scenario("simulator_fast_clock", "simulator_node", ("real_time_factor:=0.0", "publish_clock:=true")),
    Scenario("simulator_lockstep_waiting", "simulator_node", ("lockstep:=true",)),
    Scenario("simulator_lockstep_answered", "simulator_node", ("lockstep:=true", "real_time_factor:=0.0"),
             partner=("gravity_compensation_node", ())),
    Scenario("gravity_compensation_fed", "gravity_compensation_node", (),
             partner=("simulator_node", ("publish_rate:=200.0",))),
    Scenario("computed_torque_fed", "computed_torque_node", (),
             partner=("simulator_node", ("publish_rate:=200.0",))),
    Scenario("viewer_page_open", "viewer_node", (), partner=("simulator_node", ()), page=True),
)
#: 16 arms in one process (32 nodes and the fleet node; the issue's ``ros2 launch ... arms:=16``
#: in one process), stopped while it is being built (its first log line is its first arm's,
#: and under the hog the rest take seconds) or running: run on its own, a few times.
FLEET_16 = Scenario("fleet_16_arms", "fleet_node", ("arms:=16",), after_exec=15.0)


@dataclass
class Stop:
    """One start and stop, and how it ended."""

    scenario: str
    signals: tuple[str, ...]
    delay: float  # s after exec (or after it is up) of the first signal
    gap: float = 0.0  # s between two signals
    running: bool = False  # delay counted from the node's first log line, not from exec
    ready: float | None = None  # s from exec until the process caught SIGTERM (its handler set)
    returncode: int | None = None
    seconds: float | None = None  # first signal to exit; None: still there after the limit
    crash: str = ""  # the first crash word in its output
    tail: str = ""

    @property
    def bad(self) -> bool:
        return self.returncode != 0 or self.seconds is None or bool(self.crash)

    def line(self) -> str:
        took = ("did not exit" if self.seconds is None
                else f"exit {self.returncode} after {self.seconds:.2f} s")
        gap = f" {self.gap * 1e3:.0f} ms apart" if len(self.signals) > 1 else ""
        crash = f", printed {self.crash!r}" if self.crash else ""
        since = "up" if self.running else "exec"
        what = f"{'+'.join(self.signals)}{gap} {self.delay:.2f} s after {since}"
        return f"{self.scenario}: {what}: {took}{crash}"


@dataclass
class StopReport:
    seed: int
    stops: list[Stop] = field(default_factory=list)
    wall: float = 0.0

    @property
    def bad(self) -> list[Stop]:
        return [s for s in self.stops if s.bad]

    @property
    def slowest(self) -> Stop | None:
        done = [s for s in self.stops if s.seconds is not None]
        return max(done, key=lambda s: s.seconds) if done else None

    def summary(self) -> str:
        slow = self.slowest
        slowest = "none" if slow is None else f"{slow.seconds:.2f} s ({slow.line()})"
        by = {}
        for s in self.stops:
            key = "partners" if s.scenario.startswith("partner ") else s.scenario
            by.setdefault(key, [0, 0])[0] += 1
            by[key][1] += s.bad
        per = ", ".join(f"{k} {n - b}/{n}" for k, (n, b) in sorted(by.items()))
        ready = [s.ready for s in self.stops if s.ready is not None]
        owns = f"; exec to own signal handling: max {max(ready):.3f} s" if ready else ""
        return (f"seed {self.seed}: {len(self.bad)} bad of {len(self.stops)} stops in {self.wall:.0f} s; "
                f"slowest stop {slowest}{owns}; clean per scenario: {per}")


class cpu_hog:
    """``n`` busy-loop processes (one per core by default; 0: none) for the ``with`` block,
    killed by their pids on exit."""

    def __init__(self, n: int | None = None) -> None:
        self.n = (os.cpu_count() or 2) if n is None else n
        self.procs: list[subprocess.Popen] = []

    def __enter__(self) -> cpu_hog:
        self.procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(self.n)]
        return self

    def __exit__(self, *exc) -> None:
        for p in self.procs:
            p.kill()
        for p in self.procs:
            p.wait()


def _owns_signals(proc: subprocess.Popen, timeout: float = UP_TIMEOUT) -> float | None:
    """Wall seconds from exec until ``proc`` catches SIGTERM (``SigCgt`` in /proc: the
    executable's own handler is set), polled every 2 ms; None if it never does."""
    t0 = time.monotonic()
    bit = 1 << (signal.SIGTERM - 1)
    while proc.poll() is None and time.monotonic() - t0 < timeout:
        try:
            with open(f"/proc/{proc.pid}/status") as f:
                caught = next((int(line.split()[1], 16) for line in f if line.startswith("SigCgt:")), 0)
        except OSError:
            return None
        if caught & bit:
            return time.monotonic() - t0
        time.sleep(0.002)
    return None


def _read(proc: subprocess.Popen) -> str:
    with open(proc.log.name) as f:
        return f.read()


def _stacks(pid: int) -> str:
    """Every thread's stack of a process that outlived the limit (``py-spy dump``, from
    bench/requirements.txt; nothing when py-spy is missing or cannot attach)."""
    spy = shutil.which("py-spy") or str(Path(sys.executable).with_name("py-spy"))
    try:
        out = subprocess.run([spy, "dump", "--pid", str(pid)], capture_output=True, text=True, timeout=15)
    except (OSError, subprocess.TimeoutExpired):
        return ""
    return f"\n--- py-spy dump of the process that did not exit (pid {pid}) ---\n{out.stdout}{out.stderr}"


def _crash_word(text: str) -> str:
    return next((w for w in CRASH_WORDS if w in text), "")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _open_page(port: int, stop: threading.Event) -> None:
    """A viser client on the viewer's port, reading what it sends, until ``stop`` or the
    server goes (the browser page, without a browser)."""
    try:
        import viser
        from websockets.sync.client import connect
    except ImportError:
        return
    deadline = time.monotonic() + 30.0
    while not stop.is_set() and time.monotonic() < deadline:
        try:
            with connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"],
                         open_timeout=2.0, max_size=None) as ws:
                while not stop.is_set():
                    try:
                        ws.recv(timeout=0.2)
                    except TimeoutError:
                        continue
        except Exception:  # not serving yet, or gone: try again until stopped
            stop.wait(0.1)
        else:
            return


class _Runner:
    def __init__(self, bindir: Path, env: dict, logdir: Path, exit_limit: float) -> None:
        self.bindir, self.env, self.logdir, self.exit_limit = bindir, env, logdir, exit_limit
        self.partners: dict[str, subprocess.Popen] = {}
        self.lock = threading.Lock()
        self.count = 0

    def popen(self, executable: str, params, namespace: str) -> subprocess.Popen:
        cmd = [str(self.bindir / executable), "--ros-args", "-r", f"__ns:={namespace}"]
        for p in params:
            cmd += ["-p", p]
        with self.lock:
            self.count += 1
            log = self.logdir / f"{self.count:05d}_{executable}.log"
        out = open(log, "w+")  # noqa: SIM115 (closed in finish())
        proc = subprocess.Popen(cmd, env=self.env, cwd=self.logdir, stdin=subprocess.DEVNULL, stdout=out,
                                stderr=subprocess.STDOUT, text=True)
        proc.log = out
        return proc

    def finish(self, proc: subprocess.Popen, stop: Stop, first_signal_at: float) -> Stop:
        try:
            proc.wait(timeout=max(0.0, first_signal_at + self.exit_limit - time.monotonic()))
            stop.seconds = time.monotonic() - first_signal_at
        except subprocess.TimeoutExpired:
            stack = _stacks(proc.pid)  # where it is stuck, before it is killed
            proc.kill()
            proc.wait()
        else:
            stack = ""
        stop.returncode = proc.returncode if stop.seconds is not None else None
        proc.log.seek(0)
        text = proc.log.read()
        proc.log.close()
        stop.crash = _crash_word(text)
        stop.tail = text[-3000:] + stack
        return stop

    def partner(self, scenario: Scenario, namespace: str) -> None:
        if scenario.partner is not None and namespace not in self.partners:
            executable, params = scenario.partner
            self.partners[namespace] = self.popen(executable, params, namespace)

    def one(self, scenario: Scenario, namespace: str, rng: random.Random) -> Stop:
        self.partner(scenario, namespace)
        kind = rng.choice(("SIGINT", "SIGTERM", "double"))
        if kind == "double":
            signals = (rng.choice(("SIGINT", "SIGTERM")), rng.choice(("SIGINT", "SIGTERM")))
            gap = rng.uniform(0.0, 0.05)
        else:
            signals, gap = (kind,), 0.0
        running = rng.random() < 0.5  # else counted from exec: mostly the start-up imports under load
        delay = rng.uniform(0.0, 1.5) if running else rng.uniform(0.1, scenario.after_exec)
        stop = Stop(scenario.name, signals, delay, gap, running)
        params = list(scenario.params)
        port = None
        if scenario.executable == "viewer_node":
            port = _free_port()
            params.append(f"port:={port}")
        t0 = time.monotonic()
        proc = self.popen(scenario.executable, params, namespace)
        stop.ready = _owns_signals(proc)  # before this no program can take a signal (see module doc)
        t0 = t0 + stop.ready if stop.ready is not None else t0
        page_stop = threading.Event()
        page = None
        if scenario.page:
            page = threading.Thread(target=_open_page, args=(port, page_stop), daemon=True)
            page.start()
        try:
            if running:  # from its first log line (every node logs one when it is up)
                deadline = time.monotonic() + UP_TIMEOUT
                while proc.poll() is None and "[INFO]" not in _read(proc) and time.monotonic() < deadline:
                    time.sleep(0.02)  # polling a log file, with a deadline
                t0 = time.monotonic()
            time.sleep(max(0.0, t0 + delay - time.monotonic()))  # the moment under test, not a wait
            first = time.monotonic()
            if proc.poll() is None:
                proc.send_signal(getattr(signal, signals[0]))
                if len(signals) > 1:
                    time.sleep(gap)  # the spacing under test
                    if proc.poll() is None:
                        proc.send_signal(getattr(signal, signals[1]))
            return self.finish(proc, stop, first)
        finally:
            page_stop.set()
            if page is not None:
                page.join(5.0)
            if proc.poll() is None:
                proc.kill()
                proc.wait()

    def stop_partners(self) -> list[Stop]:
        stops = []
        for ns, proc in self.partners.items():
            stop = Stop(f"partner {Path(proc.args[0]).name} {ns}", ("SIGINT",), 0.0)
            first = time.monotonic()
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
            stops.append(self.finish(proc, stop, first))
        self.partners.clear()
        return stops


def run_stops(bindir: Path, env: dict, count: int, seed: int, logdir: Path, workers: int = 3,
              exit_limit: float = EXIT_LIMIT, progress=None, scenarios=SCENARIOS) -> StopReport:
    """``count`` stops of the executables in ``bindir`` (run with ``env``), ``workers`` at a
    time, each a scenario of ``scenarios`` drawn from ``seed``; the partners' final stops
    are added to the report. Bounded: every process is gone (killed if need be) within
    ``exit_limit`` s of its signal."""
    logdir.mkdir(parents=True, exist_ok=True)
    report = StopReport(seed)
    runner = _Runner(bindir, env, logdir, exit_limit)
    t0 = time.monotonic()

    def work(i: int, n: int) -> None:
        rng = random.Random(seed * 1000 + i)
        order: list[Scenario] = []
        for _ in range(n):
            if not order:
                order = list(scenarios)
                rng.shuffle(order)
            scenario = order.pop()
            stop = runner.one(scenario, f"/stop{i}_{scenario.name}", rng)
            with runner.lock:
                report.stops.append(stop)
            if progress is not None:
                progress(stop, len(report.stops))

    shares = [count // workers + (i < count % workers) for i in range(workers)]
    threads = [threading.Thread(target=work, args=(i, n), daemon=True) for i, n in enumerate(shares)]
    try:
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        report.stops += runner.stop_partners()
        report.wall = time.monotonic() - t0
    return report


# ------------------------------------------------------ early stops, from exec (pip)
#: The installed executables (scripts/).
EXECUTABLES = ("simulator_node", "gravity_compensation_node", "computed_torque_node", "viewer_node",
               "fleet_node")


@dataclass
class EarlyStop:
    """One start of an executable and one signal ``delay`` s after its exec."""

    executable: str
    signal: str
    delay: float
    ours: float | None = None  # s after exec when its own code first held or caught SIGINT/SIGTERM
    returncode: int | None = None
    output: str = ""
    stuck: str = ""  # a process still there after EXIT_LIMIT: what it ran, its state and stacks

    @property
    def bad(self) -> bool:
        """A crash word (a traceback) is always bad, and so is a process still there after
        :data:`EXIT_LIMIT`; else exit 0, or the signal's default death (no output) when it
        came before any code of the executable's own had held or caught it (the shell, the
        interpreter starting: nothing a program can change)."""
        if self.returncode is None or _crash_word(self.output):
            return True
        if self.returncode == 0:
            return False
        before_ours = self.ours is None or self.delay < self.ours
        default_death = self.returncode == -getattr(signal, self.signal)
        return not (default_death and before_ours and not self.output.strip())

    def line(self) -> str:
        ours = "never" if self.ours is None else f"{self.ours:.3f} s"
        crash = _crash_word(self.output)
        said = f", printed {crash!r}" if crash else ""
        stuck = f"; still running after {EXIT_LIMIT:g} s: {self.stuck}" if self.stuck else ""
        return (f"{self.executable}: {self.signal} {self.delay:.3f} s after exec (own handling from {ours}): "
                f"exit {self.returncode}{said}{stuck}")


def _where(pid: int) -> str:
    """What process ``pid`` runs and where it waits: its command line, state and signal
    masks (/proc), and every thread's stack when it is the interpreter (py-spy)."""
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        rows = Path(f"/proc/{pid}/status").read_text().splitlines()
        wchan = Path(f"/proc/{pid}/wchan").read_text()
    except OSError:
        return "(gone)"
    keep = ("State", "Threads", "SigPnd", "ShdPnd", "SigBlk", "SigIgn", "SigCgt")
    status = "; ".join(r.replace(":\t", " ") for r in rows if r.split(":")[0] in keep)
    return f"{cmd.strip()} | {status} | wchan {wchan}{_stacks(pid) if 'python' in cmd else ''}"


def _own_mask(pid: int) -> bool:
    """Whether process ``pid`` is the interpreter (not yet the sh of the scripts' header,
    which holds every signal around a fork, nor env) and its own code has taken SIGINT and
    SIGTERM: it holds either (SigBlk) or catches SIGTERM (SigCgt; the interpreter catches
    SIGINT itself, for its KeyboardInterrupt, but never SIGTERM)."""
    if not os.path.basename(os.path.realpath(f"/proc/{pid}/exe")).startswith("python"):
        return False
    with open(f"/proc/{pid}/status") as f:
        rows = (line.partition(":\t") for line in f)
        masks = {k: int(v, 16) for k, _, v in rows if k in ("SigBlk", "SigCgt")}
    held = masks.get("SigBlk", 0) & ((1 << (signal.SIGINT - 1)) | (1 << (signal.SIGTERM - 1)))
    return bool(held or masks.get("SigCgt", 0) & (1 << (signal.SIGTERM - 1)))


def early_stops(bindir: Path, env: dict, count: int, seed: int, window: float = 0.5,
                executables=EXECUTABLES, progress=None) -> list[EarlyStop]:
    """``count`` starts of the executables in ``bindir``, one at a time, each sent SIGINT or
    SIGTERM at a seeded random moment 0–``window`` s after exec (the issue's figure: 0–0.5 s),
    while a thread polls /proc every ms for the moment its own code holds or catches them."""
    rng = random.Random(seed)
    stops = []
    for _ in range(count):
        stop = EarlyStop(rng.choice(executables), rng.choice(("SIGINT", "SIGTERM")), rng.uniform(0.0, window))
        t0 = time.monotonic()
        proc = subprocess.Popen([str(bindir / stop.executable)], env=env, stdin=subprocess.DEVNULL,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        done = threading.Event()

        def watch(proc=proc, stop=stop, t0=t0, done=done) -> None:
            while not done.is_set() and proc.poll() is None:
                try:
                    if _own_mask(proc.pid):
                        stop.ours = time.monotonic() - t0
                        return
                except (OSError, ValueError):  # gone
                    return
                time.sleep(0.001)

        watcher = threading.Thread(target=watch, daemon=True)
        watcher.start()
        time.sleep(max(0.0, t0 + stop.delay - time.monotonic()))  # the moment under test, not a wait
        stop.delay = time.monotonic() - t0  # as sent
        if proc.poll() is None:
            proc.send_signal(getattr(signal, stop.signal))
        try:
            stop.output, _ = proc.communicate(timeout=EXIT_LIMIT)
            stop.returncode = proc.returncode
        except subprocess.TimeoutExpired:  # bad: say what the process was doing, then end it
            stop.stuck = _where(proc.pid)
            proc.kill()
            out, _ = proc.communicate()
            stop.output = (stop.output or "") + out
        done.set()
        watcher.join()
        stops.append(stop)
        if progress is not None:
            progress(stop, len(stops))
    return stops


def pip_install(dest: Path, source: Path = REPO, editable: bool = False) -> tuple[Path, dict]:
    """``source`` installed by ``pip install [-e]`` (no dependencies, no build isolation) into a
    new venv at ``dest`` that has this one's packages (its lib/ and share/ mirrored as
    symlinks: the ROS wheels, their libraries and .pth files) and the same base interpreter;
    the venv's bin/ (the executables, as pip writes them) and the environment to run them
    in (no PYTHONPATH: the installed copy; DDS on loopback)."""
    venv = Path(sys.prefix)
    base = getattr(sys, "_base_executable", sys.executable)
    subprocess.run([base, "-m", "venv", "--without-pip", str(dest)], check=True, capture_output=True,
                   timeout=120)
    shutil.rmtree(dest / "lib")
    subprocess.run(["cp", "-as", str(venv / "lib"), str(venv / "share"), str(dest)], check=True, timeout=600)
    src = dest / "src" / "twor_sim"
    shutil.copytree(source, src, ignore=lambda d, names: [n for n in names if n in _NOT_SOURCE
                                                           or n.endswith(".egg-info")])
    cmd = [str(dest / "bin" / "python"), "-m", "pip", "install", "--quiet", "--no-deps",
           "--no-build-isolation", "--no-index", *(["-e"] if editable else []), str(src)]
    subprocess.run(cmd, check=True, capture_output=True, timeout=600, cwd=dest)
    # As a user's shell has it: not the test's paths, nor what the ROS wheels' .pth set (it runs again).
    gone = ("PYTHONPATH", "_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")
    env = {k: v for k, v in os.environ.items() if k not in gone}
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("ROS_DOMAIN_ID", "45")
    env["PYTHONUNBUFFERED"] = "1"
    return dest / "bin", env


# ---------------------------------------------------------------------- the bench
_NOT_SOURCE = {".venv", ".git", "build", "install", "log", "__pycache__", ".pytest_cache", ".hypothesis"}


def colcon_build(ws: Path) -> Path:
    """This checkout built and installed by ``colcon build`` into workspace ``ws``; the
    package's install prefix."""
    shutil.copytree(REPO, ws / "src" / "twor_sim",
                    ignore=lambda d, names: [n for n in names if n in _NOT_SOURCE or n.endswith(".egg-info")])
    colcon = shutil.which("colcon", path=str(Path(sys.executable).parent)) or "colcon"
    subprocess.run([colcon, "--log-base", str(ws / "log"), "build", "--base-paths", str(ws / "src"),
                    "--build-base", str(ws / "build"), "--install-base", str(ws / "install")],
                   cwd=ws, check=True, capture_output=True, timeout=600)
    return ws / "install" / "twor_sim"


def installed_env(prefix: Path) -> dict:
    """As ``ros2 run`` would run them (the install's site-packages, its ament prefix), DDS
    on loopback."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(next((prefix / "lib").glob("python3*/site-packages")))
    before = env.get("AMENT_PREFIX_PATH")
    env["AMENT_PREFIX_PATH"] = f"{prefix}:{before}" if before else str(prefix)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("ROS_DOMAIN_ID", "45")
    env["PYTHONUNBUFFERED"] = "1"
    discovery.apply(env)  # the project's discovery profile, unless one is set
    return env


SECTION = "## Stops under a CPU hog, its own run"


def results_section(report: StopReport, hog: int, workers: int) -> str:
    slow = report.slowest
    fleet = sum(s.scenario == FLEET_16.name for s in report.stops)
    own = sum(not s.scenario.startswith("partner") for s in report.stops) - fleet
    lines = [SECTION, "",
             f"`python -m bench.stops --stops {own} --fleet-stops {fleet}"
             f" --seed {report.seed}` on {os.cpu_count()} cores, {hog} busy-loop processes, {workers} "
             f"stops at a time; {time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}.", "",
             "| what | figure | limit |", "|---|---|---|",
             f"| stops (incl. the partners' final ones) | {len(report.stops)} | — |",
             f"| bad exits | {len(report.bad)} | 0 |",
             f"| slowest stop, first signal to exit (s) | {slow.seconds:.2f} | {EXIT_LIMIT:g} |"
             if slow else "| slowest stop | — | — |",
             f"| run took (s) | {report.wall:.0f} | — |", "",
             report.summary(), ""]
    lines += [f"- bad: {s.line()}" for s in report.bad[:20]]
    return "\n".join(lines) + "\n"


def replace_section(path: Path, section: str) -> None:
    text = path.read_text() if path.exists() else ""
    pattern = re.compile(re.escape(SECTION) + r".*?(?=\n## |\Z)", re.S)
    if SECTION in text:
        text = pattern.sub(lambda m: section.rstrip("\n"), text)
    else:
        text = text.rstrip("\n") + "\n\n" + section
    path.write_text(text if text.endswith("\n") else text + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.stops", description=__doc__.split("\n\n")[0])
    ap.add_argument("--stops", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--workers", type=int, default=3)
    ap.add_argument("--fleet-stops", type=int, default=10,
                    help="stops of a 16-arm fleet_node, one at a time, after the others")
    ap.add_argument("--hog", type=int, default=os.cpu_count() or 2,
                    help="busy-loop processes (default: one per core)")
    ap.add_argument("--install", type=Path, default=None,
                    help="an installed twor_sim prefix (default: colcon build)")
    ap.add_argument("--results-md", type=Path, default=None)
    ap.add_argument("--early", type=int, default=0, metavar="N",
                    help="instead: N signals 0-0.5 s after exec of the pip-installed executables")
    ap.add_argument("--source", type=Path, default=REPO, help="with --early: the checkout to pip install")
    ap.add_argument("--editable", action="store_true", help="with --early: pip install -e")
    args = ap.parse_args(argv)
    seed = args.seed if args.seed is not None else random.SystemRandom().randrange(1 << 30)
    if args.early:
        return _early_main(args, seed)
    with tempfile.TemporaryDirectory(prefix="twor_stops_") as tmp:
        tmp = Path(tmp)
        prefix = args.install or colcon_build(tmp / "ws")
        print(f"stops: seed {seed}, {args.stops} stops, {args.workers} at a time, hog {args.hog}", flush=True)

        def progress(stop: Stop, n: int) -> None:
            if stop.bad:
                print(f"  BAD {stop.line()}\n{stop.tail[-1500:]}", flush=True)
            elif n % 50 == 0:
                print(f"  {n} stops", flush=True)

        with cpu_hog(args.hog):
            report = run_stops(prefix / "lib" / "twor_sim", installed_env(prefix), args.stops, seed,
                               tmp / "logs", args.workers, progress=progress)
            if args.fleet_stops:
                fleet = run_stops(prefix / "lib" / "twor_sim", installed_env(prefix), args.fleet_stops, seed,
                                  tmp / "fleet_logs", 1, progress=progress, scenarios=(FLEET_16,))
                report.stops += fleet.stops
                report.wall += fleet.wall
    print(report.summary(), flush=True)
    if args.results_md is not None:
        replace_section(args.results_md, results_section(report, args.hog, args.workers))
    return 1 if report.bad else 0


def _early_main(args, seed: int) -> int:
    with tempfile.TemporaryDirectory(prefix="twor_early_") as tmp:
        bindir, env = pip_install(Path(tmp) / "venv", args.source, args.editable)
        how = "pip install -e" if args.editable else "pip install"
        print(f"early stops: seed {seed}, {args.early} signals 0-0.5 s after exec ({how} {args.source}), "
              f"hog {args.hog}", flush=True)

        def progress(stop: EarlyStop, n: int) -> None:
            if stop.bad:
                print(f"  BAD {stop.line()}\n{stop.output[-1500:]}", flush=True)

        with cpu_hog(args.hog):
            stops = early_stops(bindir, env, args.early, seed, progress=progress)
    bad = [s for s in stops if s.bad]
    tracebacks = sum("Traceback" in s.output for s in stops)
    deaths = sum((s.returncode or 0) < 0 and not s.bad for s in stops)
    ours = [s.ours for s in stops if s.ours is not None]
    held = f"max {max(ours):.3f} s" if ours else "never within a stop"
    print(f"seed {seed}: {len(bad)} bad of {len(stops)} ({tracebacks} with a traceback); "
          f"{deaths} default deaths before the executable's own code; exit 0: "
          f"{sum(s.returncode == 0 for s in stops)}; exec to own code held or caught the signals: {held}",
          flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
