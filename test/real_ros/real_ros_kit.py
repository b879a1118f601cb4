"""Running a user's ROS commands, as written, against a real ROS install (issue 28).

:class:`RosShell` runs a command line the way a user's shell does after
``source <ros install>; source <ws>/install/local_setup.bash`` (fixtures ``ros_setup`` and
``ros_workspace`` in test/conftest.py), each shell on a ROS domain of its own (claimed with
:func:`twor_sim.testing.claim_domain_id`) and DDS on loopback. Every command runs in a
process group of its own, its output (stdout and stderr together) into a log file, so a
Ctrl-C is a SIGINT to the group, as a terminal sends it, and nothing is left running after
the test (the groups are killed). :class:`Probe` is an rclpy node of the test's on the same
domain, to see what the tools did.
"""

from __future__ import annotations

import math
import os
import re
import shlex
import shutil
import signal
import subprocess
import threading
import time
import warnings
from pathlib import Path

import psutil
import pytest

from conftest import ros_shell_env, wait_until
from twor_sim.testing import claim_domain_id

#: What a ros2cli verb (``ros2 topic echo/pub``) exits with on Ctrl-C, by where the SIGINT lands
#: (ros2cli/cli.py): 2 (SIGINT's number) if it raised KeyboardInterrupt, 15 (SIGTERM's) if
#: rclpy's own handler shut the context down first (ExternalShutdownException), 0 if the verb's
#: loop saw that shutdown and returned. All three seen here under a two-core hog; and 1 when
#: the shutdown lands inside rclpy's C++ while the verb spins, a RuntimeError that ros2cli
#: prints and returns: only with one of :data:`CLI_SHUTDOWN_RACES` as its last words (rcl's
#: RCLError while rclpy builds a wait set; pybind11's cast error while it takes a message, in
#: ``ros2 topic echo``: once in 3 runs of the real_ros tests, at load 11-24; ros2cli's own
#: DirectNode, asked for the node after the shutdown, ros2cli/node/direct.py: once, ``ros2
#: topic echo`` under a two-core hog). None is twor_sim's: each comes after the verb printed
#: what the test checks.
CLI_CTRL_C = (0, signal.SIGINT, signal.SIGTERM)
CLI_SHUTDOWN_RACES = ("failed to initialize wait set: the given context is not valid",
                      "Unable to convert call argument '0' to Python object", "!rclpy.ok()")

#: The launched nodes that are not twor_sim's (rclcpp, C++): their teardown is theirs.
UPSTREAM = ("robot_state_publisher", "ros2_control_node")

_ANSI = re.compile(r"\x1b\[[0-9;]*m")


