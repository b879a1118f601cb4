"""Faults and signals on the installed executables, out of process.

* Two signals 0 or 20 ms apart (a double Ctrl-C, or ``ros2 launch`` forwarding one more):
  the second arrives during shutdown and is ignored; status 0, no traceback (a 20 ms case
  whose process has already gone skips, saying so). A third ends a hung stop at once.
* The controller SIGKILLed and restarted under a running simulator: the torque drops to 0
  after ``command_timeout``, and the restarted controller brings the arm back to its target.
* The simulator SIGKILLed and restarted under a running controller: the controller answers
  the new simulator at once, and the arm settles at the target again.

The executables come from a real ``colcon build`` (conftest.colcon_install) and run as
``ros2 run`` would (conftest.installed_env); the test listens in-process on the same
LOCALHOST domain. Waits are on conditions, with deadlines.
"""

from __future__ import annotations

import math
import signal
import subprocess
import time

import pytest

rclpy = pytest.importorskip("rclpy")

from ci_guard import honest_skip  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from conftest import stop_cleanly  # noqa: E402
from oracles import expected_effort  # noqa: E402
from recorders import Commands, JointStates, wait_for  # noqa: E402
from twor_sim.model.dynamics import ArmParams  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.ros]

START_TIMEOUT = 30.0  # s: a cold Python + rclpy start on a loaded 2-core machine
EXIT_TIMEOUT = 20.0
SETTLE_TIMEOUT = 60.0  # s of wall time for ~4 s of simulated settling, on a loaded machine
TARGET = (0.8, 0.2)
GAINS = ["kp:=[20.0,10.0]", "kd:=[20.0,5.0]", f"target_positions:=[{TARGET[0]},{TARGET[1]}]"]
ARM = ArmParams(1.0, 1.0, 1.0, 1.0)


@pytest.fixture
def start(start_installed):
    """``start(executable, *params)``: conftest's ``start_installed``."""
    return start_installed


class Observer:
    """The test's node: records joint_states and effort_commands, can publish either."""

    def __init__(self, ros_context, executor):
        self.node = Node("fault_test_observer", context=ros_context)
        executor.add_node(self.node)
        self.executor = executor
        self.states = JointStates(self.node).messages
        self.commands = Commands(self.node)
        self.js_pub = self.node.create_publisher(JointState, "joint_states", 10)

    def wait_for(self, predicate, timeout, what, alive=()):
        """Spin until ``predicate()``; fail at once if a process in ``alive`` exits."""
        wait_for(self.executor, predicate, timeout, what, alive)

    def settled(self, since: int = 0, tol: float = 1e-2) -> bool:
        """The latest sample (after index ``since``) sits at the target, at rest."""
        if len(self.states) <= since:
            return False
        m = self.states[-1]
        return (max(abs(m.position[0] - TARGET[0]), abs(m.position[1] - TARGET[1])) < tol
                and max(abs(v) for v in m.velocity) < tol)


def _pending(pid: int, sig) -> bool:
    """Whether ``sig`` is pending for process ``pid`` (sent, not yet taken by any thread)."""
    bit = 1 << (sig - 1)
    try:
        with open(f"/proc/{pid}/status") as f:
            return any(line.startswith(("ShdPnd:", "SigPnd:")) and int(line.split()[1], 16) & bit
                       for line in f)
    except OSError:  # gone
        return False


def first_of_a_pair(proc: subprocess.Popen, first, second, gap: float) -> None:
    """Send ``first``, and return when ``second`` is due: ``gap`` s later, and for a
    same-signal pair not before the first is taken. The kernel keeps one pending signal of a
    number: a second SIGINT sent while the first is still pending (the process not yet
    scheduled to take it, on a loaded machine) merges into it, and the pair is one signal.
    So "0 ms" is: the moment the first is taken (/proc), for SIGINT-SIGINT and SIGTERM-SIGTERM."""
    t0 = time.monotonic()
    proc.send_signal(first)
    if second == first:
        deadline = t0 + EXIT_TIMEOUT
        while proc.poll() is None and _pending(proc.pid, first):
            if time.monotonic() > deadline:
                pytest.fail(f"{first.name} still pending after {EXIT_TIMEOUT} s")
            time.sleep(0.0002)  # polling the kernel's pending set, with a deadline
    time.sleep(max(0.0, t0 + gap - time.monotonic()))  # the spacing under test, not a wait for anything


