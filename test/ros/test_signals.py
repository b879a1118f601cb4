"""twor_sim.ros.process.signals, the executables' own SIGINT / SIGTERM handling, in a small child
process (no ROS): a first signal asks for a stop and raises nothing, a second is ignored,
a third during a stop that hangs ends the process at once with one line; during the
start-up imports (``exit_at_once``) a first signal is a quiet exit 0. Waits have deadlines;
the child tells the test when it is ready on stdout."""

from __future__ import annotations

import shlex
import signal
import subprocess
import sys
import time

import pytest

from conftest import REPO

TIMEOUT = 30.0  # s: a child's start on a loaded machine

STOP_THEN_HANG = """
import sys, time
from twor_sim.ros.process import signals
signals.install("child")
print("ready", flush=True)
assert signals.wait(30.0)
print("stop asked", flush=True)
t0 = time.monotonic()
while time.monotonic() - t0 < {hang}:  # the stop: hangs for {hang} s (a stuck callback)
    time.sleep(0.01)
print("stopped", flush=True)
"""

IMPORTING = """
import time
from twor_sim.ros.process import signals
signals.install("child")
signals.exit_at_once(True)
print("ready", flush=True)
time.sleep(30.0)  # the start-up imports
print("not stopped", flush=True)
"""


def _child(code: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()  # (bounded: the child prints it within TIMEOUT or dies)
    assert line.strip() == "ready", proc.communicate(timeout=TIMEOUT)
    return proc


def _read_line(proc: subprocess.Popen) -> str:
    return proc.stdout.readline().strip()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_first_and_a_second_signal_only_ask_for_a_stop(sig):
    proc = _child(STOP_THEN_HANG.format(hang=0.5))
    proc.send_signal(sig)
    assert _read_line(proc) == "stop asked"
    proc.send_signal(sig)  # during the stop: ignored
    out, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 0 and "stopped" in out, err
    assert err == ""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_third_signal_during_a_hung_stop_ends_the_process_at_once_with_one_line(sig):
    proc = _child(STOP_THEN_HANG.format(hang=600))
    proc.send_signal(sig)
    assert _read_line(proc) == "stop asked"
    proc.send_signal(sig)
    time.sleep(0.05)  # two distinct signals (a pending one is delivered once), not a wait for anything
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 128 + sig
    assert err.count("\n") == 1 and f"[child] {sig.name} again while stopping: exiting now" in err, err
    assert "stopped" not in out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_the_start_up_imports_is_a_quiet_exit_0(sig):
    proc = _child(IMPORTING)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=TIMEOUT)
    assert (proc.returncode, out, err) == (0, "", "")


HELD = """
import os, sys, time
from twor_sim.ros.process import signals
signals.hold()
print("ready", flush=True)
t0 = time.monotonic()
while not os.path.exists(sys.argv[1]) and time.monotonic() - t0 < 30.0:  # the test has sent it
    time.sleep(0.01)
signals.install("child")
signals.exit_at_once(True)
signals.release()  # the held signal reaches the handler here: exit 0
time.sleep(30.0)
print("not stopped", flush=True)
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_held_before_the_handling_is_set_reaches_it_once_released(sig, tmp_path):
    """What the executables do from exec on: a signal that comes while held (before the
    handlers exist) waits, and is a quiet exit 0 once they are set and it is let through."""
    sent = tmp_path / "sent"
    proc = subprocess.Popen([sys.executable, "-c", HELD, str(sent)], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready", proc.communicate(timeout=TIMEOUT)
    proc.send_signal(sig)  # held: pending, the process goes on
    sent.touch()
    out, err = proc.communicate(timeout=TIMEOUT)
    assert (proc.returncode, out, err) == (0, "", "")


def test_a_sigint_held_in_a_process_started_with_sigint_ignored_still_stops_it(tmp_path):
    """Started as a script's ``cmd &`` does (SIGINT ignored, inherited through exec): a SIGINT
    that comes while held is kept (the kernel never discards a held signal), and once the
    handling replaces the inherited SIG_IGN and lets it through, it is the quiet exit 0. (Only
    one sent while /bin/sh still runs the executables' header is discarded, as asked.)"""
    sent = tmp_path / "sent"
    cmd = f"trap '' INT; exec {shlex.quote(sys.executable)} -c {shlex.quote(HELD)} {shlex.quote(str(sent))}"
    proc = subprocess.Popen(["/bin/sh", "-c", cmd], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready", proc.communicate(timeout=TIMEOUT)
    with open(f"/proc/{proc.pid}/status") as f:  # the premise: SIGINT came in ignored
        ignored = int(next(line for line in f if line.startswith("SigIgn:")).split()[1], 16)
    assert ignored & (1 << (signal.SIGINT - 1))
    proc.send_signal(signal.SIGINT)
    sent.touch()
    out, err = proc.communicate(timeout=TIMEOUT)
    assert (proc.returncode, out, err) == (0, "", "")