class Command:
    """A command line running in its own process group; ``log()`` is its output so far."""

    def __init__(self, line: str, proc: subprocess.Popen, log_path: Path):
        self.line, self.proc, self.log_path = line, proc, log_path

    def log(self) -> str:
        """The output so far, terminal colours removed (the spawner colours controller names)."""
        return _ANSI.sub("", self.log_path.read_text(errors="replace"))

    def wait_for_line(self, words: str, timeout: float = 30.0) -> None:
        wait_until(lambda: words in self.log() or self.proc.poll() is not None, timeout,
                   f"{words!r} in the output of `{self.line}`")
        assert words in self.log(), \
            f"`{self.line}` exited {self.proc.returncode} first:\n{self.log()[-3000:]}"

    def group(self) -> list[psutil.Process]:
        """Every live process of the command's process group (its children included)."""
        found = []
        for p in psutil.process_iter(["pid"]):
            try:
                if os.getpgid(p.pid) == self.proc.pid and p.status() != psutil.STATUS_ZOMBIE:
                    found.append(p)
            except (ProcessLookupError, psutil.Error):
                continue
        return found

    def ctrl_c(self, timeout: float = 20.0) -> int:
        """One SIGINT to the process group (a terminal's Ctrl-C); waits ``timeout`` s for every
        process of the group to end. Returns the command's exit status."""
        os.killpg(self.proc.pid, signal.SIGINT)
        deadline = time.monotonic() + timeout
        self._stacks_of_hung(4.0)
        return self.wait_all(max(0.1, deadline - time.monotonic()))

    def _stacks_of_hung(self, after: float) -> None:
        """An upstream node (:data:`UPSTREAM`) still running ``after`` s after the Ctrl-C: its
        threads' stacks by gdb (where installed) into ``<log>.<pid>.gdb.txt``, for the warning of
        :meth:`launched_processes_finished_cleanly` (a hang in its teardown: what it waits on)."""
        t_end = time.monotonic() + after
        while time.monotonic() < t_end and self.group():
            time.sleep(0.05)
        for p in self.group():
            try:
                hung = any(name in " ".join(p.cmdline()[:1]) for name in UPSTREAM)
            except psutil.Error:
                continue
            if hung and shutil.which("gdb"):
                out = subprocess.run(["gdb", "-p", str(p.pid), "-batch", "-ex", "thread apply all bt"],
                                     capture_output=True, text=True, timeout=120).stdout
                self.log_path.with_suffix(f".{p.pid}.gdb.txt").write_text(out)

    def cli_ctrl_c(self, timeout: float = 20.0) -> int:
        """:meth:`ctrl_c` for a ros2cli verb (``ros2 topic pub/echo``): it must end within
        ``timeout`` s with one of :data:`CLI_CTRL_C` and no traceback. Returns the status."""
        rc = self.ctrl_c(timeout)
        log = self.log()
        last = log.strip().splitlines()[-1] if log.strip() else ""
        raced = rc == 1 and any(race in last for race in CLI_SHUTDOWN_RACES)
        assert (rc in CLI_CTRL_C or raced) and "Traceback" not in log, (rc, log[-2000:])
        return rc

    def wait_all(self, timeout: float) -> int:
        deadline = time.monotonic() + timeout
        try:
            rc = self.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pytest.fail(f"`{self.line}` still running {timeout} s after SIGINT:\n{self.log()[-3000:]}")
        wait_until(lambda: not self.group(), max(0.1, deadline - time.monotonic()),
                   f"every process of `{self.line}` to end (left: "
                   f"{[' '.join(p.cmdline()[:3]) for p in self.group()]})")
        return rc

    def launched_processes_finished_cleanly(self) -> None:
        """For ``ros2 launch``: every process it started ("process started with pid [N]") has
        "finished cleanly" (exit 0), none "died"."""
        log = self.log()
        started = set(re.findall(r"process started with pid \[(\d+)\]", log))
        clean = set(re.findall(r"process has finished cleanly \[pid (\d+)\]", log))
        # A terminal's Ctrl-C reaches every process of the group, then launch sends SIGINT again:
        # an rclcpp node (robot_state_publisher, ros2_control_node) still shutting down then ends
        # with -2, rclcpp's answer to a second SIGINT. Not twor_sim's: every other process clean.
        second = {pid for name, pid in re.findall(
            r"\[ERROR\] \[(robot_state_publisher|ros2_control_node)-\d+\]: process has died \[pid (\d+), "
            r"exit code -2,", log)}
        # ros2_control_node may segfault in its own teardown, after its last line "Shutting down
        # the controller manager." (ros-controls/ros2_control#2012, ros2_controllers#2561, open;
        # seen here once in 8 runs of the real_ros tests on a quiet machine): its, not twor_sim's.
        if "Shutting down the controller manager." in log:
            second |= set(re.findall(r"\[ERROR\] \[ros2_control_node-\d+\]: process has died \[pid (\d+), "
                                     r"exit code -11,", log))
        # Either may also hang in its own teardown, past SIGINT and SIGTERM: launch then kills
        # it (SIGKILL, exit -9). Seen once, robot_state_publisher in the real_ros2_control test on
        # a CI machine (2026-12-24), in ~90 runs of it and its Ctrl-C here since: not reproduced.
        # Its own, not twor_sim's (every process of ours had finished cleanly); the symptoms of
        # Fast DDS's open teardown deadlocks (eProsima/Fast-DDS#6502, #6193). Warned, not hidden.
        for name, pid in re.findall(rf"\[ERROR\] \[((?:{'|'.join(UPSTREAM)})-\d+)\]: "
                                    r"process has died \[pid (\d+), exit code -9,", log):
            if f"process[{name}] failed to terminate '10.0' seconds after receiving 'SIGTERM'" in log:
                second.add(pid)
                stacks = self.log_path.with_suffix(f".{pid}.gdb.txt")
                stacks = stacks.read_text()[-6000:] if stacks.exists() else "(no gdb: no stacks)"
                warnings.warn(f"{name} hung in its teardown after Ctrl-C and was killed by launch "
                              f"(upstream: see real_ros_kit.py):\n{log[-2000:]}\nIts threads 4 s after "
                              f"the Ctrl-C:\n{stacks}", stacklevel=2)
        died = len(re.findall(r"process has died", log))
        assert started and started == clean | second and died == len(second), log[-3000:]

    def kill(self) -> None:
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass


class RosShell:
    """A user's shell with the ROS install and twor_sim's workspace sourced, on a domain of
    its own. ``start(line)`` / ``run(line)`` run a command line as written."""

    def __init__(self, setup: Path, install: Path, logs: Path):
        self.claim = claim_domain_id()
        self.domain_id = self.claim.id
        self.setup, self.install, self.logs = setup, install, logs
        self.env = ros_shell_env() | {"ROS_DOMAIN_ID": str(self.domain_id),
                                      "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        self.cwd = install.parent  # the workspace: install/twor_sim/share/... as in the README
        self.commands: list[Command] = []

    def _argv(self, line: str) -> list[str]:
        return ["bash", "-c", f"source {shlex.quote(str(self.setup))} && "
                f"source {shlex.quote(str(self.install / 'local_setup.bash'))} && exec {line}"]

    def start(self, line: str, env: dict | None = None, cwd: Path | None = None) -> Command:
        """Start ``line`` (a trailing ``&`` of the README's is the shell's: dropped)."""
        line = line.removesuffix("&").strip()
        log_path = self.logs / f"cmd{len(self.commands)}.log"
        with open(log_path, "wb") as out:
            proc = subprocess.Popen(self._argv(line), env=self.env | (env or {}), cwd=cwd or self.cwd,
                                    stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                    start_new_session=True)
        cmd = Command(line, proc, log_path)
        self.commands.append(cmd)
        return cmd

    def run(self, line: str, timeout: float = 60.0, cwd: Path | None = None) -> tuple[int, str]:
        """Run ``line`` to its end; (exit status, output)."""
        cmd = self.start(line, cwd=cwd)
        try:
            rc = cmd.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            cmd.kill()
            pytest.fail(f"`{line}` did not end within {timeout} s:\n{cmd.log()[-3000:]}")
        return rc, cmd.log()

    def stdout_of(self, line: str, timeout: float = 60.0, cwd: Path | None = None) -> str:
        """The output of ``line``, which must exit 0."""
        rc, out = self.run(line, timeout, cwd)
        assert rc == 0, f"`{line}` exited {rc}:\n{out[-3000:]}"
        return out

    def wait_in_graph(self, kind: str, name: str, timeout: float = 60.0) -> None:
        """Until ``ros2 <kind> list`` (``node`` or ``topic``: the CLI's own view of the graph,
        through its daemon, which a freshly started verb reads) lists ``name``; fails after
        ``timeout`` s. (A verb started before its daemon has discovered the node says "Node not
        found" or "Could not determine the type".)"""
        deadline = time.monotonic() + timeout
        while True:
            rc, out = self.run(f"ros2 {kind} list", timeout=max(5.0, deadline - time.monotonic()))
            if rc == 0 and name in out.split():
                return
            if time.monotonic() > deadline:
                pytest.fail(f"`ros2 {kind} list` did not list {name} within {timeout} s:\n{out[-2000:]}")

    def close(self) -> None:
        for cmd in self.commands:
            cmd.kill()
        # The ros2cli daemon the verbs started for this domain (it detaches: not in a group above).
        subprocess.run(self._argv("ros2 daemon stop"), env=self.env, cwd=self.cwd, capture_output=True,
                       timeout=30)
        self.claim.release()


class Probe:
    """An rclpy node of the test's on the shell's domain, spun in a thread of its own:
    ``joint_states(topic)`` records (receive time, names, θ, θ̇, τ) of every message."""

    def __init__(self, domain_id: int):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from twor_sim.testing.domain import isolated_context

        self.context = isolated_context(domain_id)
        self.node = rclpy.create_node("real_ros_probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.records: dict[str, list] = {}
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def joint_states(self, topic: str, qos=None) -> list:
        from rclpy.qos import QoSProfile
        from sensor_msgs.msg import JointState

        rows = self.records.setdefault(topic, [])

        def on(m):
            with self.lock:
                rows.append((time.monotonic(), tuple(m.name), tuple(m.position), tuple(m.velocity),
                             tuple(m.effort)))

        self.node.create_subscription(JointState, topic, on, qos or QoSProfile(depth=100))
        return rows

    def latest(self, topic: str):
        with self.lock:
            rows = self.records.get(topic) or []
            return rows[-1] if rows else None

    def since(self, topic: str, t0: float) -> list:
        with self.lock:
            return [r for r in self.records.get(topic, []) if r[0] >= t0]

    def close(self) -> None:
        self._stop = True
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        if self.context.ok():
            self.context.try_shutdown()


def finite(row) -> bool:
    return row is not None and all(math.isfinite(v) for v in (*row[2], *row[3]))


def by_name(row, names) -> tuple:
    """(θ, θ̇, τ) of a recorded JointState row in ``names`` order."""
    index = {n: i for i, n in enumerate(row[1])}
    return tuple(tuple(field[index[n]] for n in names) for field in row[2:5])
