"""Computed torque in closed loop, in lockstep: both nodes as installed executables, and once
in-process with the testing kit (twor_sim.testing).

The oracle is the exact zero-delay sampled-data loop computed here: at each sample t_k the
desired state from the closed-form polynomials of the trajectory's segments
(oracles.boundary_polynomial), the command τ_k = RNEA(θ_k, θ̇_k, θ̈_d + Kp e + Kd ė) from
Pinocchio (clamped), held over [t_k, t_k+1) while a textbook RK4 over the closed form
(oracles.rk4_reference, closed_form_accel) integrates the arm at the simulator's step. In
lockstep every sample the test receives must lie on it to 1e-9 rad.

Timing of the trajectory. With ``publish_clock`` the stamps are simulated time from 0, so
the test gives the trajectory an absolute start time (1.5 s) and hands it to the
controller before its first answer (the simulator paused meanwhile: :func:`run_loop`),
published every 0.1 s until the controller logs (on /rosout) that it took it. A copy
that arrives twice changes nothing (the controller starts it from the state it had at the
start time either way).
"""

from __future__ import annotations

import math
import signal
import subprocess
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from conftest import installed_env, stop_cleanly, wait_until
from oracles import PinocchioArm, boundary_polynomial, closed_form_accel, rk4_reference
from recorders import JointStates
from twor_sim.model.dynamics import ArmParams

pytestmark = pytest.mark.ros

P = ArmParams(1.0, 1.0, 1.0, 1.0)
PHYSICS_RATE, PUBLISH_RATE = 1000.0, 100.0
STEPS, T_NS, S = 10, 10_000_000, 1_000_000_000
START = (0.3, -0.5)
KP, KD = 100.0, 20.0  # the defaults: ωn = 10 rad/s, critically damped
WN = math.sqrt(KP)
LIMIT = 1000.0  # N·m, both nodes: no clamping in these runs
T_START = 3 * S // 2  # the trajectories' start time (absolute: stamps are simulated time)
QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)

