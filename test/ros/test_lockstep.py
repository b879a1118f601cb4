"""Lockstep (docs/interface.md): the simulator waits for the controller's answer to every sample.

The oracle is the exact zero-delay sampled-data loop, computed here from the closed form
(closed_form_accel of test/oracles.py) and a textbook RK4 (oracles.rk4_reference), with the
controller's law from Pinocchio's gravity (oracles.expected_effort): τ_k = PD + G of
sample k, held over [t_k, t_k+1). In lockstep every sample the test receives must lie on
that trajectory to 1e-9 rad, whatever the load and the real_time_factor, and two runs must
be bit-identical. A test's recorder may miss a sample (a third reader, depth-limited), so
samples are compared by their stamp.
"""

import math
import signal
import subprocess
import sys

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from conftest import installed_env, spin_until, stop_cleanly
from oracles import closed_form_accel, expected_effort, rk4_reference
from recorders import JointStates
from twor_sim.model.dynamics import ArmParams
from twor_sim.ros.gravity_compensation_node import GravityCompensationNode
from twor_sim.ros.simulator_node import SimulatorNode

pytestmark = pytest.mark.ros

P = ArmParams(1.0, 1.0, 1.0, 1.0)
PHYSICS_RATE, PUBLISH_RATE = 1000.0, 100.0
STEPS, T_NS = 10, 10_000_000
START, TARGET = (0.3, -0.5), (0.8, 0.2)
KP, KD = (150.0, 100.0), (40.0, 10.0)
# Exactness tests wait up to 10 s for an answer: a timeout there is a failure, not the
# machine's load (a shared 2-core machine can stall a process for over a second).
LONG_TIMEOUT = 10.0
RECORD_QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)


def oracle_loop(n_samples: int, start=START):
    """Samples 0..n of the zero-delay PD + G loop: (θ, θ̇, applied τ) arrays, τ_k being the
    torque of the period that led to sample k (0 for sample 0)."""
    accel = closed_form_accel(P.m1, P.m2, P.l1, P.l2, P.g)
    x = np.array([*start, 0.0, 0.0])
    xs, taus = [x], [np.zeros(2)]
    for _ in range(n_samples):
        tau = expected_effort(P, x[:2], x[2:], KP, KD, TARGET)
        x = rk4_reference(accel, x, 1.0 / PHYSICS_RATE, STEPS, tuple(tau))[-1]
        xs.append(x)
        taus.append(tau)
    xs = np.array(xs)
    return xs[:, :2], xs[:, 2:], np.array(taus)


def assert_on_oracle(samples: dict, n: int, what: str, tol=1e-9):
    q, dq, tau = oracle_loop(n)
    assert len(samples) >= 0.9 * n, f"{what}: only {len(samples)} of {n} samples received"
    worst = 0.0
    for k, (pos, vel, eff) in samples.items():
        if k > n:
            continue
        worst = max(worst, float(np.max(np.abs(np.subtract(pos, q[k])))))
        np.testing.assert_allclose(pos, q[k], rtol=0, atol=tol, err_msg=f"{what}: θ of sample {k}")
        np.testing.assert_allclose(vel, dq[k], rtol=0, atol=1e3 * tol, err_msg=f"{what}: θ̇ of sample {k}")
        np.testing.assert_allclose(eff, tau[k], rtol=0, atol=1e-6, err_msg=f"{what}: τ of sample {k}")
    print(f"{what}: {len(samples)} samples on the zero-delay loop, worst |Δθ| {worst:.2g} rad")
    assert float(np.max(np.abs(q[n] - TARGET))) < 0.05  # the loop did go somewhere


def sim_params(**extra):
    base = dict(physics_rate=PHYSICS_RATE, publish_rate=PUBLISH_RATE, lockstep=True, real_time_factor=0.0,
                initial_positions=list(START), effort_limits=[1000.0, 1000.0], lockstep_timeout=LONG_TIMEOUT)
    base.update(extra)
    return [Parameter(k, value=v) for k, v in base.items()]


def controller(ros_context, ns):
    return GravityCompensationNode(context=ros_context, namespace=ns, parameter_overrides=[
        Parameter("kp", value=list(KP)), Parameter("kd", value=list(KD)),
        Parameter("target_positions", value=list(TARGET))])


def helper_node(ros_context, ns):
    from rclpy.node import Node

    return Node("lockstep_test", context=ros_context, namespace=ns)


# ------------------------------------------------------------------------- in process


