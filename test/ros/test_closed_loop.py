"""Closed loops: the simulator, the gravity_compensation controller and a test node.

Most loops run on the testing kit (twor_sim.testing, fixture ``twor_arm``), as a user's
test would: each arm has its own context and domain, the simulator in lockstep waits for
the controller's answer to every sample, so a loop is the exact zero-delay sampled-data
loop τ_k = controller(x_k), faster than real time and reproducible to the bit whatever the
machine's load. The arm records every sample (``arm.trajectory``: the JointState's
``effort`` is the torque the simulator applied, so the tests read from the data which
sample each command was computed from). One loop runs without lockstep (the simulator on
its own clock, a single command released by hand), and one test runs both nodes out of
process, as the installed executables of a real colcon build, in real time: a late answer
there leaves τ(θ_k−1) in force for one more period, and the PD gains are chosen to stay
stable with a sample of delay.

Expected values come from the Pinocchio model of the arm (test/oracles.py), never from
twor_sim.model.dynamics.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from types import SimpleNamespace

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

from conftest import REPO, installed_env, spin_until, stop_cleanly
from oracles import PinocchioArm, rk4_reference
from recorders import JointStates
from twor_sim.control.gravity_compensation import GravityCompensationConfig, gravity_compensation_effort
from twor_sim.model.dynamics import ArmParams
from twor_sim.ros.gravity_compensation_node import GravityCompensationNode
from twor_sim.ros.monitor_node import PUSH_DURATION_SIM_S, PUSH_START_SIM_S
from twor_sim.stamps import stamp_to_ns

pytestmark = pytest.mark.ros

P = ArmParams(1.0, 1.0, 1.0, 1.0)  # config/twor_sim.yaml's model
PHYSICS_RATE, PUBLISH_RATE = 1000.0, 100.0  # config/twor_sim.yaml's rates
T = 1.0 / PUBLISH_RATE  # controller update period = sample period (s)
T_NS = round(1e9 * T)
STEPS = round(PHYSICS_RATE / PUBLISH_RATE)  # physics steps per sample
RECORD_QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
# PD gains: discrete closed loop (100 Hz, ZOH) spectral radius <= 0.971 over the workspace,
# also with one sample of delay, so a late answer now and then does not matter.
KP, KD = (150.0, 100.0), (40.0, 10.0)


def report(**numbers) -> None:
    """Measured numbers, shown with `pytest -s` (and in failure messages)."""
    print(" ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in numbers.items()))


# ------------------------------------------------------------------------------ harness


def span_after(rec: JointStates, i0: int | None) -> float:
    """Simulated seconds recorded after sample i0."""
    if i0 is None or not rec.messages:
        return -1.0
    return (stamp_to_ns(rec.messages[-1].header.stamp) - stamp_to_ns(rec.messages[i0].header.stamp)) * 1e-9


# ---------------------------------------------------------------------- hold and fall

HOLD_SECONDS = 10.0


def random_poses(n=3, seed=2024):
    rng = np.random.default_rng(seed)
    return [tuple(float(x) for x in rng.uniform(-math.pi, math.pi, 2)) for _ in range(n)]


def released(tr) -> int | None:
    """Index of the first sample whose period ran with a command (wait_for_command's hold
    released): it moved, or a torque was applied."""
    moved = np.any(tr.velocities != 0.0, axis=1) | np.any(tr.efforts != 0.0, axis=1)
    return int(np.argmax(moved)) if moved.any() else None


def compensated_arm(twor_arm, sim_params: dict, ctl_params: dict):
    """An arm (lockstep, held until the first command, limits out of the way) with a
    gravity_compensation controller."""
    arm = twor_arm(wait_for_command=True, effort_limits=[1000.0, 1000.0], **sim_params)
    ctl = GravityCompensationNode(context=arm.context,
                                  parameter_overrides=[Parameter(k, value=v) for k, v in ctl_params.items()])
    arm.add_node(ctl)
    return arm, ctl


@pytest.mark.slow
def test_compensation_holds_random_poses(twor_arm):
    """wait_for_command + pure compensation: no drift beyond 1e-9 rad over 10 s simulated.

    command_timeout is 0 (as without lockstep, where a stall of the machine could time the
    command out); the controller is shown to be live to the end instead (every sample
    answered, last applied torque = G(θ) of the last samples)."""
    poses = random_poses()
    pin = PinocchioArm(P)
    for q0 in poses:
        arm, ctl = compensated_arm(twor_arm, dict(initial_positions=list(q0), command_timeout=0.0), {})
        arm.run(HOLD_SECONDS + T)  # 10 s after the release at the first answer
        tr = arm.trajectory
        stamps, q, dq, eff = tr.t_ns, tr.positions, tr.velocities, tr.efforts
        i0 = released(tr)
        assert i0 == 1  # lockstep: sample 0's answer drives the first period
        assert np.all(np.diff(stamps) > 0)
        assert (stamps[-1] - stamps[i0]) * 1e-9 >= HOLD_SECONDS - 1e-9
        drift = float(np.max(np.abs(q - q0)))
        n_after = len(stamps) - i0
        report(pose=str(np.round(q0, 3)), drift=drift, max_speed=float(np.max(np.abs(dq))), samples=n_after,
               commands=ctl.commands_sent)
        assert drift <= 1e-9, f"pose {q0}: drift {drift:.3g} rad"
        # The controller was live: it answered every sample (lockstep), and the torque applied
        # at the end is the gravity torque of the pose (not a stale or zero command).
        assert ctl.commands_sent >= len(stamps) - 1
        np.testing.assert_allclose(eff[-1], pin.gravity(q[-1]), rtol=0, atol=1e-12)
        assert np.max(np.abs(pin.gravity(q0))) > 0.5  # a pose that needs holding up


def test_without_controller_the_same_arm_falls(twor_arm):
    """Same simulator set-up without lockstep and without a controller: held until a
    command comes, then released with one zero command, the arm falls along the trajectory
    of a textbook RK4 over Pinocchio's ABA from the same pose."""
    poses = random_poses()
    accel = PinocchioArm(P).accel()
    n = round(PUBLISH_RATE)  # 1 s of samples after the last held one (i0 - 1)
    for q0 in poses:
        arm = twor_arm(lockstep=False, wait_for_command=True, effort_limits=[1000.0, 1000.0],
                       initial_positions=list(q0), real_time_factor=HOLD_RTF, command_timeout=0.0)
        # Brakes on until a command comes: the arm is held exactly while nothing is sent.
        arm.run(0.05)
        tr = arm.trajectory
        assert len(tr) == 6 and np.all(tr.positions == q0) and np.all(tr.velocities == 0.0)
        arm.node.create_publisher(Float64MultiArray, "effort_commands", 10).publish(
            Float64MultiArray(data=[0.0, 0.0]))
        for _ in range(40):  # the command lands when it lands (no lockstep): run until 1 s after it
            arm.run(0.1)
            tr = arm.trajectory
            i0 = released(tr)
            if i0 is not None and len(tr) > i0 - 1 + n:
                break
        assert i0 is not None, "the zero command never released the hold"
        stamps, q = tr.t_ns, tr.positions
        assert np.all(np.diff(stamps[i0 - 1:i0 + n]) == T_NS)
        ref = rk4_reference(accel, (*q0, 0.0, 0.0), 1.0 / PHYSICS_RATE, n * STEPS)[::STEPS]
        fall = float(np.max(np.abs(q[i0 - 1 + n] - q0)))
        dev = float(np.max(np.abs(q[i0 - 1:i0 + n] - ref[:, :2])))
        report(pose=str(np.round(q0, 3)), fall_after_1s=fall, dev_from_oracle=dev)
        assert fall > 0.1  # eight orders of magnitude beyond the compensated drift bound
        assert dev <= 1e-9


