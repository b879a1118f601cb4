"""Property-based fuzzing (hypothesis) of everything that reaches the nodes from outside,
in-process on the test's own context, through the real topics and services:

* ``effort_commands`` to the simulator: any length (up to 10⁵ elements), NaN, ±inf,
  1e308, subnormals;
* ``joint_states`` to gravity_compensation: missing, duplicated and extra names,
  mismatched array lengths, non-finite values, 10⁵-element arrays;
* parameter sets through the real ``set_parameters`` / ``set_parameters_atomically``
  services of both nodes: any name, any type (also type bytes no ParameterType has), any
  value, several at once.

Properties: the node never dies (its executor callbacks never raise, the physics thread
lives), never publishes a non-finite number, a bad input is never applied, every refusal
has a reason, and a valid input afterwards works. Bounded: a few hundred inputs in all.
"""

from __future__ import annotations

import array
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

rclpy = pytest.importorskip("rclpy")

from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.msg import ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters, SetParametersAtomically  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout  # noqa: E402

from conftest import spin_until  # noqa: E402
from oracles import expected_effort  # noqa: E402
from twor_sim.model.dynamics import ArmParams  # noqa: E402  (a value holder; the physics is the oracles')
from twor_sim.ros.gravity_compensation_node import SPECS as CTL_SPECS  # noqa: E402
from twor_sim.ros.gravity_compensation_node import GravityCompensationNode  # noqa: E402
from twor_sim.ros.simulator_node import SPECS as SIM_SPECS  # noqa: E402
from twor_sim.ros.simulator_node import SimulatorNode  # noqa: E402

pytestmark = pytest.mark.ros

FUZZ = settings(deadline=None, database=None, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
WAIT = 20.0  # s: deadline for one answer on a loaded machine

SPECIAL = [math.nan, -math.nan, math.inf, -math.inf, 1e308, -1e308, 1.7976931348623157e308, 5e-324,
           -5e-324, 2.2250738585072014e-308, 0.0, -0.0, 1e300, -1e-300]
ANY_FLOAT = st.one_of(st.sampled_from(SPECIAL), st.floats(allow_nan=True, allow_infinity=True),
                      st.floats(-200.0, 200.0))


def finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


def float_array(n: int, x: float) -> array.array:
    return array.array("d", [x]) * n  # 10⁵ elements without 10⁵ draws


#: Command payloads: short lists of anything, long ones (up to 10⁵), and pairs (often valid).
COMMANDS = st.one_of(
    st.lists(ANY_FLOAT, max_size=6),
    st.builds(float_array, st.sampled_from([3, 1000, 100_000]), ANY_FLOAT),
    st.lists(ANY_FLOAT, min_size=2, max_size=2),
    st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=2),
)
LAYOUTS = st.lists(st.builds(MultiArrayDimension, label=st.text(st.characters(codec="utf-8"), max_size=5),
                             size=st.integers(0, 2**32 - 1), stride=st.integers(0, 2**32 - 1)), max_size=3)


def clamp(c, limit=100.0):
    return tuple(min(max(v, -limit), limit) for v in c)