def double_signal(proc: subprocess.Popen, first, second, gap: float, name: str) -> None:
    """``first``, then ``second`` ``gap`` s later (during shutdown; :func:`first_of_a_pair`); clean
    exit asserted. With no gap the second certainly lands during the shutdown; 20 ms later
    it mostly does. When the process is already gone by then the case has nothing to test:
    it checks the first stop was clean and skips, saying so (it never passes without testing)."""
    first_of_a_pair(proc, first, second, gap)
    if proc.poll() is not None:
        out, err = proc.communicate()
        assert proc.returncode == 0 and "Traceback" not in err, f"{name} on {first.name}:\n{err[-2000:]}"
        assert gap > 0, f"{name} had already exited after {first.name}: the second signal tested nothing"
        honest_skip(f"{name} had stopped (cleanly) within {gap * 1e3:.0f} ms of {first.name}: this run had "
                    "no shutdown for the second signal to land in (the 0 ms case always has one)")
    stop_cleanly(proc, second, EXIT_TIMEOUT, name)


PAIRS = [(signal.SIGINT, signal.SIGINT), (signal.SIGTERM, signal.SIGTERM), (signal.SIGINT, signal.SIGTERM)]
GAPS = [0.0, 0.02]  # s between the two signals

#: A process that takes no signal for its first 0.3 s (as a busy one on a loaded machine),
#: then counts every SIGINT and SIGTERM the kernel delivers (one byte each on the wakeup fd)
#: for 2 s, and prints the count.
COUNTER = """
import signal, socket, time
r, w = socket.socketpair()
w.setblocking(False)
signal.set_wakeup_fd(w.fileno(), warn_on_full_buffer=False)
for s in (signal.SIGINT, signal.SIGTERM):
    signal.signal(s, lambda *a: None)
signal.pthread_sigmask(signal.SIG_BLOCK, (signal.SIGINT, signal.SIGTERM))
print("ready", flush=True)
time.sleep(0.3)
signal.pthread_sigmask(signal.SIG_UNBLOCK, (signal.SIGINT, signal.SIGTERM))
r.settimeout(2.0)
got = b""
try:
    while len(got) < 2:
        got += r.recv(16)
except TimeoutError:
    pass
print(len(got), flush=True)
"""