HOLD_RTF = 2.5  # the free-running fall: faster than real time


# --------------------------------------------------------------------- feed-forward pulse

PULSE_POSE = (0.4, -1.1)
PULSE_TAU = (3.0, 0.5)  # N·m; M⁻¹τ ≈ (1.27, −1.34): joint 2 moves against its own torque
PULSE_TIMEOUT = 0.3  # s: the controller's feedforward_timeout ends the pulse after 30 samples
PULSE_WINDOW = 1.0  # s observed from the pulse's start


def _gravity_jacobian(pin: PinocchioArm, q, h=1e-6) -> np.ndarray:
    return np.column_stack([(pin.gravity(q + h * e) - pin.gravity(q - h * e)) / (2 * h) for e in np.eye(2)])


def _command_sources(stamps, q, dq, eff, cfg: GravityCompensationConfig, ffs, max_age=25):
    """For each period k (sample k → k+1), the (age, feed-forward) of the command applied
    in it: eff[k+1] equals gravity_compensation_effort(θ_{k−age}, θ̇_{k−age}, ff) bit for bit."""
    out = {}
    for k in range(len(stamps) - 1):
        applied = (eff[k + 1][0], eff[k + 1][1])
        for age in range(0, min(max_age, k) + 1):
            j = k - age
            hit = next((f for f in ffs
                        if gravity_compensation_effort(cfg, tuple(q[j]), tuple(dq[j]), f) == applied), None)
            if hit is not None:
                out[k] = (age, hit)
                break
    return out


