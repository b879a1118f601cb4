"""The computed_torque node alone, in-process: a test node feeds it JointStates and
JointTrajectories and reads its effort_commands and ~/desired.

Expected torques come from Pinocchio's RNEA (test/oracles.py) with the reference
acceleration a_ref = θ̈_d + Kp e + Kd ė; desired states from closed forms written here.
Waiting is always on a condition with a deadline (spin_until). "No command was sent for
message A" is shown by sending a good message B after it: messages and the answers to
them are delivered in order, so the next command to arrive must be B's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from conftest import spin_until
from oracles import PinocchioArm
from recorders import Commands, JointStates
from twor_sim.model.dynamics import ArmParams
from twor_sim.ros.computed_torque_node import ComputedTorqueNode
from twor_sim.ros.params.binding import ConfigurationError

pytestmark = pytest.mark.ros

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
P = ArmParams(1.0, 1.0, 1.0, 1.0)
S = 1_000_000_000
KP, KD = 100.0, 20.0  # the defaults


class Probe(Node):
    """Publishes joint_states and joint_trajectory; records effort_commands and ~/desired."""

    def __init__(self, context, ns=""):
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

        super().__init__("ct_probe", context=context)
        self.JointState, self.JointTrajectory, self.Point = JointState, JointTrajectory, JointTrajectoryPoint
        self.js = self.create_publisher(JointState, "joint_states", QOS)
        self.traj = self.create_publisher(JointTrajectory, "joint_trajectory", QOS)
        self.commands = Commands(self, qos=QOS).commands
        self.desired = JointStates(self, "computed_torque/desired", QOS).messages

    def send(self, t_ns, q=(0.3, -0.5), dq=(0.0, 0.0), names=("joint1", "joint2"), velocity=None):
        msg = self.JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(t_ns), S)
        msg.name = list(names)
        msg.position = [float(v) for v in q]
        msg.velocity = [float(v) for v in (dq if velocity is None else velocity)]
        self.js.publish(msg)

    def send_trajectory(self, points, names=("joint1", "joint2"), start_ns=0):
        """points: (time_from_start ns, positions, velocities, accelerations)."""
        msg = self.JointTrajectory()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(start_ns), S)
        msg.joint_names = list(names)
        for t, pos, vel, acc in points:
            pt = self.Point(positions=[float(x) for x in pos], velocities=[float(x) for x in vel],
                            accelerations=[float(x) for x in acc])
            pt.time_from_start.sec, pt.time_from_start.nanosec = divmod(int(t), S)
            msg.points.append(pt)
        self.traj.publish(msg)


@pytest.fixture
def setup(ros_context, executor):
    """make(**params) -> (controller, probe), both spinning in ``executor``, connected."""

    def make(**params):
        ctl = ComputedTorqueNode(context=ros_context,
                                 parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        probe = Probe(ros_context)
        executor.add_node(ctl)
        executor.add_node(probe)
        spin_until(executor, lambda: probe.js.get_subscription_count() >= 1
                   and probe.traj.get_subscription_count() >= 1
                   and ctl._pub.get_subscription_count() >= 1
                   and ctl._desired_pub.get_subscription_count() >= 1, what="discovery")
        return ctl, probe

    return make


def expected(pin, q, dq, qd, vd, ad, kp=(KP, KP), kd=(KD, KD), limit=100.0):
    a_ref = np.asarray(ad) + np.multiply(kp, np.subtract(qd, q)) + np.multiply(kd, np.subtract(vd, dq))
    return np.clip(pin.inverse_dynamics(q, dq, a_ref), -limit, limit)


def answer(executor, probe, t_ns, q, dq=(0.0, 0.0), **kw):
    """Send one JointState and wait for its command and its ~/desired."""
    n, m = len(probe.commands), len(probe.desired)
    probe.send(t_ns, q, dq, **kw)
    spin_until(executor, lambda: len(probe.commands) > n and len(probe.desired) > m, what="the answer")
    return np.array(probe.commands[-1]), probe.desired[-1]


def test_one_command_and_one_desired_per_joint_state_holding_the_first_pose(executor, setup):
    ctl, probe = setup()
    pin = PinocchioArm(P)
    rng = np.random.default_rng(3)
    q0 = (0.3, -0.5)
    states = [(q0, (0.0, 0.0))]
    states += [(tuple(rng.uniform(-1, 1, 2)), tuple(rng.uniform(-1, 1, 2))) for _ in range(8)]
    for k, (q, dq) in enumerate(states):
        probe.send(S + k * 10_000_000, q, dq)
    spin_until(executor, lambda: len(probe.commands) >= len(states) and len(probe.desired) >= len(states),
               what="9 answers")
    executor.spin_once(timeout_sec=0.2)
    assert len(probe.commands) == len(states) == ctl.commands_sent and len(probe.desired) == len(states)
    for k, ((q, dq), cmd, des) in enumerate(zip(states, probe.commands, probe.desired)):
        np.testing.assert_allclose(cmd, expected(pin, q, dq, q0, (0, 0), (0, 0)), rtol=0, atol=1e-11)
        assert (des.header.stamp.sec, des.header.stamp.nanosec) == divmod(S + k * 10_000_000, S)
        assert list(des.name) == ["joint1", "joint2"]
        assert tuple(des.position) == q0 and tuple(des.velocity) == (0.0, 0.0)
        np.testing.assert_allclose(des.effort, pin.inverse_dynamics(q, dq, (0.0, 0.0)), atol=1e-12)


def test_follows_a_cubic_trajectory_matched_by_name(executor, setup):
    """Stamp 0: it starts at the next JointState. One point, given with velocities, in
    reversed joint order: a cubic from the held pose at rest, p0 + Δ (3s² − 2s³)."""
    ctl, probe = setup()
    pin = PinocchioArm(P)
    q0, goal, T = np.array([0.3, -0.5]), np.array([1.0, 0.2]), 2.0
    answer(executor, probe, 10 * S, q0)
    probe.send_trajectory([(2 * S, goal[::-1], (0.0, 0.0), ())], names=("joint2", "joint1"))
    spin_until(executor, lambda: ctl.trajectories_accepted == 1, what="the trajectory")
    t_start = 10 * S + 10_000_000
    rng = np.random.default_rng(5)
    for t in [0.0, 0.25, 1.0, 1.7, 2.0, 3.0]:
        q, dq = q0 + rng.uniform(-0.1, 0.1, 2), rng.uniform(-0.5, 0.5, 2)
        cmd, des = answer(executor, probe, t_start + round(t * S), q, dq)
        s = min(t / T, 1.0)
        qd = q0 + (goal - q0) * (3 * s**2 - 2 * s**3)
        vd = (goal - q0) * (6 * s - 6 * s**2) / T
        ad = (goal - q0) * (6 - 12 * s) / T**2 if t < T else np.zeros(2)
        np.testing.assert_allclose(des.position, qd, atol=1e-12)
        np.testing.assert_allclose(des.velocity, vd, atol=1e-12)
        np.testing.assert_allclose(des.effort, pin.inverse_dynamics(q, dq, ad), atol=1e-11)
        np.testing.assert_allclose(cmd, expected(pin, q, dq, qd, vd, ad), atol=1e-10)


@pytest.mark.parametrize("names, points, reason", [
    (("joint1", "elbow"), [(S, (0, 0), (), ())], "unknown joint 'elbow'"),
    (("joint1",), [(S, (0,), (), ())], "joint 'joint2' is missing"),
    (("joint1", "joint2"), [(S, (0, math.nan), (), ())], "position of joint 'joint2' is nan"),
    (("joint1", "joint2"), [(S, (0, 0), (), ()), (S, (1, 1), (), ())], "is not after point 0's"),
    (("joint1", "joint2"), [(S, (0, 0), (1.0,), ())], "point 0 has 1 velocities for 2 joints"),
    (("joint1", "joint2"), [], "has no points"),
])
def test_invalid_trajectories_are_refused_and_the_current_one_goes_on(executor, setup, names, points, reason):
    ctl, probe = setup()
    q0 = (0.3, -0.5)
    answer(executor, probe, S, q0)
    probe.send_trajectory([(S, (1.0, 1.0), (), ())], start_ns=2 * S)  # linear, from 2 s to 3 s
    spin_until(executor, lambda: ctl.trajectories_accepted == 1, what="the first trajectory")
    probe.send_trajectory(points, names=names)
    spin_until(executor, lambda: ctl.rejected == 1, what="the refusal")
    assert reason in ctl.last_rejection and ctl.trajectories_accepted == 1
    _, des = answer(executor, probe, 2 * S + S // 2, q0)
    np.testing.assert_allclose(des.position, [0.65, 0.25], atol=1e-12)  # halfway: the first trajectory
    _, des = answer(executor, probe, 4 * S, q0)
    assert tuple(des.position) == (1.0, 1.0)


@pytest.mark.parametrize("bad, reason", [
    (dict(names=("joint1",), q=(0.1,), dq=(0.0,)), "joint 'joint2' is missing"),
    (dict(velocity=()), "no velocities"),
    (dict(q=(math.nan, 0.0)), "position of joint 'joint1' is nan"),
])
def test_bad_joint_state_gets_no_command(executor, setup, bad, reason):
    ctl, probe = setup()
    kwargs = dict(q=(0.3, -0.5))
    kwargs.update(bad)
    probe.send(S, kwargs.pop("q"), kwargs.pop("dq", (0.0, 0.0)), **kwargs)
    cmd, des = answer(executor, probe, S + 10_000_000, (0.2, 0.1))
    assert len(probe.commands) == 1 and ctl.rejected == 1 and reason in ctl.last_rejection
    assert tuple(des.position) == (0.2, 0.1)  # the first *accepted* pose is the one held


def test_effort_limits_and_run_time_gains(executor, setup):
    ctl, probe = setup(effort_limits=[3.0, 2.0])
    pin = PinocchioArm(P)
    cmd, _ = answer(executor, probe, S, (0.3, -0.5))
    np.testing.assert_allclose(cmd, np.clip(pin.gravity((0.3, -0.5)), [-3, -2], [3, 2]), atol=1e-12)
    assert ctl.set_parameters([Parameter("kp", value=[9.0, 4.0]),
                               Parameter("effort_limits", value=[math.inf, math.inf])])[0].successful
    q, dq = (0.2, -0.4), (0.1, 0.3)
    cmd, _ = answer(executor, probe, S + 10_000_000, q, dq)
    np.testing.assert_allclose(cmd, expected(pin, q, dq, (0.3, -0.5), (0, 0), (0, 0), kp=(9.0, 4.0),
                                             limit=math.inf), atol=1e-11)
    result = ctl.set_parameters([Parameter("kd", value=[-1.0, 0.0])])[0]
    assert not result.successful and "parameter 'kd' must be >= 0" in result.reason
    assert ctl.config.kd == (KD, KD)


@pytest.mark.parametrize("name, value, reason", [
    ("kp", [1.0], "parameter 'kp' must have exactly 2 values"),
    ("ki", [-1.0, 0.0], "parameter 'ki' must be >= 0"),
    ("effort_limits", [0.0, 1.0], "parameter 'effort_limits' must be > 0"),
    ("masses", [1.0, 0.0], "parameter 'masses' must be > 0"),
])
def test_invalid_start_up_parameters_raise_configuration_error(ros_context, name, value, reason):
    with pytest.raises(ConfigurationError) as e:
        ComputedTorqueNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])
    assert reason in str(e.value)


def _fill(msg, values: dict) -> None:
    """Set a message's fields from the YAML of `ros2 topic pub` (nested dicts, lists of
    dicts for sequences of messages), as rosidl_runtime_py.set_message_fields does."""
    import importlib

    types = msg.get_fields_and_field_types()
    for key, value in values.items():
        if isinstance(value, dict):
            _fill(getattr(msg, key), value)
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            pkg, name = types[key].removeprefix("sequence<").rstrip(">").split("/")
            cls = getattr(importlib.import_module(f"{pkg}.msg"), name)
            items = []
            for v in value:
                items.append(cls())
                _fill(items[-1], v)
            setattr(msg, key, items)
        else:
            setattr(msg, key, value)


def test_the_docs_example_moves_the_arm_out_and_back(executor, setup):
    """docs/nodes.md's `ros2 topic pub --once --keep-alive 2 /joint_trajectory ...` line, parsed as ros2 topic
    pub parses it, is accepted: out to (1.2, 0.3) at 2 s, back at 4 s, cubic, at rest."""
    import shlex

    import yaml

    from conftest import REPO

    line = next(ln for ln in (REPO / "docs" / "nodes.md").read_text().splitlines()
                if ln.startswith("ros2 topic pub --once --keep-alive 2 /joint_trajectory"))
    args = shlex.split(line)
    assert args[6:8] == ["/joint_trajectory", "trajectory_msgs/msg/JointTrajectory"]
    ctl, probe = setup()
    msg = probe.JointTrajectory()
    _fill(msg, yaml.safe_load(args[8]))
    q0 = (0.3, -0.5)
    answer(executor, probe, S, q0)
    probe.traj.publish(msg)
    spin_until(executor, lambda: ctl.trajectories_accepted == 1, what="the docs' trajectory")
    t0 = S + 10_000_000  # stamp 0: it starts at the next JointState's time
    _, des = answer(executor, probe, t0, q0)
    assert tuple(des.position) == q0
    _, des = answer(executor, probe, t0 + S, q0)  # halfway out: a cubic from rest, at top speed
    np.testing.assert_allclose(des.position, [0.75, -0.1], atol=1e-12)
    np.testing.assert_allclose(des.velocity, [1.5 * 0.9 / 2, 1.5 * 0.8 / 2], atol=1e-12)
    for t, pose in ((2 * S, (1.2, 0.3)), (4 * S, q0), (9 * S, q0)):
        _, des = answer(executor, probe, t0 + t, q0)
        np.testing.assert_allclose(des.position, pose, atol=1e-12)
        np.testing.assert_allclose(des.velocity, (0.0, 0.0), atol=1e-12)


@pytest.mark.slow
def test_demo_with_computed_torque_follows_the_built_in_trajectory():
    """`make run ARGS="--controller computed_torque"`: the arm leaves the configured pose
    toward the demo's (pose + (0.9, 0.8)) and stays on the way (no instability)."""
    import os
    import subprocess
    import sys

    from conftest import REPO

    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run([sys.executable, "-u", "-m", "twor_sim.ros.demo", "--controller", "computed_torque",
                           "--duration", "5"], cwd=REPO, env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and "simulator + computed torque" in proc.stdout
    thetas = [[float(x) for x in ln.split("theta=[", 1)[1].split("]", 1)[0].split(",")]
              for ln in proc.stdout.splitlines() if ln.startswith("t=")]
    assert len(thetas) >= 8, proc.stdout
    assert thetas[0] == [0.3, -0.5]
    moved = np.max(np.abs(np.subtract(thetas, [0.3, -0.5])), axis=0)
    assert moved[0] > 0.3 and moved[1] > 0.3, proc.stdout  # it followed the move out
    assert np.all(np.subtract(thetas, [0.3, -0.5]) > -0.05) and np.all(np.subtract(thetas, [1.2, 0.3]) < 0.05)


@pytest.mark.slow
@pytest.mark.parametrize("arg, reason", [
    ("kp:=[1.0]", "parameter 'kp' must have exactly 2 values (got 1: [1.0])"),
    ("effort_limits:=[0.0, 1.0]", "parameter 'effort_limits' must be > 0 (got [0.0, 1.0])"),
])
def test_installed_executable_exits_2_with_a_reason_on_bad_parameters(start_installed, arg, reason):
    from conftest import refusal

    assert refusal(start_installed("computed_torque_node", arg), "computed_torque") == reason