def test_in_process_lockstep_is_the_zero_delay_loop(ros_context, executor):
    """Both nodes and the recorder in one executor, as a user's pytest would: no deadlock,
    and every sample on the zero-delay loop over 5 s simulated."""
    ns = "/inproc"
    sim = SimulatorNode(context=ros_context, namespace=ns, parameter_overrides=sim_params())
    ctl = controller(ros_context, ns)
    rec_node = helper_node(ros_context, ns)
    rec = JointStates(rec_node)
    for n in (sim, ctl, rec_node):
        executor.add_node(n)
    spin_until(executor, lambda: rec.last_ns() - sim.start_time_ns >= 5 * 10**9, 120.0, "5 s simulated")
    assert_on_oracle(rec.indexed(T_NS, sim.start_time_ns), 500, "in-process")
    assert sim.lockstep_timeouts == 0


def test_rejected_feedforward_sends_no_extra_command(ros_context, executor):
    """gravity_compensation answers each JointState once, also when feed-forward messages
    are rejected: a garbage feed-forward after every sample leaves the loop exact (an extra
    command would be taken for the next sample's answer)."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    ns = "/badff"
    sim = SimulatorNode(context=ros_context, namespace=ns, parameter_overrides=sim_params())
    ctl = controller(ros_context, ns)
    node = helper_node(ros_context, ns)
    rec = JointStates(node)
    ff = node.create_publisher(Float64MultiArray, "feedforward_efforts", RECORD_QOS)
    garbage = [[math.nan, 0.0], [1.0], [math.inf, 1.0, 2.0]]

    def after_each_sample(m):
        ff.publish(Float64MultiArray(data=garbage[m.header.stamp.nanosec % 3]))

    node.create_subscription(JointState, "joint_states", after_each_sample, RECORD_QOS)
    for n in (sim, ctl, node):
        executor.add_node(n)
    spin_until(executor, lambda: rec.last_ns() - sim.start_time_ns >= 2 * 10**9, 120.0, "2 s simulated")
    assert ctl.rejected >= 100
    assert_on_oracle(rec.indexed(T_NS, sim.start_time_ns), 200, "with rejected feed-forward")
    assert sim.lockstep_timeouts == 0


def test_arms_sharing_one_physics_thread_are_each_exact(ros_context, executor):
    """Three arms in one process (namespaces /fleet0..2) share one physics thread and one
    executor, the rclpy counterpart of composition: each loop is the zero-delay loop."""
    import threading

    from twor_sim.sim.physics_thread import PhysicsThread

    def own_threads():  # (another test's leftovers do not count)
        return {t for t in threading.enumerate() if t.name == "twor_sim_physics"}

    before = own_threads()
    physics = PhysicsThread(name="twor_sim_fleet_physics")
    arms = []
    try:
        for i in range(3):
            ns = f"/fleet{i}"
            sim = SimulatorNode(context=ros_context, namespace=ns, parameter_overrides=sim_params(),
                                physics=physics)
            node = helper_node(ros_context, ns)
            arms.append((sim, JointStates(node)))
            for n in (sim, controller(ros_context, ns), node):
                executor.add_node(n)
        physics.start()
        assert own_threads() <= before  # no thread of their own: they share one
        spin_until(executor, lambda: all(r.last_ns() - s.start_time_ns >= 2 * 10**9 for s, r in arms), 120.0,
                   "2 s simulated on every arm")
        for i, (sim, rec) in enumerate(arms):
            assert_on_oracle(rec.indexed(T_NS, sim.start_time_ns), 200, f"arm {i} of 3")
    finally:
        physics.stop()


def test_pause_and_reset_keep_the_loop_exact(ros_context, executor):
    """Paused in lockstep nothing is published and nothing runs; resumed, the trajectory
    goes on exactly. A reset publishes the initial state as a new sample to answer, and the
    loop starts again from it exactly."""
    from std_srvs.srv import SetBool, Trigger

    ns = "/pausereset"
    sim = SimulatorNode(context=ros_context, namespace=ns, parameter_overrides=sim_params())
    ctl = controller(ros_context, ns)
    node = helper_node(ros_context, ns)
    rec = JointStates(node)
    pause = node.create_client(SetBool, "simulator/set_paused")
    reset = node.create_client(Trigger, "simulator/reset")
    for n in (sim, ctl, node):
        executor.add_node(n)
    t0 = sim.start_time_ns

    def call(client, request):
        future = client.call_async(request)
        spin_until(executor, future.done, 10.0, "a service answer")
        return future.result()

    spin_until(executor, lambda: rec.last_ns() - t0 >= 10**9, 60.0, "1 s simulated")
    assert call(pause, SetBool.Request(data=True)).success
    # The loop runs on the nodes' own subscription threads: the recorder (on this executor) may be
    # a few samples behind; the last sample before the pause is the simulator's time now.
    spin_until(executor, lambda: rec.last_ns() - t0 == sim.time_ns, 10.0, "the recorder to catch up")
    held_at, messages = rec.last_ns(), len(rec.messages)
    for _ in range(150):  # 1.5 s of wall time spinning (a paused free-running node would republish)
        executor.spin_once(timeout_sec=0.01)
    assert len(rec.messages) == messages, "published while paused in lockstep"
    assert sim.time_ns == held_at - t0
    assert call(pause, SetBool.Request(data=False)).success
    spin_until(executor, lambda: rec.last_ns() - t0 >= 2 * 10**9, 60.0, "2 s simulated")
    assert_on_oracle(rec.indexed(T_NS, t0), 200, "across a pause")

    assert call(reset, Trigger.Request()).success
    spin_until(executor, lambda: rec.replaced, 10.0, "the reset state as a sample")
    (reset_ns,) = rec.replaced
    assert rec.samples[reset_ns][0] == START
    spin_until(executor, lambda: rec.last_ns() - reset_ns >= 2 * 10**9, 60.0, "2 s after the reset")
    # The reset state went out at the reset time itself (same stamp, new sample), then the
    # loop from START again: compare the samples after it, re-indexed from the reset.
    after = {k: row for k, row in rec.indexed(T_NS, reset_ns).items() if k >= 1}
    assert_on_oracle(after, 200, "after a reset")
    assert sim.lockstep_timeouts == 0


def test_no_controller_times_out_and_a_controller_engages_lockstep_again(ros_context, executor):
    """No answer within lockstep_timeout: simulated time goes on without waiting (and
    with command_timeout the torque is 0); once a controller appears, every sample is
    answered again: τ of each sample is the PD + G law of the sample before it."""
    import time

    ns = "/timeout"
    t_start = time.monotonic()  # (the wait starts when the node publishes sample 0, in its constructor)
    sim = SimulatorNode(context=ros_context, namespace=ns,
                        parameter_overrides=sim_params(lockstep_timeout=0.3, real_time_factor=1.0))
    node = helper_node(ros_context, ns)
    rec = JointStates(node)
    executor.add_node(sim)
    executor.add_node(node)
    spin_until(executor, lambda: rec.last_ns() > sim.start_time_ns, 10.0, "time to move without a controller")
    assert time.monotonic() - t_start >= 0.3  # it waited lockstep_timeout first
    assert sim.lockstep_timeouts == 1
    ctl = controller(ros_context, ns)
    executor.add_node(ctl)
    engaged_from = rec.last_ns()
    spin_until(executor, lambda: rec.last_ns() - engaged_from >= 2 * 10**9, 30.0, "2 s with the controller")
    stamps = sorted(s for s in rec.samples if s > engaged_from + 10**9)  # well after it engaged
    answered = 0
    for a, b in zip(stamps, stamps[1:]):
        if b - a != T_NS:
            continue
        (q, dq, _), (_, _, tau) = rec.samples[a], rec.samples[b]
        np.testing.assert_allclose(tau, expected_effort(P, q, dq, KP, KD, TARGET), rtol=0, atol=1e-9)
        answered += 1
    assert answered >= 50
    assert sim.lockstep_timeouts == 1  # engaged, no further timeouts


# ---------------------------------------------------------------------- out of process


def _start(colcon_install, exe, *params):
    args = [str(colcon_install / "lib/twor_sim" / exe), "--ros-args"]
    for p in params:
        args += ["-r", p] if p.startswith("__ns:=") else ["-p", p]
    return subprocess.Popen(args, env=installed_env(colcon_install), cwd="/", stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def run_installed(colcon_install, ros_context, executor, ns, rtf, seconds=5.0):
    """Simulator and controller as installed executables, lockstep; the samples received
    over ``seconds`` simulated, indexed by their stamp (publish_clock: simulated time 0 is
    stamp 0)."""
    node = helper_node(ros_context, ns)
    rec = JointStates(node)
    executor.add_node(node)
    sim = _start(colcon_install, "simulator_node", f"__ns:={ns}", "lockstep:=true",
                 f"real_time_factor:={rtf}", "publish_clock:=true", f"lockstep_timeout:={LONG_TIMEOUT}",
                 f"initial_positions:=[{START[0]}, {START[1]}]", "effort_limits:=[1000.0, 1000.0]")
    ctl = None
    try:
        # The recorder hears sample 0 (republished every 0.1 s until answered) before the
        # controller starts: it has matched, and misses nothing of the run from there.
        spin_until(executor, lambda: 0 in rec.samples, 60.0, "sample 0 at the recorder")
        ctl = _start(colcon_install, "gravity_compensation_node", f"__ns:={ns}", f"kp:=[{KP[0]}, {KP[1]}]",
                     f"kd:=[{KD[0]}, {KD[1]}]", f"target_positions:=[{TARGET[0]}, {TARGET[1]}]")
        spin_until(executor, lambda: rec.last_ns() >= seconds * 1e9, 120.0, f"{seconds} s simulated")
    finally:
        for p, name in ((ctl, "gravity_compensation_node"), (sim, "simulator_node")):
            if p is None:
                continue
            if p.poll() is None:
                stop_cleanly(p, signal.SIGINT, 20, name)
            else:
                pytest.fail(f"{name} exited early ({p.returncode}): {p.communicate()[1][-2000:]}")
        executor.remove_node(node)
        node.destroy_node()
    return rec.indexed(T_NS, 0)


def cpu_hogs(n=2):
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


@pytest.mark.slow
def test_installed_lockstep_is_exact_and_bit_identical_under_load_and_at_any_speed(
        colcon_install, ros_context, executor):
    """Separate processes, as installed: the zero-delay loop to 1e-9 rad over 5 s; the
    same samples bit for bit at real_time_factor 0 and 1, and under a CPU hog on both
    cores."""
    fast = run_installed(colcon_install, ros_context, executor, "/ls_fast", 0.0)
    assert_on_oracle(fast, 500, "installed, x0")
    paced = run_installed(colcon_install, ros_context, executor, "/ls_paced", 1.0)
    hogs = cpu_hogs()
    try:
        loaded = run_installed(colcon_install, ros_context, executor, "/ls_loaded", 0.0)
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    for name, other in (("real_time_factor 1", paced), ("under a CPU hog", loaded)):
        assert_bit_identical(fast, other, 500, name)


def assert_bit_identical(fast: dict, other: dict, n: int, name: str) -> None:
    """Samples 0..``n`` of two runs ({index: row}), every one of them received in both (the
    recorder matched before the run started: it misses nothing) and equal bit for bit."""
    for run, samples in (("as fast as possible", fast), (name, other)):
        missing = sorted(set(range(n + 1)) - set(samples))
        assert not missing, f"{run}: {len(missing)} of samples 0..{n} not received, e.g. {missing[:10]}"
    for k in range(n + 1):
        assert fast[k] == other[k], f"{name}: sample {k} differs: {fast[k]} vs {other[k]}"
    print(f"{name}: all {n + 1} samples bit-identical")


@pytest.mark.slow
def test_signals_while_waiting_for_an_answer_exit_cleanly(colcon_install):
    """lockstep_timeout 0 (wait for ever) and no controller: SIGINT and SIGTERM still end
    the simulator at once, status 0, no traceback."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        proc = _start(colcon_install, "simulator_node", "__ns:=/ls_sig", "lockstep:=true",
                      "lockstep_timeout:=0.0")
        try:
            line = proc.stderr.readline()  # the start-up log line: the node is up
            assert "simulating 2R arm" in line and "lockstep" in line, line
        finally:
            stop_cleanly(proc, sig, 20, "simulator_node")


def test_lockstep_is_fixed_after_start_up(ros_context, executor):
    sim = SimulatorNode(context=ros_context, parameter_overrides=sim_params())
    executor.add_node(sim)
    (result,) = sim.set_parameters([Parameter("lockstep", value=False)])
    assert not result.successful and "lockstep" in result.reason and "start-up" in result.reason
    (result,) = sim.set_parameters([Parameter("lockstep_timeout", value=-1.0)])
    assert not result.successful and "lockstep_timeout" in result.reason
    (result,) = sim.set_parameters([Parameter("lockstep_timeout", value=2.0)])
    assert result.successful
    assert math.isclose(sim.get_parameter("lockstep_timeout").value, 2.0)
