"""The simulator as ros2_control's topic hardware interface sees it (docs/interface.md):
``joint_commands`` (sensor_msgs/JointState, efforts by joint name) and ``robot_description``.

A stand-in for ``joint_state_topic_hardware_interface/JointStateTopicSystem`` publishes
exactly what that interface publishes for effort-only joints: a JointState naming every joint
(here in the other order than ``joint_names``), ``effort`` filled, ``position`` / ``velocity``
empty, stamped now, on a reliable depth-1 publisher (its ``rclcpp::QoS(1)``), and reads
``joint_states`` with the sensor-data QoS it uses. The loop it closes is PD + G computed here
with Pinocchio's gravity (test/oracles.py). In lockstep every sample lies on the exact
zero-delay loop (closed form + a textbook RK4, test/oracles.py) to 1e-9 rad.

``robot_description``: a subscriber that joins late (transient local) gets it, and Pinocchio
built from it gives the simulator's M, C θ̇ and G to 1e-12; a run-time change of ``lengths``
publishes a new one.
"""

from __future__ import annotations

import math
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rcl_interfaces.msg import Log  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from rclpy.qos import (  # noqa: E402
    DurabilityPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from conftest import spin_until  # noqa: E402
from oracles import PinocchioArm, closed_form_accel, expected_effort, rk4_reference  # noqa: E402
from twor_sim.model.dynamics import ArmParams, coriolis, gravity, mass_matrix  # noqa: E402
from twor_sim.ros.simulator_node import SimulatorNode  # noqa: E402
from twor_sim.stamps import stamp_to_ns  # noqa: E402

pytestmark = pytest.mark.ros

NAMES = ("shoulder", "elbow")
P = ArmParams(0.8, 1.5, 0.7, 0.5, 9.81)
ARM = dict(masses=[P.m1, P.m2], lengths=[P.l1, P.l2], gravity=P.g, joint_names=list(NAMES))
START, TARGET = (0.3, -0.5), (0.45, -0.3)
# Gentle (natural frequency ~3 rad/s, damping ~0.7): the real-time loop stays stable with the
# latencies of a loaded machine (tens of ms).
KP, KD = (22.0, 3.4), (10.0, 1.6)
PHYSICS_RATE, PUBLISH_RATE = 1000.0, 100.0
STEPS, T_NS = 10, 10_000_000
#: What the topic hardware interface publishes its commands with: rclcpp::QoS(1).
INTERFACE_COMMAND_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
ROSOUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
LATE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


class TopicInterface(Node):
    """What ros2_control's JointStateTopicSystem does with an effort-only arm and a PD + G
    controller behind it: on each joint_states sample, one command naming the joints in the
    reverse of ``joint_names`` order, efforts only. Records (sample stamp, θ, θ̇, τ sent in
    joint_names order)."""

    def __init__(self, context, *, states_qos=qos_profile_sensor_data, send=True):
        super().__init__("topic_interface", context=context)
        self.pub = self.create_publisher(JointState, "joint_commands", INTERFACE_COMMAND_QOS)
        self.sub = self.create_subscription(JointState, "joint_states", self._on_state, states_qos)
        self.samples: dict[int, tuple] = {}  # stamp -> (θ, θ̇, effort) as received
        self.sent: list[tuple[float, float]] = []
        self.send = send
        self.arm = PinocchioArm(P) if send else None

    def _on_state(self, m: JointState) -> None:
        by_name = {n: i for i, n in enumerate(m.name)}
        order = [by_name[n] for n in NAMES]
        q = [m.position[i] for i in order]
        dq = [m.velocity[i] for i in order]
        self.samples[stamp_to_ns(m.header.stamp)] = (tuple(q), tuple(dq), tuple(m.effort[i] for i in order))
        if not self.send:
            return
        # expected_effort's law, with one Pinocchio model (not one per call).
        law = self.arm.gravity(q) + np.multiply(KP, np.subtract(TARGET, q)) - np.multiply(KD, dq)
        tau = [float(v) for v in law]
        self.command(list(reversed(NAMES)), list(reversed(tau)))
        self.sent.append((tau[0], tau[1]))

    def command(self, names, efforts, positions=(), velocities=()) -> None:
        msg = JointState(name=list(names), effort=[float(v) for v in efforts],
                         position=[float(v) for v in positions], velocity=[float(v) for v in velocities])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub.publish(msg)


def simulator(ros_context, **params) -> SimulatorNode:
    base = dict(ARM, physics_rate=PHYSICS_RATE, publish_rate=PUBLISH_RATE, initial_positions=list(START),
                effort_limits=[1000.0, 1000.0], wait_for_command=True)
    base.update(params)
    overrides = [Parameter(k, value=v) for k, v in base.items()]
    return SimulatorNode(context=ros_context, parameter_overrides=overrides)


def test_the_topic_interface_closes_pd_plus_g_through_joint_commands(ros_context, executor):
    """Real time (the interface's way: no lockstep). The arm goes to the target and holds
    there; every sample's effort is one of the torques the interface sent, put back in
    joint_names order."""
    sim = simulator(ros_context, real_time_factor=1.0)
    hw = TopicInterface(ros_context)
    for n in (sim, hw):
        executor.add_node(n)
    spin_until(executor, lambda: hw.samples and max(hw.samples) - sim.start_time_ns >= 6 * 10**9, 60.0,
               "6 s simulated")
    stamps = sorted(hw.samples)
    # It went to the target (0.2 rad away at the start) and holds it over the last second.
    # A real-time loop's delay grows with the machine's load (5 mrad when quiet, 30 mrad seen
    # at a load average of 40), so this bound only says "held near the target, not fallen";
    # exactness is the lockstep test's below, which does not depend on the load.
    late = [hw.samples[s] for s in stamps if s - sim.start_time_ns >= 5e9]
    assert late and max(float(np.max(np.abs(np.subtract(q, TARGET)))) for q, _, _ in late) < 0.1
    sent = set(hw.sent)
    applied = [hw.samples[s][2] for s in stamps]
    moving = [e for e in applied if e != (0.0, 0.0)]
    assert len(moving) > 0.8 * len(applied)  # (zero only while held before the first command)
    assert all(e in sent for e in moving)
    # The torque holding the target is the gravity of the arm there (Pinocchio's).
    np.testing.assert_allclose(applied[-1], expected_effort(P, TARGET), atol=2e-2)


def oracle_loop(n: int):
    """Samples 0..n of the zero-delay PD + G loop: (θ, applied τ of the period before)."""
    accel = closed_form_accel(P.m1, P.m2, P.l1, P.l2, P.g)
    x = np.array([*START, 0.0, 0.0])
    qs, taus = [x[:2]], [np.zeros(2)]
    for _ in range(n):
        tau = expected_effort(P, x[:2], x[2:], KP, KD, TARGET)
        x = rk4_reference(accel, x, 1.0 / PHYSICS_RATE, STEPS, tuple(tau))[-1]
        qs.append(x[:2])
        taus.append(tau)
    return np.array(qs), np.array(taus)


def test_in_lockstep_the_loop_through_joint_commands_is_the_zero_delay_loop(ros_context, executor):
    """Lockstep answers by joint_commands as by effort_commands: each sample's answer acts
    over the next period, so every sample is on the exact sampled-data loop and its effort
    is the answer to the sample before (reordered to joint_names)."""
    sim = simulator(ros_context, lockstep=True, real_time_factor=0.0, lockstep_timeout=10.0,
                    wait_for_command=False)
    reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    hw = TopicInterface(ros_context, states_qos=reliable)
    for n in (sim, hw):
        executor.add_node(n)
    n = 200
    spin_until(executor, lambda: hw.samples and max(hw.samples) - sim.start_time_ns >= n * T_NS, 120.0,
               f"{n} samples in lockstep")
    q, tau = oracle_loop(n)
    got = {(s - sim.start_time_ns) // T_NS: row for s, row in hw.samples.items()}
    assert len(got) >= 0.9 * n
    for k, (pos, _, eff) in got.items():
        if k > n:
            continue
        np.testing.assert_allclose(pos, q[k], rtol=0, atol=1e-9, err_msg=f"θ of sample {k}")
        np.testing.assert_allclose(eff, tau[k], rtol=0, atol=1e-6, err_msg=f"τ of sample {k}")
    assert sim.lockstep_timeouts == 0
    assert float(np.max(np.abs(q[n] - TARGET))) < 0.05  # the loop did go somewhere


def listening_interface(ros_context, executor, sim) -> tuple[TopicInterface, list]:
    """(hw, rosout): a stand-in interface sending only what the test sends (its samples taken
    on a reliable subscription) and the /rosout messages it hears; hw and ``sim`` on
    ``executor``, returned once ``sim`` hears hw's joint_commands."""
    reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    hw = TopicInterface(ros_context, states_qos=reliable, send=False)
    rosout: list = []
    hw.create_subscription(Log, "/rosout", rosout.append, ROSOUT_QOS)
    for n in (sim, hw):
        executor.add_node(n)
    spin_until(executor, lambda: hw.pub.get_subscription_count() > 0, 10.0, "discovery of joint_commands")
    return hw, rosout


BAD = [  # (names, efforts, positions, velocities), what the warning says
    ((NAMES[1], NAMES[0]), (1.0, 1.0), (0.1, 0.2), (), "driven by torque"),
    ((NAMES[1], NAMES[0]), (1.0, 1.0), (), (0.0, 0.0), "driven by torque"),
    ((NAMES[0],), (1.0,), (), (), f"missing joint '{NAMES[1]}'"),
    ((NAMES[0], "wrist"), (1.0, 1.0), (), (), "unknown joint 'wrist'"),
    ((NAMES[0], NAMES[1], NAMES[0]), (1.0, 1.0, 1.0), (), (), f"joint '{NAMES[0]}' twice"),
    ((NAMES[1], NAMES[0]), (math.nan, 1.0), (), (), "finite"),
]


def test_bad_joint_commands_are_rejected_with_the_reason_and_the_last_valid_one_stays(ros_context, executor):
    sim = simulator(ros_context, real_time_factor=20.0, command_timeout=0.0)
    hw, rosout = listening_interface(ros_context, executor, sim)
    good = (0.7, -0.3)  # shoulder, elbow

    def applied_since(t0):
        return [row[2] for s, row in sorted(hw.samples.items()) if s > t0]

    hw.command(reversed(NAMES), reversed(good))
    spin_until(executor, lambda: good in applied_since(0), 20.0, "the good command applied")
    for names, efforts, positions, velocities, words in BAD:
        # The warning is throttled (1 s): send again until this one's reason shows.
        def seen(words=words):
            return any("rejected joint command" in m.msg and words in m.msg for m in rosout)

        deadline = time.monotonic() + 20.0
        while not seen():
            assert time.monotonic() < deadline, f"no warning saying {words!r}"
            hw.command(names, efforts, positions, velocities)
            for _ in range(20):
                executor.spin_once(timeout_sec=0.01)
        warning = next(m for m in rosout if words in m.msg)
        assert warning.name == "simulator" and warning.level == Log.WARN
    # None of them was taken: the good command is still applied ...
    t_bad = max(hw.samples)
    spin_until(executor, lambda: len(applied_since(t_bad)) >= 20, 20.0, "more samples")
    assert set(applied_since(0)[-20:]) == {good}
    # ... and a valid one is taken afterwards.
    hw.command(reversed(NAMES), (0.25, -0.5))
    spin_until(executor, lambda: (-0.5, 0.25) in applied_since(t_bad), 20.0, "the next valid command")
    assert all(math.isfinite(v) for row in hw.samples.values() for v in row[0])


def test_all_nan_joint_commands_are_no_command_the_hold_stays_and_nothing_is_logged(ros_context, executor):
    """What the topic interface sends before any controller claims its command interfaces
    (they start at NaN): every effort NaN, each cycle. Not a fault: no warning, the
    wait_for_command hold stays (the arm at its initial pose, no torque), and the first
    valid command releases it."""
    sim = simulator(ros_context, real_time_factor=20.0)
    hw, rosout = listening_interface(ros_context, executor, sim)
    spin_until(executor, lambda: len(hw.samples) > 0, 10.0, "a first sample")
    t0 = max(hw.samples)
    for _ in range(300):  # 3 s of a 100 Hz interface, faster: more than the 1-s warning throttle
        hw.command(reversed(NAMES), (math.nan, math.nan))
        executor.spin_once(timeout_sec=0.005)
    # A marker after them on the same path (rejected: it is logged), so every NaN was handled.
    hw.command(reversed(NAMES), (math.nan, 1.0))
    spin_until(executor, lambda: any("rejected joint command" in m.msg for m in rosout), 20.0,
               "the marker's warning")
    assert [m.msg for m in rosout if "joint command" in m.msg and "nan, nan" in m.msg] == []
    held = [row for s, row in sorted(hw.samples.items()) if s > t0]
    assert held and all(q == START and dq == (0.0, 0.0) and eff == (0.0, 0.0) for q, dq, eff in held)
    hw.command(reversed(NAMES), (0.25, -0.5))
    spin_until(executor, lambda: any(r[2] == (-0.5, 0.25) for r in hw.samples.values()), 20.0,
               "the first valid command applied")


# ------------------------------------------------------------------------ robot_description


def pinocchio_matches_the_dynamics(xml: str, params: ArmParams) -> None:
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromXML(xml)
    model.gravity.linear = np.array([0.0, -params.g, 0.0])
    data = model.createData()
    assert [model.names[i] for i in (1, 2)] == list(NAMES)
    rng = np.random.default_rng(11)
    for _ in range(30):
        q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3.0, 3.0, 2)
        config = np.concatenate([[np.cos(a), np.sin(a)] if model.joints[j].nq == 2 else [a]
                                 for j, a in zip((1, 2), q)])
        M = pin.crba(model, data, config)
        M = np.triu(M) + np.triu(M, 1).T
        G = pin.computeGeneralizedGravity(model, data, config)
        C = pin.nonLinearEffects(model, data, config, dq) - G
        np.testing.assert_allclose(M, mass_matrix(q, params), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(G, gravity(q, params), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(C, coriolis(q, dq, params), rtol=1e-12, atol=1e-12)


def test_robot_description_reaches_a_late_joiner_and_follows_a_change_of_lengths(ros_context, executor):
    sim = simulator(ros_context, real_time_factor=0.0, effort_limits=[5.0, 7.0])
    executor.add_node(sim)
    watcher = Node("watcher", context=ros_context)
    executor.add_node(watcher)
    seen: list = []
    watcher.create_subscription(JointState, "joint_states", seen.append, 10)
    spin_until(executor, lambda: len(seen) >= 5, 20.0, "the simulator running")
    # Joins late: the description was published at start-up, before this subscription.
    descriptions: list[str] = []
    watcher.create_subscription(String, "robot_description", lambda m: descriptions.append(m.data), LATE_QOS)
    spin_until(executor, lambda: descriptions, 20.0, "robot_description (transient local)")
    assert sim.arm_params == P
    pinocchio_matches_the_dynamics(descriptions[0], sim.arm_params)
    robot = ET.fromstring(descriptions[0].encode())
    assert [j.find("limit").get("effort") for j in robot.findall("joint") if j.get("type") != "fixed"] \
        == ["5.0", "7.0"]
    assert robot.find("ros2_control") is None  # (the block is for the ros2_control launch's own URDF)

    params = AsyncParameterClient(watcher, "simulator")
    assert params.wait_for_services(timeout_sec=10.0)

    def set_parameters(*ps):
        future = params.set_parameters(list(ps))
        spin_until(executor, future.done, 10.0, "set_parameters")
        assert all(r.successful for r in future.result().results)

    set_parameters(Parameter("damping", value=[0.1, 0.1]))  # not in the URDF: nothing new
    set_parameters(Parameter("lengths", value=[0.9, 0.35]))
    spin_until(executor, lambda: len(descriptions) >= 2, 20.0, "a new robot_description")
    new = ArmParams(P.m1, P.m2, 0.9, 0.35, P.g)
    assert sim.arm_params == new
    pinocchio_matches_the_dynamics(descriptions[1], new)
    assert len(descriptions) == 2  # (in order from one publisher: the damping change sent none)