@pytest.mark.parametrize("gap", GAPS, ids=["0ms", "20ms"])
@pytest.mark.parametrize("first, second", PAIRS, ids=[f"{a.name}-{b.name}" for a, b in PAIRS])
def test_a_pair_is_two_signals_even_when_the_process_is_slow_to_take_the_first(first, second, gap):
    """What the double-signal tests send: two signals, delivered as two, also to a process
    that takes nothing for a while (where a pending SIGINT absorbs a second)."""
    import sys

    proc = subprocess.Popen([sys.executable, "-c", COUNTER], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        first_of_a_pair(proc, first, second, gap)
        proc.send_signal(second)
        out, _ = proc.communicate(timeout=EXIT_TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert out.strip() == "2", f"{first.name}, {second.name} {gap * 1e3:.0f} ms on: {out.strip()} delivered"


@pytest.mark.parametrize("gap", GAPS, ids=["0ms", "20ms"])
@pytest.mark.parametrize("first, second", PAIRS, ids=[f"{a.name}-{b.name}" for a, b in PAIRS])
def test_simulator_ignores_a_second_signal_during_shutdown(start, ros_context, executor, first, second, gap):
    obs = Observer(ros_context, executor)
    sim = start("simulator_node", "publish_rate:=50.0")
    obs.wait_for(lambda: len(obs.states) >= 3, START_TIMEOUT, "joint_states", alive=[sim])
    double_signal(sim, first, second, gap, "simulator_node")


@pytest.mark.parametrize("gap", GAPS, ids=["0ms", "20ms"])
@pytest.mark.parametrize("first, second", PAIRS, ids=[f"{a.name}-{b.name}" for a, b in PAIRS])
def test_controller_ignores_a_second_signal_during_shutdown(start, ros_context, executor, first, second, gap):
    obs = Observer(ros_context, executor)
    ctl = start("gravity_compensation_node")
    obs.wait_for(lambda: obs.js_pub.get_subscription_count() > 0, START_TIMEOUT,
                 "the controller's joint_states subscription", alive=[ctl])

    def answered() -> bool:  # spinning: it answers a JointState
        obs.js_pub.publish(JointState(name=["joint1", "joint2"], position=[0.0, 0.0], velocity=[0.0, 0.0]))
        return bool(obs.commands)

    obs.wait_for(answered, START_TIMEOUT, "the controller's first command", alive=[ctl])
    double_signal(ctl, first, second, gap, "gravity_compensation_node")


def applied(m: JointState) -> tuple[float, float]:
    return m.effort[0], m.effort[1]


LOCKSTEP = pytest.mark.parametrize("lockstep", ["false", "true"], ids=["free", "lockstep"])


@LOCKSTEP
def test_controller_killed_and_restarted(start, ros_context, executor, lockstep):
    """In lockstep the simulator waits lockstep_timeout for the dead controller, goes on
    without it (then command_timeout drops the torque), and engages again with the new one."""
    obs = Observer(ros_context, executor)
    sim = start("simulator_node", "initial_positions:=[0.3,-0.5]", f"lockstep:={lockstep}")
    ctl = start("gravity_compensation_node", *GAINS)
    obs.wait_for(obs.settled, SETTLE_TIMEOUT, "the arm to settle at the target", alive=[sim, ctl])

    ctl.kill()  # SIGKILL: no goodbye
    ctl.communicate(timeout=EXIT_TIMEOUT)
    n = len(obs.states)
    # command_timeout (0.5 s simulated): the applied torque drops to exactly zero, and the arm falls.
    obs.wait_for(lambda: len(obs.states) > n and applied(obs.states[-1]) == (0.0, 0.0), START_TIMEOUT,
                 "zero torque after the controller died", alive=[sim])
    obs.wait_for(lambda: obs.states[-1].position[0] < TARGET[0] - 0.1, START_TIMEOUT, "the arm to fall",
                 alive=[sim])
    assert all(math.isfinite(x) for m in obs.states for x in (*m.position, *m.velocity, *m.effort))

    k = len(obs.states)
    ctl = start("gravity_compensation_node", *GAINS)
    obs.wait_for(lambda: obs.settled(since=k), SETTLE_TIMEOUT, "the restarted controller to bring it back",
                 alive=[sim, ctl])
    # What it applies is the control law (oracle) at one of the samples before (the previous
    # one, unless the answer came late on a loaded machine).
    laws = [tuple(expected_effort(ARM, m.position, m.velocity, kp=(20.0, 10.0), kd=(20.0, 5.0),
                                  target=TARGET)) for m in obs.states[-6:-1]]
    assert any(applied(obs.states[-1]) == pytest.approx(t, abs=1e-9) for t in laws)
    stop_cleanly(ctl, signal.SIGINT, EXIT_TIMEOUT, "gravity_compensation_node")
    stop_cleanly(sim, signal.SIGINT, EXIT_TIMEOUT, "simulator_node")


@LOCKSTEP
def test_simulator_killed_and_restarted_under_a_running_controller(start, ros_context, executor, lockstep):
    obs = Observer(ros_context, executor)
    ctl = start("gravity_compensation_node", *GAINS)
    sim = start("simulator_node", "initial_positions:=[0.3,-0.5]", f"lockstep:={lockstep}")
    obs.wait_for(obs.settled, SETTLE_TIMEOUT, "the arm to settle at the target", alive=[sim, ctl])

    sim.kill()
    sim.communicate(timeout=EXIT_TIMEOUT)
    k = len(obs.states)
    sim = start("simulator_node", "initial_positions:=[0.3,-0.5]", f"lockstep:={lockstep}")
    # The new simulator starts from its initial state; the controller that kept running
    # answers it and brings the arm to the target again.
    obs.wait_for(lambda: len(obs.states) > k + 2, START_TIMEOUT, "the new simulator's joint_states",
                 alive=[sim, ctl])
    # It started away from the target (the test may match the new publisher a little late,
    # after the first samples: so "away", not "at the initial state").
    assert any(abs(m.position[0] - TARGET[0]) + abs(m.position[1] - TARGET[1]) > 0.1 for m in obs.states[k:])
    obs.wait_for(lambda: obs.settled(since=k), SETTLE_TIMEOUT, "the arm to settle again", alive=[sim, ctl])
    assert all(math.isfinite(x) for m in obs.states for x in (*m.position, *m.velocity, *m.effort))
    stop_cleanly(sim, signal.SIGINT, EXIT_TIMEOUT, "simulator_node")
    stop_cleanly(ctl, signal.SIGINT, EXIT_TIMEOUT, "gravity_compensation_node")