# A fast quintic: out to FAR in 0.8 s passing MID with a velocity, back by 1.6 s, at rest.
MID = ((0.9, 0.1), (2.0, 1.5), (0.0, 0.0))  # at 0.5 s: positions, velocities, accelerations
FAR = ((1.1, 0.4), (0.0, 0.0), (0.0, 0.0))  # at 0.9 s
HOME = ((0.2, -0.3), (0.0, 0.0), (0.0, 0.0))  # at 1.6 s
QUINTIC = [(S // 2, *MID), (9 * S // 10, *FAR), (16 * S // 10, *HOME)]


def report(**numbers) -> None:
    print(" ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in numbers.items()))


def desired_oracle(points, t_ns: int, before=(START, (0.0, 0.0), (0.0, 0.0))):
    """(θ_d, θ̇_d, θ̈_d) at t_ns: the held START until T_START, quintics from it through
    ``points`` (time_from_start, p, v, a), then the last position at rest. A first point
    at time 0 is a jump."""
    knots = [(T_START + t, p, v, a) for t, p, v, a in points]
    if knots[0][0] > T_START:
        knots.insert(0, (T_START, *before))
    if t_ns < T_START:
        return np.array([START, (0.0, 0.0), (0.0, 0.0)])
    if t_ns >= knots[-1][0]:
        return np.array([knots[-1][1], (0.0, 0.0), (0.0, 0.0)])
    i = max(j for j in range(len(knots)) if knots[j][0] <= t_ns)
    (ta, *a), (tb, *b) = knots[i], knots[i + 1]
    segment = [boundary_polynomial(0.0, (tb - ta) / S, [x[j] for x in a], [x[j] for x in b])
               for j in range(2)]
    return np.array([f((t_ns - ta) / S) for f in segment]).T


def oracle_loop(points, n: int, believed: ArmParams = P):
    """Samples 0..n of the zero-delay computed-torque loop: θ, θ̇, desired (n+1, 3, 2)."""
    accel = closed_form_accel(P.m1, P.m2, P.l1, P.l2, P.g)
    pin = PinocchioArm(believed)
    x = np.array([*START, 0.0, 0.0])
    xs, ds = [x], []
    for k in range(n + 1):
        d = desired_oracle(points, k * T_NS)
        ds.append(d)
        if k == n:
            break
        a_ref = d[2] + KP * (d[0] - x[:2]) + KD * (d[1] - x[2:])
        tau = np.clip(pin.inverse_dynamics(x[:2], x[2:], a_ref), -LIMIT, LIMIT)
        x = rk4_reference(accel, x, 1.0 / PHYSICS_RATE, STEPS, tuple(tau))[-1]
        xs.append(x)
    xs = np.array(xs)
    return xs[:, :2], xs[:, 2:], np.array(ds)


def trajectory_msg(points, names=("joint1", "joint2"), start_ns=T_START):
    """A JointTrajectory of points (time_from_start ns, p, v, a), starting at ``start_ns``."""
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(start_ns, S)
    msg.joint_names = list(names)
    for t, p, v, a in points:
        pt = JointTrajectoryPoint(positions=[float(x) for x in p], velocities=[float(x) for x in v],
                                  accelerations=[float(x) for x in a])
        pt.time_from_start.sec, pt.time_from_start.nanosec = divmod(t, S)
        msg.points.append(pt)
    return msg


class Probe:
    """The test's node: publishes the trajectory; records joint_states and ~/desired by stamp."""

    def __init__(self, ros_context, ns):
        from rclpy.node import Node
        from trajectory_msgs.msg import JointTrajectory

        self.node = Node("ct_loop_test", context=ros_context, namespace=ns)
        self.traj = self.node.create_publisher(JointTrajectory, "joint_trajectory", QOS)
        self.states = JointStates(self.node, "joint_states", QOS)
        self.desired = JointStates(self.node, "computed_torque/desired", QOS)

    def last_ns(self) -> int:
        return max(self.states.samples, default=-1)


def _start(colcon_install, exe, ns, *params):
    args = [str(colcon_install / "lib/twor_sim" / exe), "--ros-args", "-r", f"__ns:={ns}"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, env=installed_env(colcon_install), cwd="/", stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def run_loop(colcon_install, ros_context, executor, ns, points, seconds, ctl_params=(), bad_at=None):
    """Simulator (lockstep, publish_clock, real time) and controller as installed, started
    so that the recorder has every sample and the controller the trajectory before the
    first answer (module docstring); ``bad_at`` = (sim seconds, msg): an invalid trajectory
    sent then. Returns (joint_states by sample index, ~/desired by sample index, the
    controller's stderr)."""
    from rcl_interfaces.msg import Log
    from std_srvs.srv import SetBool

    probe = Probe(ros_context, ns)
    accepted = []  # the controller's "following a trajectory" log lines, from /rosout
    name = f"{ns.strip('/')}.computed_torque"
    probe.node.create_subscription(Log, "/rosout", lambda m: accepted.append(m.msg) if m.name == name
                                   and m.msg.startswith("following a trajectory") else None, QOS)
    pause = probe.node.create_client(SetBool, "simulator/set_paused")
    executor.add_node(probe.node)
    procs = []
    good = trajectory_msg(points)
    next_copy, bad_sent = 0.0, bad_at is None

    def poll():
        nonlocal next_copy, bad_sent
        executor.spin_once(timeout_sec=0.01)
        if len(procs) == 2 and not accepted and probe.traj.get_subscription_count() >= 1 \
                and time.monotonic() >= next_copy:
            probe.traj.publish(good)
            next_copy = time.monotonic() + 0.1
        if not bad_sent and probe.last_ns() >= bad_at[0] * S:
            probe.traj.publish(bad_at[1])
            bad_sent = True

    def set_paused(flag: bool) -> None:
        wait_until(pause.service_is_ready, 30.0, "the simulator's set_paused service", poll=poll)
        future = pause.call_async(SetBool.Request(data=flag))
        wait_until(future.done, 30.0, "set_paused", poll=poll)
        assert future.result().success

    try:
        # lockstep_timeout 0: the simulator waits for ever for each answer. Until the first
        # it publishes sample 0 again every 0.1 s: once the recorder has it, pause (nothing
        # is published or run while paused in lockstep), start the controller, hand it the
        # trajectory, resume: sample 0 goes out again and the loop runs.
        procs.append((_start(colcon_install, "simulator_node", ns, "lockstep:=true", "lockstep_timeout:=0.0",
                             "real_time_factor:=1.0", "publish_clock:=true",
                             f"initial_positions:=[{START[0]}, {START[1]}]",
                             f"effort_limits:=[{LIMIT}, {LIMIT}]"), "simulator_node"))
        wait_until(lambda: 0 in probe.states.samples, 60.0, "sample 0", poll=poll)
        set_paused(True)
        procs.append((_start(colcon_install, "computed_torque_node", ns, f"effort_limits:=[{LIMIT}, {LIMIT}]",
                             *ctl_params), "computed_torque_node"))
        wait_until(lambda: accepted, 60.0, "the controller to take the trajectory", poll=poll)
        assert probe.last_ns() == 0, "the simulator ran while paused"
        set_paused(False)
        wait_until(lambda: probe.last_ns() >= seconds * S
                   and max(probe.desired.samples, default=-1) >= seconds * S,
                   seconds * 10 + 60.0, f"{seconds} s simulated", poll=poll)
    finally:
        errs = {}
        for p, exe in reversed(procs):
            if p.poll() is None:
                errs[exe] = stop_cleanly(p, signal.SIGINT, 20, exe)[1]
            else:
                pytest.fail(f"{exe} exited early ({p.returncode}): {p.communicate()[1][-2000:]}")
        executor.remove_node(probe.node)
        probe.node.destroy_node()
    states, desired = probe.states.indexed(T_NS), probe.desired.indexed(T_NS)
    n = round(seconds * PUBLISH_RATE)
    assert set(range(n + 1)) <= set(states) and set(range(n + 1)) <= set(desired), "samples missed"
    return states, desired, errs["computed_torque_node"]


@pytest.mark.slow
def test_lockstep_loop_is_the_zero_delay_computed_torque_loop(colcon_install, ros_context, executor):
    """A fast quintic out and back: every sample on the zero-delay loop to 1e-9 rad, ~/desired
    the closed-form desired state, and an invalid trajectory sent mid-way refused with its
    reason while the current one goes on (the samples after it are still on the loop)."""
    n = 400  # 4 s
    bad = trajectory_msg([(S, (0.0, 0.0), (), ())], names=("joint1", "elbow"), start_ns=0)
    states, desired, err = run_loop(colcon_install, ros_context, executor, "/ct_exact", QUINTIC, n / 100,
                                    bad_at=(1.8, bad))
    q, dq, d = oracle_loop(QUINTIC, n)
    worst = worst_d = 0.0
    for k, (pos, vel, _) in states.items():
        if k <= n:
            worst = max(worst, float(np.max(np.abs(np.subtract(pos, q[k])))))
            np.testing.assert_allclose(vel, dq[k], rtol=0, atol=1e-6, err_msg=f"θ̇ of sample {k}")
    for k, (pos, vel, _) in desired.items():
        if k <= n:
            worst_d = max(worst_d, float(np.max(np.abs(np.subtract(pos, d[k][0])))),
                          float(np.max(np.abs(np.subtract(vel, d[k][1])))))
    tracking = float(np.max(np.abs(q - d[:, 0])))
    report(samples=len(states), worst_vs_oracle=worst, desired_vs_closed_form=worst_d,
           tracking_error=tracking)
    assert worst <= 1e-9, f"a sample is {worst:.3g} rad off the zero-delay loop"
    assert worst_d <= 1e-9
    assert "unknown joint 'elbow'" in err and "rejected joint_trajectory" in err
    assert float(np.max(np.abs(d[:, 0] - START))) > 0.7  # it went somewhere
    assert tracking < 0.01  # and followed closely (the exact model: only the sampling's error)


@pytest.mark.slow
def test_a_step_error_decays_as_the_critically_damped_prediction(colcon_install, ros_context, executor):
    """A first point at time 0 is a jump of e0 = 0.1 rad on both joints at 1.5 s: the error
    follows e0 (1 + ωn t) e^(−ωn t) (ë + Kd ė + Kp e = 0 with kd = 2 sqrt(kp)) within 5 % of
    e0 (the 100 Hz zero-order hold is what differs from the continuous prediction)."""
    e0 = 0.1
    step = [(0, (START[0] + e0, START[1] + e0), (0.0, 0.0), (0.0, 0.0))]
    states, _, _ = run_loop(colcon_install, ros_context, executor, "/ct_step", step, 3.0)
    k0 = T_START // T_NS
    ks = [k for k in sorted(states) if k0 <= k <= k0 + 150]
    assert len(ks) >= 130
    target = np.array(step[0][1])
    t = (np.array(ks) - k0) * T_NS / S
    e = target - np.array([states[k][0] for k in ks])
    pred = e0 * (1 + WN * t) * np.exp(-WN * t)
    dev = float(np.max(np.abs(e - pred[:, None])))
    report(step_max_dev=dev, rel=dev / e0, e_at_0_5s=str(e[np.searchsorted(t, 0.5)]))
    assert np.all(e[0] == pytest.approx(e0, abs=1e-12))  # the sample at the jump: not moved yet
    assert dev <= 0.05 * e0
    assert np.max(np.abs(e[-10:])) < 0.01 * e0  # settled, no overshoot beyond the prediction's
    assert np.min(e) > -0.01 * e0


@pytest.mark.slow
def test_with_m2_twenty_percent_off_it_still_converges(colcon_install, ros_context, executor):
    """The controller believes m2 = 1.2 kg (the arm's is 1.0): the fast quintic still ends
    within 0.02 rad of its last point (and the loop is the zero-delay loop of that
    controller on the true arm, to 1e-9 rad)."""
    states, _, _ = run_loop(colcon_install, ros_context, executor, "/ct_m2", QUINTIC, 4.5,
                            ctl_params=["masses:=[1.0, 1.2]"])
    final = np.array(states[max(states)][0])
    err = float(np.max(np.abs(final - HOME[0])))
    q, _, d = oracle_loop(QUINTIC, 450, believed=ArmParams(1.0, 1.2, 1.0, 1.0))
    report(final_error=err, oracle_final_error=float(np.max(np.abs(q[-1] - HOME[0]))),
           worst_tracking=float(max(np.max(np.abs(np.subtract(states[k][0], d[k][0])))
                                    for k in states if k <= 450)))
    assert err < 0.02
    assert err > 1e-4  # the mismatch shows (the exact model ends on the point)
    worst = max(float(np.max(np.abs(np.subtract(states[k][0], q[k])))) for k in states if k <= 450)
    assert worst <= 1e-9, f"{worst:.3g} rad off the zero-delay loop of the mismatched controller"


def test_with_the_testing_kit_the_loop_is_the_same_zero_delay_loop(twor_arm):
    """In-process with twor_sim.testing (the arm holds between runs, so the trajectory is
    taken before any time passes): the same samples as the oracle loop, to 1e-9 rad."""
    from trajectory_msgs.msg import JointTrajectory

    from twor_sim.ros.computed_torque_node import ComputedTorqueNode

    arm = twor_arm(initial_positions=list(START), effort_limits=[LIMIT, LIMIT], publish_clock=True)
    ctl = ComputedTorqueNode(context=arm.context,
                             parameter_overrides=[Parameter("effort_limits", value=[LIMIT, LIMIT])])
    arm.add_node(ctl)
    pub = arm.node.create_publisher(JointTrajectory, "joint_trajectory", QOS)

    def offer():
        if pub.get_subscription_count() >= 1:
            pub.publish(trajectory_msg(QUINTIC))
        time.sleep(0.1)

    wait_until(lambda: ctl.trajectories_accepted >= 1, 30.0, "the controller to take the trajectory",
               poll=offer)
    arm.run(4.0)
    q, dq, _ = oracle_loop(QUINTIC, 400)
    traj = arm.trajectory
    assert len(traj.t) == 401
    worst = float(np.max(np.abs(traj.positions - q)))
    report(kit_worst_vs_oracle=worst)
    assert worst <= 1e-9
