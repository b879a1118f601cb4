"""The imperfections in the ``simulator`` node (docs/interface.md, "Imperfections"), run in
lockstep through the testing kit with the PD + G controller, against references written
here: the seeded normals of numpy's default_rng(seed) in the specified order, and the
zero-delay sampled loop τ_k = controller(x_{k−d}) (zero before) integrated by a textbook RK4
over the closed-form θ̈ (test/oracles.py), Pinocchio's G in the control law.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from oracles import closed_form_accel, expected_effort, params_tuple, rk4_reference  # noqa: E402
from twor_sim.model.dynamics import ArmParams  # noqa: E402  (a value holder)
from twor_sim.ros.gravity_compensation_node import GravityCompensationNode  # noqa: E402
from twor_sim.stamps import stamp_to_ns  # noqa: E402

pytestmark = pytest.mark.ros

P = ArmParams(1.0, 1.0, 1.0, 1.0)
STEPS = 10  # physics 1000 Hz, publish 100 Hz (the defaults)
KP, KD = (60.0, 40.0), (15.0, 6.0)
START, TARGET = (0.3, -0.5), (0.6, -0.8)


def pd_controller(context):
    return GravityCompensationNode(context=context, parameter_overrides=[
        Parameter("kp", value=list(KP)), Parameter("kd", value=list(KD)),
        Parameter("target_positions", value=list(TARGET))])


class TruthRecorder:
    """~/true_joint_states by simulated time (copies of a sample counted once). In lockstep
    the sample at t = 0 is published again until answered, so the first stamp is t = 0."""

    def __init__(self, arm) -> None:
        self._rows: dict[int, tuple] = {}
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        arm.node.create_subscription(JointState, "/simulator/true_joint_states", self._on, qos)

    def _on(self, msg: JointState) -> None:
        self._rows.setdefault(stamp_to_ns(msg.header.stamp), (*msg.position, *msg.velocity, *msg.effort))

    @property
    def rows(self) -> dict[int, tuple]:
        start = min(self._rows, default=0)
        return {ns - start: row for ns, row in self._rows.items()}


def delayed_loop(x0, n, d):
    """x_0..x_n of the zero-delay loop fed the state d samples old: τ_k = controller(x_{k−d}),
    zero for k < d, held over [t_k, t_k+1)."""
    accel = closed_form_accel(*params_tuple(P))
    xs = [tuple(float(v) for v in x0)]
    for k in range(n):
        old = xs[k - d] if k >= d else None
        tau = (0.0, 0.0) if old is None else tuple(expected_effort(P, old[:2], old[2:], KP, KD, TARGET))
        xs.append(tuple(rk4_reference(accel, xs[-1], 1e-3, STEPS, torque=tau)[-1]))
    return np.array(xs)


def test_a_lockstep_loop_with_command_delay_3_is_the_loop_fed_the_state_3_samples_old(twor_arm):
    arm = twor_arm(initial_positions=list(START), command_delay=3, effort_limits=[1000.0, 1000.0])
    arm.add_node(pd_controller(arm.context))
    arm.run(1.0)
    tr = arm.trajectory
    ref = delayed_loop((*START, 0.0, 0.0), 100, 3)
    assert len(tr) == 101
    assert np.abs(tr.positions - ref[:, :2]).max() <= 1e-9
    assert np.abs(tr.velocities - ref[:, 2:]).max() <= 1e-9
    np.testing.assert_array_equal(tr.efforts[:4], 0.0)  # nothing delayed in force before boundary 3


def noise_run(twor_arm, seconds=0.3, **params):
    arm = twor_arm(initial_positions=list(START), **params)
    truth = TruthRecorder(arm)
    arm.add_node(pd_controller(arm.context))
    arm.run(seconds)
    tr = arm.trajectory
    return arm, truth, (tr.t_ns, tr.measured_positions, tr.measured_velocities, tr.efforts, tr)


def test_published_minus_true_is_sigma_times_the_seeded_normals_per_new_sample(twor_arm):
    sp, sv = [1e-3, 2e-3], [0.01, 0.02]
    arm, truth, (t_ns, q, dq, tau, tr) = noise_run(twor_arm, position_noise=sp, velocity_noise=sv,
                                                   noise_seed=7)
    rng = np.random.default_rng(7)
    assert sorted(truth.rows) == t_ns.tolist() and len(t_ns) == 31  # the truth beside every sample
    for k, t in enumerate(t_ns):
        n = rng.standard_normal(4)
        true = truth.rows[int(t)]
        np.testing.assert_allclose(q[k] - true[:2], np.multiply(sp, n[:2]), rtol=0, atol=1e-12)
        np.testing.assert_allclose(dq[k] - true[2:4], np.multiply(sv, n[2:]), rtol=0, atol=1e-12)
        np.testing.assert_array_equal(tau[k], true[4:])  # effort is τ_applied in both
        np.testing.assert_array_equal(tr.positions[k], true[:2])  # the kit's trajectory is the truth
        np.testing.assert_array_equal(tr.velocities[k], true[2:4])


def test_same_seed_same_run_bit_for_bit_under_a_hog_and_a_reset_restarts_the_sequence(twor_arm):
    params = dict(position_noise=[1e-3, 1e-3], velocity_noise=[0.01, 0.01], encoder_resolution=[1e-3, 0.0],
                  noise_seed=11)
    _, _, first = noise_run(twor_arm, **params)
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])  # a CPU hog during the second run
    try:
        arm, _, second = noise_run(twor_arm, **params)
    finally:
        hog.kill()
        hog.wait(timeout=10)
    for a, b in zip(first[:4], second[:4]):
        np.testing.assert_array_equal(a, b)
    counts = first[1][:, 0] / 1e-3
    np.testing.assert_allclose(counts, np.rint(counts), rtol=0, atol=1e-9)  # multiples of r
    before = len(arm.trajectory)
    arm.reset()
    arm.run(0.3)
    after = arm.trajectory  # the reset state is a sample of its own: the sequence from its start again
    np.testing.assert_array_equal(after.measured_positions[before:], first[1])
    np.testing.assert_array_equal(after.measured_velocities[before:], first[2])
    np.testing.assert_array_equal(after.positions[before:], first[4].positions)  # the truth too


def test_no_truth_topic_traffic_and_no_difference_at_defaults(twor_arm):
    arm, truth, _ = noise_run(twor_arm, seconds=0.1)
    assert truth.rows == {}
    assert arm.node.count_publishers("/simulator/true_joint_states") == 1  # declared, silent


@pytest.mark.parametrize("values, name", [
    ({"position_limits": [1.0, -1.0, -math.inf, math.inf]}, "position_limits"),
    ({"position_noise": [-1e-3, 0.0]}, "position_noise"),
    ({"position_limits": [0.5, 1.0, -math.inf, math.inf]}, "initial_positions"),
    ({"coulomb_friction": [20.0, 20.0]}, "physics_rate"),
    ({"command_delay": -1}, "command_delay"),
])
def test_bad_imperfections_are_refused_at_run_time_naming_the_parameter(twor_arm, values, name):
    arm = twor_arm()
    with pytest.raises(ValueError, match=f"'{name}'"):
        arm.set_parameters(**values)