def test_simulator_survives_any_effort_command(ros_context, executor):
    sim = SimulatorNode(context=ros_context, parameter_overrides=[
        Parameter("command_timeout", value=0.0),
        Parameter("publish_rate", value=200.0)])
    executor.add_node(sim)
    node = Node("command_fuzzer", context=ros_context)
    executor.add_node(node)
    samples: list[JointState] = []
    node.create_subscription(JointState, "joint_states", samples.append,
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    pub = node.create_publisher(Float64MultiArray, "effort_commands", 10)
    spin_until(executor, lambda: pub.get_subscription_count() > 0 and samples, WAIT, "discovery")
    state = {"valid": (0.0, 0.0), "k": 0}

    @settings(FUZZ, max_examples=80)
    @given(data=COMMANDS, layout=LAYOUTS)
    def check(data, layout):
        state["k"] += 1  # (also counts the examples run)
        previous = state["valid"]
        is_valid = len(data) == 2 and finite(data)
        pub.publish(Float64MultiArray(data=data, layout=MultiArrayLayout(dim=layout)))
        # A valid command after it, distinct from every earlier one: applied (so the node
        # lives and still takes commands), and nothing but these (clamped) was ever applied.
        marker = (0.5 + 1e-3 * state["k"], -0.25)
        n = len(samples)
        pub.publish(Float64MultiArray(data=marker))
        spin_until(executor, lambda: samples and tuple(samples[-1].effort) == marker, WAIT,
                   "the valid command after the bad one to be applied")
        allowed = {previous, marker} | ({clamp(data)} if is_valid else set())
        for m in samples[n:]:
            assert finite(m.position) and finite(m.velocity) and finite(m.effort)
            assert tuple(m.effort) in allowed, (tuple(m.effort), list(data)[:4])
        state["valid"] = marker
        assert not sim.failed
        del samples[:-1]

    check()
    assert not sim.failed and state["k"] >= 80


ARM = ArmParams(1.0, 1.0, 1.0, 1.0)
KP, KD, TARGET = (3.0, 2.0), (1.0, 0.5), (0.1, 0.2)
NAMES = st.sampled_from(["joint1", "joint2", "joint3", "", "Joint1", "joint1 ", "ü"])
STATE_VALUE = st.one_of(st.floats(-4.0, 4.0), st.sampled_from(SPECIAL), st.floats(allow_nan=True))
JOINT_STATES = st.one_of(
    # the configured joints in any order, maybe extra ones, maybe a few values off
    st.permutations(["joint1", "joint2", "joint3"]).flatmap(lambda names: st.tuples(
        st.just(names), st.lists(STATE_VALUE, min_size=3, max_size=3),
        st.one_of(st.just([]), st.lists(STATE_VALUE, min_size=3, max_size=3)),
        st.lists(STATE_VALUE, max_size=3))),
    # anything
    st.tuples(st.lists(NAMES, max_size=5), *[st.lists(STATE_VALUE, max_size=5)] * 3),
    # huge
    st.builds(lambda n, x: (["joint1", "joint2"] * (n // 2), float_array(n, x), float_array(n, x), []),
              st.sampled_from([100_000, 99_999]), STATE_VALUE),
)


def oracle_command(names, pos, vel):
    """What the controller must answer (by the contract: joints by name, each exactly once,
    one position per name, velocities one per name or none, finite; kd needs velocities),
    or None for no answer."""
    names = list(names)
    if len(pos) != len(names) or len(vel) not in (0, len(names)) or not vel:  # kd > 0 needs θ̇
        return None
    if names.count("joint1") != 1 or names.count("joint2") != 1:
        return None
    i, j = names.index("joint1"), names.index("joint2")
    q, dq = (pos[i], pos[j]), (vel[i], vel[j])
    if not (finite(q) and finite(dq)):
        return None
    tau = expected_effort(ARM, q, dq, kp=KP, kd=KD, target=TARGET)
    return tuple(tau) if finite(tau) else None


def test_controller_survives_any_joint_state(ros_context, executor):
    ctl = GravityCompensationNode(context=ros_context, parameter_overrides=[
        Parameter("kp", value=list(KP)), Parameter("kd", value=list(KD)),
        Parameter("target_positions", value=list(TARGET))])
    executor.add_node(ctl)
    node = Node("joint_state_fuzzer", context=ros_context)
    executor.add_node(node)
    commands: list[tuple] = []
    node.create_subscription(Float64MultiArray, "effort_commands", lambda m: commands.append(tuple(m.data)),
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    pub = node.create_publisher(JointState, "joint_states", 10)
    spin_until(executor, lambda: pub.get_subscription_count() > 0, WAIT, "discovery")
    ran = []

    @settings(FUZZ, max_examples=150)
    @given(js=JOINT_STATES)
    def check(js):
        ran.append(1)
        names, pos, vel, eff = js
        handled = ctl.commands_sent + ctl.rejected
        sent, rejected = ctl.commands_sent, ctl.rejected
        pub.publish(JointState(name=list(names), position=pos, velocity=vel, effort=eff))
        spin_until(executor, lambda: ctl.commands_sent + ctl.rejected == handled + 1, WAIT,
                   "the controller to handle the message")
        want = oracle_command(names, pos, vel)
        if want is None:
            assert ctl.rejected == rejected + 1 and ctl.last_rejection, "a refusal without a reason"
            return
        assert ctl.commands_sent == sent + 1, ctl.last_rejection
        spin_until(executor, lambda: len(commands) >= sent + 1, WAIT, "the command")
        got = commands[sent]
        assert finite(got)
        q = [pos[list(names).index(j)] for j in ("joint1", "joint2")]
        if max(abs(x) for x in q) < 1e3:  # past that, sin/cos of the rounded sum differ by design
            assert np.allclose(got, want, rtol=1e-12, atol=1e-9), (got, want)

    check()
    assert all(finite(c) for c in commands)
    # A valid message afterwards is answered with the law.
    n = ctl.commands_sent
    pub.publish(JointState(name=["joint2", "joint1"], position=[0.2, 0.1], velocity=[0.0, 0.0]))
    spin_until(executor, lambda: len(commands) > n, WAIT, "the answer to a valid JointState")
    want = expected_effort(ARM, (0.1, 0.2), (0.0, 0.0), kp=KP, kd=KD, target=TARGET)
    assert np.allclose(commands[-1], want) and ran and len(ran) == 150


# ------------------------------------------------------------------------ parameters
T = ParameterType
TEXT = st.text(st.characters(codec="utf-8"), max_size=12)
INT64 = st.integers(-2**63, 2**63 - 1)
FIELD = {  # ParameterValue field and a strategy for it, per type
    T.PARAMETER_BOOL: ("bool_value", st.booleans()),
    T.PARAMETER_INTEGER: ("integer_value", st.one_of(INT64, st.integers(-5, 2000))),
    T.PARAMETER_DOUBLE: ("double_value", ANY_FLOAT),
    T.PARAMETER_STRING: ("string_value",
                         st.one_of(TEXT, st.sampled_from(["rk4", "symplectic_euler", "euler"]))),
    T.PARAMETER_BYTE_ARRAY: ("byte_array_value", st.lists(st.binary(min_size=1, max_size=1), max_size=3)),
    T.PARAMETER_BOOL_ARRAY: ("bool_array_value", st.lists(st.booleans(), max_size=3)),
    T.PARAMETER_INTEGER_ARRAY: ("integer_array_value",
                                st.lists(st.one_of(INT64, st.integers(-3, 3)), max_size=3)),
    T.PARAMETER_DOUBLE_ARRAY: ("double_array_value", st.lists(ANY_FLOAT, max_size=3)),
    T.PARAMETER_STRING_ARRAY: ("string_array_value", st.lists(st.one_of(TEXT, NAMES), max_size=3)),
}


@st.composite
def parameter_values(draw):
    typ = draw(st.one_of(st.sampled_from(sorted(FIELD) + [T.PARAMETER_NOT_SET]), st.integers(10, 255)))
    value = ParameterValue(type=typ)
    if typ in FIELD:
        field, strategy = FIELD[typ]
        setattr(value, field, draw(strategy))
    if draw(st.booleans()):  # garbage in another field too
        field, strategy = FIELD[draw(st.sampled_from(sorted(FIELD)))]
        setattr(value, field, draw(strategy))
    return value


def parameter_sets(specs):
    names = st.sampled_from([s.name for s in specs] + ["no_such_parameter", "use_sim_time", "", "a.b"])
    return st.lists(st.builds(ParameterMsg, name=names, value=parameter_values()), min_size=1, max_size=4)


NODES = {
    "simulator": (SimulatorNode, SIM_SPECS),
    "gravity_compensation": (GravityCompensationNode, CTL_SPECS),
}


@pytest.mark.parametrize("name", list(NODES))
def test_any_parameter_set_is_applied_or_refused_with_a_reason(ros_context, executor, name):
    make, specs = NODES[name]
    target = make(context=ros_context)
    executor.add_node(target)
    node = Node("parameter_fuzzer", context=ros_context)
    executor.add_node(node)
    samples: list[JointState] = []
    commands: list[tuple] = []
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(JointState, "joint_states", samples.append, qos)
    node.create_subscription(Float64MultiArray, "effort_commands",
                             lambda m: commands.append(tuple(m.data)), qos)
    clients = {False: node.create_client(SetParameters, f"/{name}/set_parameters"),
               True: node.create_client(SetParametersAtomically, f"/{name}/set_parameters_atomically")}
    for client in clients.values():
        assert client.wait_for_service(timeout_sec=WAIT)

    def call(atomic: bool, params: list):
        srv = SetParametersAtomically if atomic else SetParameters
        future = clients[atomic].call_async(srv.Request(parameters=params))
        spin_until(executor, future.done, WAIT, "the parameter service's answer")
        response = future.result()
        return [response.result] if atomic else list(response.results)

    ran = []

    @settings(FUZZ, max_examples=80)
    @given(params=parameter_sets(specs), atomic=st.booleans())
    def check(params, atomic):
        ran.append(1)
        results = call(atomic, params)
        assert len(results) == (1 if atomic else len(params))
        for r in results:
            assert r.successful or r.reason.strip(), "a refusal without a reason"
        assert not getattr(target, "failed", False)

    check()
    assert len(ran) >= 80
    # It lives, and valid values afterwards are taken and work.
    defaults = [ParameterMsg(name=s.name, value=Parameter(
        s.name, s.param_type, s.default).get_parameter_value()) for s in specs
        if not s.read_only]
    assert all(r.successful for r in call(True, defaults)), call(True, defaults)
    if name == "simulator":
        n = len(samples)
        spin_until(executor, lambda: len(samples) > n + 2, WAIT, "joint_states after the fuzzing")
        assert all(finite(m.position) and finite(m.velocity) and finite(m.effort) for m in samples)
        assert not target.failed
    else:
        pub = node.create_publisher(JointState, "joint_states", 10)
        spin_until(executor, lambda: pub.get_subscription_count() > 0, WAIT, "discovery")
        pub.publish(JointState(name=["joint1", "joint2"], position=[0.1, 0.2], velocity=[0.0, 0.0]))
        spin_until(executor, lambda: commands, WAIT, "the controller's answer after the fuzzing")
        assert np.allclose(commands[-1], expected_effort(ARM, (0.1, 0.2)))


@pytest.mark.parametrize("atomic", [False, True], ids=["set_parameters", "set_parameters_atomically"])
def test_a_parameter_type_byte_no_parameter_type_has_is_refused_with_a_reason(ros_context, executor, atomic):
    """`{name: gravity, value: {type: 42}}` made rclpy's own callback raise (the executor,
    and the process, died of it): refused with a sentence; the other parameters of the same
    set_parameters request are set as usual."""
    sim = SimulatorNode(context=ros_context)
    executor.add_node(sim)
    node = Node("type_byte_tester", context=ros_context)
    executor.add_node(node)
    srv = SetParametersAtomically if atomic else SetParameters
    name = "set_parameters_atomically" if atomic else "set_parameters"
    client = node.create_client(srv, f"/simulator/{name}")
    assert client.wait_for_service(timeout_sec=WAIT)
    bad = ParameterMsg(name="gravity", value=ParameterValue(type=42, double_value=1.0))
    good = ParameterMsg(name="damping", value=Parameter("damping", value=[0.1, 0.2]).get_parameter_value())
    future = client.call_async(srv.Request(parameters=[bad, good]))
    spin_until(executor, future.done, WAIT, "the answer")
    results = [future.result().result] if atomic else future.result().results
    want = "parameter 'gravity' has an unknown type 42 (rcl_interfaces/msg/ParameterType defines 0 to 9)"
    assert results[0].successful is False and results[0].reason == want
    if atomic:
        assert list(sim.get_parameter("damping").value) == [0.0, 0.0]  # all or nothing
    else:
        assert results[1].successful and list(sim.get_parameter("damping").value) == [0.1, 0.2]
    assert sim.get_parameter("gravity").value == 9.81 and not sim.failed
