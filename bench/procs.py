"""Starting and stopping the ROS processes of the node benchmarks, always bounded in time.

Every process gets the benchmark's environment (:func:`ros_env`: DDS on loopback, the
benchmark's own ROS_DOMAIN_ID, this checkout on PYTHONPATH), writes its output to a log
file, and is stopped in ``finally`` by :class:`Processes` (SIGINT, then SIGKILL after a
grace period), by its own pid only.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path

from twor_sim import discovery

REPO = Path(__file__).resolve().parent.parent

__all__ = ["REPO", "ros_env", "ros_args", "Processes", "BenchError"]


class BenchError(RuntimeError):
    """A node benchmark could not be carried out (the message says why)."""


def ros_env() -> dict:
    """The environment for every ROS process: the network rule, the project's discovery
    profile (twor_sim.discovery) and this checkout."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = os.environ.get("ROS_DOMAIN_ID") or "43"  # bench.run sets it before anything else
    others = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), *others])
    env["PYTHONUNBUFFERED"] = "1"
    discovery.apply(env)  # the project's discovery profile, unless one is set
    return env


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def ros_args(params: Mapping[str, object]) -> list:
    """``--ros-args -p name:=value ...`` for a node's parameters (floats keep their point)."""
    if not params:
        return []
    out = ["--ros-args"]
    for k, v in params.items():
        out += ["-p", f"{k}:={_value(v)}"]
    return out


class Processes:
    """A set of child processes, all stopped on exit of the ``with`` block."""

    def __init__(self, logdir: Path) -> None:
        self.logdir = logdir
        self.procs: dict = {}

    def start(self, name: str, argv: list) -> subprocess.Popen:
        log = open(self.logdir / f"{name}.log", "w")
        p = subprocess.Popen([sys.executable] + argv, env=ros_env(), cwd=REPO,
                             stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)
        log.close()
        self.procs[name] = p
        return p

    def start_module(self, name: str, module: str, params: Mapping[str, object] | None = None,
                     extra: list | None = None) -> subprocess.Popen:
        return self.start(name, ["-m", module] + (extra or []) + ros_args(params or {}))

    def log_tail(self, name: str, lines: int = 15) -> str:
        try:
            text = (self.logdir / f"{name}.log").read_text(errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])

    def check_alive(self, *names: str) -> None:
        for name in names or list(self.procs):
            p = self.procs[name]
            if p.poll() is not None:
                raise BenchError(f"{name} exited early with code {p.returncode}:\n{self.log_tail(name)}")

    def wait_for_file(self, path: Path, timeout: float, watch: tuple = ()) -> None:
        deadline = time.monotonic() + timeout
        while not path.exists():
            self.check_alive(*watch)
            if time.monotonic() > deadline:
                raise BenchError(f"timed out after {timeout:.0f} s waiting for {path.name}")
            time.sleep(0.05)

    def wait(self, name: str, timeout: float) -> int:
        try:
            return self.procs[name].wait(timeout)
        except subprocess.TimeoutExpired:
            raise BenchError(f"{name} did not finish within {timeout:.0f} s") from None

    def stop(self, name: str, grace: float = 5.0) -> None:
        p = self.procs.pop(name, None)
        if p is None or p.poll() is not None:
            return
        p.send_signal(signal.SIGINT)
        try:
            p.wait(grace)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5.0)

    def __enter__(self) -> Processes:
        return self

    def __exit__(self, *exc) -> None:
        for name in reversed(list(self.procs)):
            self.stop(name)