def test_feedforward_pulse_matches_gravity_free_dynamics(twor_arm):
    """A torque pulse on feedforward_efforts moves the compensated arm as if there were no
    gravity, up to what the controller's sampling explains.

    The bound. Over period k the simulator applies G(θ_j) + τ_ff,k, where θ_j is the sample
    the command was computed from (j = k when on time, as always in lockstep; the ages are
    read from the data all the same). Against the gravity-free arm driven by the same
    τ_ff,k, the difference is a torque disturbance d(t) = G(θ_j) − G(θ(t)), so

        |d(t)| ≤ ‖∂G/∂θ‖ ‖θ̇‖ (t − t_j),   whose mean over the period is ‖∂G/∂θ‖ ‖θ̇‖ (k − j + ½) T,

    and, to first order (evaluated along the reference trajectory),

        |θ(t) − θ_ref(t)| ≤ B(t) = ∫₀ᵗ ∫₀ˢ ‖M⁻¹‖ ‖∂G/∂θ‖ ‖θ̇‖ (age + ½) T dr ds.

    B is rigorous to first order but pessimistic (norms of products, worst directions):
    on time it is ~7 % of the motion over the 1 s window and ~5× the deviation measured.
    So the deviation is also checked against the first-order *prediction*, the same
    double integral with the mean disturbance −(age + ½) T ∂G/∂θ θ̇ in place of its norm
    bound: gravity compensated (age + ½) T late. It must agree to within 30 % of its size
    (second-order terms; measured ~16 %). That fails if the hold were not a zero-order hold
    at the sample boundaries (a command applied on arrival: lag ≈ 0, not T/2) or if the
    ages were misread (one sample late: 1.5 T, three times the effect).
    """
    arm, _ = compensated_arm(twor_arm, dict(initial_positions=list(PULSE_POSE)),
                             dict(feedforward_timeout=PULSE_TIMEOUT))
    ff_pub = arm.node.create_publisher(Float64MultiArray, "feedforward_efforts", 10)
    arm.run(5 * T)  # compensated samples
    i0 = released(arm.trajectory)
    ff_pub.publish(Float64MultiArray(data=list(PULSE_TAU)))
    arm.run(PULSE_WINDOW + 0.2)  # the pulse window (it starts when the controller has the pulse)
    tr = arm.trajectory
    stamps, q, dq, eff = tr.t_ns, tr.positions, tr.velocities, tr.efforts
    assert np.all(np.diff(stamps[i0:]) == T_NS), "the recorder missed samples"

    cfg = GravityCompensationConfig(P)  # the controller's law, to recognise its commands bit for bit
    src = _command_sources(stamps, q, dq, eff, cfg, [(0.0, 0.0), PULSE_TAU])
    missing = [k for k in range(i0, len(stamps) - 1) if k not in src]
    assert not missing, f"periods whose applied torque is no command of the controller: {missing[:5]}"
    with_ff = sorted({k - src[k][0] for k in src if src[k][1] == PULSE_TAU})  # samples answered with ff
    late = sum(1 for k in src if k >= i0 and src[k][0] > 0)
    assert late == 0  # lockstep: every command answers the sample just published
    # The stale rule ends the pulse: 30 consecutive samples answered with it.
    span = with_ff[-1] - with_ff[0] + 1
    assert span == round(PULSE_TIMEOUT / T), with_ff
    # Reference: the gravity-free arm from the state at the pulse's first period, driven by
    # the feed-forward the simulator actually applied in each period.
    s0 = min(k for k in src if src[k][1] == PULSE_TAU)
    n_per = round(PULSE_WINDOW / T)
    ff_k = [src[s0 + i][1] for i in range(n_per)]
    ages = [src[s0 + i][0] for i in range(n_per)]
    free = PinocchioArm(ArmParams(P.m1, P.m2, P.l1, P.l2, g=0.0))
    ref = rk4_reference(free.accel(), (*q[s0], *dq[s0]), 1.0 / PHYSICS_RATE, n_per * STEPS,
                        torque=lambda i: ff_k[i // STEPS])
    dev = np.max(np.abs(q[s0:s0 + n_per + 1] - ref[::STEPS, :2]), axis=1)

    pin = PinocchioArm(P)
    dt = 1.0 / PHYSICS_RATE

    def bound(age_of):
        w = np.array([np.linalg.norm(np.linalg.inv(pin.mass_matrix(x[:2])), 2)
                      * np.linalg.norm(_gravity_jacobian(pin, x[:2]), 2) * np.linalg.norm(x[2:])
                      * (age_of(i) + 0.5) * T for i, x in enumerate(ref[:-1])])
        w = np.append(w, w[-1])
        ev = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * dt)])
        b = np.concatenate([[0.0], np.cumsum(0.5 * (ev[1:] + ev[:-1]) * dt)])
        return b[::STEPS]

    def age_of(i):
        return ages[min(i // STEPS, n_per - 1)]

    b_actual = bound(age_of)
    b_on_time = bound(lambda i: 0)

    # First-order prediction (not a bound): the mean disturbance over a period is
    # −(age + ½) T ∂G/∂θ θ̇, i.e. gravity compensated (age + ½) T late; integrate twice.
    acc = np.array([np.linalg.solve(pin.mass_matrix(x[:2]),
                                    -(age_of(i) + 0.5) * T * _gravity_jacobian(pin, x[:2]) @ x[2:])
                    for i, x in enumerate(ref)])
    vel = np.concatenate([[[0.0, 0.0]], np.cumsum(0.5 * (acc[1:] + acc[:-1]) * dt, axis=0)])
    pred = np.concatenate([[[0.0, 0.0]], np.cumsum(0.5 * (vel[1:] + vel[:-1]) * dt, axis=0)])[::STEPS]
    actual = q[s0:s0 + n_per + 1] - ref[::STEPS, :2]
    pred_err = float(np.max(np.abs(actual - pred)) / np.max(np.abs(pred)))
    motion = np.max(np.abs(ref[::STEPS, :2] - ref[0, :2]), axis=1)
    report(pulse_dev=float(dev.max()), bound=float(b_actual[-1]), bound_on_time=float(b_on_time[-1]),
           ratio=float(np.max(dev[1:] / (b_actual[1:] + 1e-15))), motion=float(motion[-1]), late_periods=late,
           predicted=str(pred[-1]), actual=str(actual[-1]), pred_rel_err=pred_err)

    # It moves in the pulse's direction: positive work, and the displacement at the end of
    # the pulse has the sign of M⁻¹τ on each joint.
    k_end = round(PULSE_TIMEOUT / T)
    disp = q[s0 + k_end] - q[s0]
    assert float(np.dot(disp, PULSE_TAU)) > 0
    np.testing.assert_array_equal(np.sign(disp), np.sign(np.linalg.solve(pin.mass_matrix(q[s0]), PULSE_TAU)))
    assert motion[-1] > 0.1
    assert b_on_time[-1] < 0.15 * motion[-1], "the bound would not be a test"
    assert np.all(dev <= b_actual + 1e-12), (
        f"deviation from the gravity-free arm {dev.max():.3g} rad exceeds the sampling bound "
        f"{b_actual[-1]:.3g} rad (late periods: {late})")
    assert pred_err <= 0.3, f"deviation {actual[-1]} is not the sampling effect predicted, {pred[-1]}"


# ------------------------------------------------------------------------ PD and mismatch

STEP_FROM, STEP_TO = (0.3, -0.5), (0.8, -0.9)
SETTLE_SECONDS, CHECK_LAST = 5.0, 0.5


def _last_samples(stamps, q):
    last = stamps >= stamps[-1] - round(CHECK_LAST * 1e9)
    return q[last], q


def _run_to_steady_state(executor, rec, seconds=SETTLE_SECONDS):
    """Out of process: spin until ``seconds`` after the release; the last CHECK_LAST s."""
    def recorded():  # (what released() reads, from every sample so far)
        _, _, dq, eff = rec.arrays()
        return SimpleNamespace(velocities=dq, efforts=eff)

    spin_until(executor, lambda: released(recorded()) is not None, 20.0, "the hold to release")
    i0 = released(recorded())
    spin_until(executor, lambda: span_after(rec, i0) >= seconds, seconds + 30.0, "settling")
    stamps, q, dq, eff = rec.arrays()
    return _last_samples(stamps, q)


def _settle(arm, seconds=SETTLE_SECONDS):
    """Lockstep: ``seconds`` after the release (at the first answer); the last CHECK_LAST s."""
    arm.run(seconds + T)
    tr = arm.trajectory
    assert released(tr) == 1
    return _last_samples(tr.t_ns, tr.positions)


@pytest.mark.slow
def test_pd_plus_gravity_reaches_a_step_target(twor_arm):
    arm, _ = compensated_arm(twor_arm, dict(initial_positions=list(STEP_FROM)),
                             dict(kp=list(KP), kd=list(KD), target_positions=list(STEP_TO)))
    q_last, q = _settle(arm)
    err = float(np.max(np.abs(q_last - STEP_TO)))
    travelled = float(np.max(np.abs(q - STEP_FROM)))
    report(pd_err=err, travelled=travelled)
    assert err <= 1e-6, f"steady-state error {err:.3g} rad"
    assert travelled > 0.4  # it did move to the target


@pytest.mark.slow
def test_model_mismatch_steady_state_error_is_the_linear_prediction(twor_arm):
    """Controller believes m2 10 % heavier. At rest G_true(θ) = G_ctrl(θ) + Kp(θ* − θ), so
    e = θ* − θ ≈ Kp⁻¹ [G_true(θ*) − G_ctrl(θ*)] to first order in Kp⁻¹ ∂ΔG/∂θ (~1 %)."""
    believed = ArmParams(P.m1, 1.1 * P.m2, P.l1, P.l2, P.g)
    arm, _ = compensated_arm(twor_arm, dict(initial_positions=list(STEP_FROM)),
                             dict(kp=list(KP), kd=list(KD), target_positions=list(STEP_TO),
                                  masses=[believed.m1, believed.m2]))
    q_last, _ = _settle(arm)
    true, ctrl = PinocchioArm(P), PinocchioArm(believed)
    kp = np.asarray(KP)
    target = np.asarray(STEP_TO)
    e_lin = (true.gravity(target) - ctrl.gravity(target)) / kp
    theta = target.copy()  # the exact rest point, by fixed-point iteration (a contraction here)
    for _ in range(200):
        theta = target - (true.gravity(theta) - ctrl.gravity(theta)) / kp
    e = target - q_last[-1]
    spread = float(np.max(np.ptp(q_last, axis=0)))
    rel = np.abs(e - e_lin) / np.abs(e_lin)
    report(mismatch_err=str(e), predicted=str(e_lin), rel_diff=float(rel.max()),
           vs_exact_rest=float(np.max(np.abs(q_last[-1] - theta))), spread=spread)
    assert spread <= 1e-6  # settled
    assert np.all(rel <= 0.03), f"e = {e}, Kp⁻¹ΔG(θ*) = {e_lin}"
    np.testing.assert_allclose(q_last[-1], theta, rtol=0, atol=1e-6)
    assert np.min(np.abs(e)) > 5e-3  # the mismatch is visible (no error with the true model)


# --------------------------------------------------------------------- out of process


@pytest.mark.slow
def test_installed_executables_close_the_pd_loop(colcon_install, ros_context, executor):
    """Both nodes as installed by colcon, started as `ros2 run` would with the installed
    config/twor_sim.yaml (in lockstep at the file's real_time_factor 1, so that a loaded
    machine cannot make an answer late): PD + G reaches the step target; SIGINT ends both
    cleanly."""
    env = installed_env(colcon_install)
    config = colcon_install / "share/twor_sim/config/twor_sim.yaml"
    # Root namespace (this pytest run has a ROS_DOMAIN_ID of its own). A plain `-p kp:=...`
    # counts as `/**` and loses to the file's `/**/gravity_compensation:` section: name the node.
    ns = "/"
    common = ["--ros-args", "--params-file", str(config)]
    sim = subprocess.Popen([str(colcon_install / "lib/twor_sim/simulator_node"), *common,
                            "-p", f"simulator:initial_positions:=[{STEP_FROM[0]}, {STEP_FROM[1]}]",
                            "-p", "simulator:effort_limits:=[1000.0, 1000.0]",
                            "-p", "simulator:lockstep:=true", "-p", "simulator:lockstep_timeout:=10.0"],
                           env=env, cwd="/", stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    gc = "gravity_compensation"
    ctl = subprocess.Popen([str(colcon_install / "lib/twor_sim/gravity_compensation_node"), *common,
                            "-p", f"{gc}:kp:=[{KP[0]}, {KP[1]}]", "-p", f"{gc}:kd:=[{KD[0]}, {KD[1]}]",
                            "-p", f"{gc}:target_positions:=[{STEP_TO[0]}, {STEP_TO[1]}]"],
                           env=env, cwd="/", stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        node = Node("recorder", context=ros_context, namespace=ns)
        rec = JointStates(node)
        executor.add_node(node)
        for p, name in ((sim, "simulator_node"), (ctl, "gravity_compensation_node")):
            assert p.poll() is None, f"{name} died at start: {p.communicate()[1][-2000:]}"
        q_last, q = _run_to_steady_state(executor, rec)
        err = float(np.max(np.abs(q_last - STEP_TO)))
        report(installed_pd_err=err)
        assert err <= 1e-6
    finally:
        for p, name in ((ctl, "gravity_compensation_node"), (sim, "simulator_node")):
            if p.poll() is None:
                stop_cleanly(p, signal.SIGINT, 20, name)
            else:
                pytest.fail(f"{name} exited early ({p.returncode}): {p.communicate()[1][-2000:]}")


# --------------------------------------------------------------------- demo
# (the launch file: test_launch.py)


def _demo(*args, **kwargs):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"  # from conftest: the network rule
    return subprocess.Popen([sys.executable, "-u", "-m", "twor_sim.ros.demo", *args], cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


def _state_lines(out: str):
    return [ln for ln in out.splitlines() if ln.startswith("t=")]


def test_demo_shows_the_held_arm_and_exits_0_after_duration():
    proc = _demo("--duration", "2")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "Traceback" not in err
    assert "discovery LOCALHOST" in out
    lines = _state_lines(out)
    assert len(lines) >= 3, out  # ~4 per second, plain lines (stdout is not a TTY)
    last = lines[-1]
    # The configured pose (config/twor_sim.yaml: [0.3, -0.5]) held by the compensation,
    # with the gravity torque G(θ) applied (Pinocchio) and E = V(θ).
    assert "theta=[+0.300000, -0.500000]" in last and "dtheta=[+0.000000, +0.000000]" in last
    g = PinocchioArm(P).gravity([0.3, -0.5])
    assert f"tau=[{g[0]:+8.4f}, {g[1]:+8.4f}]" in last
    _, v = PinocchioArm(P).energy([0.3, -0.5], [0.0, 0.0])
    assert f"E={v:+.9f} J" in last


def _numbers(line: str, key: str):
    return [float(x) for x in line.split(key + "=[", 1)[1].split("]", 1)[0].split(",")]


def test_demo_push_sets_the_weightless_arm_coasting():
    """--push 3 0: the arm leaves the pose in the direction of M⁻¹τ (θ̈1 = M22 τ1 / det M > 0,
    θ̈2 = −M12 τ1 / det M < 0 here) and then coasts: gravity compensated, no damping, so
    the kinetic energy T = ½ θ̇ᵀMθ̇ (Pinocchio) stays nearly constant. Not exactly: the
    controller's G(θ_k) is held over each 10 ms sample while the arm moves, and that lag
    does work ∫ θ̇ᵀ(G(θ_k) − G(θ)) dt ≈ ½ T_s θ̇ᵀ(∂G/∂θ)θ̇ per second ≈ 0.01 J/s here, about
    5 % of T per second (the feed-forward pulse test bounds this lag rigorously).

    In lockstep (``--lockstep``): each G(θ_k) is then applied over exactly its own sample.
    In real time a loaded machine makes the controller answer late, and a torque held over
    d samples does d times that work (31 % of T seen at a load average of 10). T is taken
    from the lines after the push: the feed-forward is not part of lockstep, so its end may
    reach the simulator a sample or two late."""
    proc = _demo("--duration", "4", "--push", "3", "0", "--lockstep")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    lines = _state_lines(out)
    held = [ln for ln in lines if "dtheta=[+0.000000, +0.000000]" in ln]
    moving = [ln for ln in lines if ln not in held]
    assert held and len(moving) >= 3, out
    q, dq = _numbers(moving[-1], "theta"), _numbers(moving[-1], "dtheta")
    assert q[0] > 0.3 + 0.1 and q[1] < -0.5 - 0.1
    assert dq[0] > 0.0 and dq[1] < 0.0  # still coasting in the push's direction
    pin = PinocchioArm(P)
    # Once the push is over (its last sample and the zero that follows it in): coasting.
    coast_from = PUSH_START_SIM_S + PUSH_DURATION_SIM_S + 0.03
    coasting = [ln for ln in moving if float(ln[2:].split("s", 1)[0]) >= coast_from]
    assert len(coasting) >= 3, out
    kinetic = [pin.energy(_numbers(ln, "theta"), _numbers(ln, "dtheta"))[0] for ln in coasting]
    spread = (max(kinetic) - min(kinetic)) / max(kinetic)
    assert 0.05 < kinetic[0] and spread < 0.2, (kinetic[0], spread)
    print(f"kinetic energy after the push {kinetic[0]:.4f} J, spread {spread:.1%} over {len(kinetic)} lines")
    held_q = _numbers(held[-1], "theta")
    assert held_q == [0.3, -0.5]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_demo_stops_cleanly_on_signal(sig):
    proc = _demo()
    try:
        deadline = time.monotonic() + 30
        for line in proc.stdout:  # block until the first state line: the demo is running
            if line.startswith("t="):
                break
            assert time.monotonic() < deadline
    finally:
        stop_cleanly(proc, sig, 20, "the demo")


def test_demo_help_and_bad_arguments():
    proc = _demo("--help")
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0 and "--duration SECONDS" in out
    proc = _demo("--duration", "-1")
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 2 and "--duration" in err and "Traceback" not in err
