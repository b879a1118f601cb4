"""The parameter machinery (twor_sim.ros.params.binding.ParameterBinding), tested once, against a
small test node of its own: types, ranges, fixed-after-start-up, integer literals for
doubles, empty and unset lists, several changes at once, descriptors, and that every
refusal is one sentence naming the parameter, at start-up and at run time.

The test node declares the robot model the real nodes share (ROBOT_SPECS) and one
parameter of each other kind; its ``build`` uses the same validation rules as the nodes'.
What belongs to each node (its specs, its configuration, its own refusal sentences, that
a refused node leaves nothing in the graph) is tested with that node.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402

from conftest import spin_until  # noqa: E402
from twor_sim.model.dynamics import ArmParams  # noqa: E402
from twor_sim.ros.params.binding import ConfigurationError, ParameterBinding  # noqa: E402
from twor_sim.ros.params.robot import ROBOT_SPECS, arm_params_from, joint_names_from  # noqa: E402
from twor_sim.ros.params.specs import ParamSpec, parameter_value  # noqa: E402
from twor_sim.validation import one_of, real_number, real_pair  # noqa: E402

pytestmark = pytest.mark.ros

T = Parameter.Type
INF, NAN = float("inf"), float("nan")
MODES = ("rk4", "symplectic_euler")

SPECS = ROBOT_SPECS + [
    ParamSpec("rate", 100.0, "samples per second", read_only=True, range=(1.0, 1e6)),
    ParamSpec("gain", 0.5, "a gain, >= 0", range=(0.0, 1e9)),
    ParamSpec("mode", "rk4", "one of " + " | ".join(MODES)),
    ParamSpec("offsets", [0.0, 0.0], "two offsets, >= 0"),
    ParamSpec("target", [], "two positions; empty: none", type=T.DOUBLE_ARRAY),
    ParamSpec("limit", 10.0, "<= rate"),
    ParamSpec("enabled", False, "fixed after start-up", read_only=True),
    ParamSpec("verbose", False, "changeable at run time"),
]


@dataclass(frozen=True)
class Config:
    params: ArmParams
    joint_names: tuple[str, str]
    rate: float
    gain: float
    mode: str
    offsets: tuple[float, float]
    target: tuple[float, float] | None
    limit: float
    enabled: bool
    verbose: bool


def build(values: dict) -> Config:
    """As the nodes build theirs: the core's rules (InvalidValue, phrased by the binding),
    and a cross-parameter rule refused by a plain ValueError carrying its own sentence."""
    limit = real_number("limit", values["limit"])
    if limit > values["rate"]:
        raise ValueError(f"parameter 'limit' must be <= rate ({values['rate']:g}) (got {limit:g})")
    return Config(
        params=arm_params_from(values),
        joint_names=joint_names_from(values),
        rate=values["rate"],
        gain=values["gain"],
        mode=one_of("mode", values["mode"], MODES),
        offsets=real_pair("offsets", values["offsets"], nonnegative=True),
        target=real_pair("target", values["target"]) if len(values["target"]) else None,
        limit=limit,
        enabled=values["enabled"],
        verbose=values["verbose"],
    )


DEFAULT = Config(ArmParams(1.0, 1.0, 1.0, 1.0, 9.81), ("joint1", "joint2"), 100.0, 0.5, "rk4", (0.0, 0.0),
                 None, 10.0, False, False)


class ProbeNode(Node):
    """The smallest node with a ParameterBinding: records each configuration applied."""

    def __init__(self, **kwargs) -> None:
        super().__init__("probe", **kwargs)
        self.applied: list[Config] = []
        try:
            self.binding = ParameterBinding(self, SPECS, build, apply=self.applied.append)
        except ConfigurationError:
            super().destroy_node()
            raise


def make(context, **values) -> ProbeNode:
    return ProbeNode(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])


def with_args(args: list[str]):
    """A context initialised with these ROS arguments (as a command line or launch file
    passes them); yields it, shut down after."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["--ros-args", *args])
    return ctx


def out_of_range(name: str, got: str) -> str:
    lo, hi = next(s.range for s in SPECS if s.name == name)
    return f"parameter '{name}' must be finite and between {lo:.15g} and {hi:.15g} (got {got})"


def fixed(name: str) -> str:
    return f"parameter '{name}' is fixed after start-up; restart the node with -p {name}:=<value>"


def assert_one_sentence(reason: str, expected: str) -> None:
    assert reason == expected
    assert "\n" not in reason and "Traceback" not in reason


# ----------------------------------------------------------------------- start-up


def test_start_up_builds_the_configuration_from_the_defaults(ros_context):
    node = make(ros_context)
    try:
        assert node.binding.config == DEFAULT
        assert node.applied == []  # apply() is for run-time changes
        assert node.binding.values() == {s.name: s.default for s in SPECS}
    finally:
        node.destroy_node()


STARTUP_REFUSALS = [
    # a list with no type (None: as `-p masses:=[]` or YAML `masses: []` arrive) is an empty list
    ("masses", None, "parameter 'masses' must have exactly 2 values (got 0: [])"),
    ("masses", [], "parameter 'masses' must have exactly 2 values (got 0: [])"),
    ("masses", ["a", "b"], "parameter 'masses' must be a list of doubles (got the string list ['a', 'b'])"),
    ("masses", 1.0, "parameter 'masses' must be a list of doubles (got the double 1)"),
    ("masses", [0.0, 1.0], "parameter 'masses' must be > 0 (got [0.0, 1.0])"),
    ("masses", [1.0], "parameter 'masses' must have exactly 2 values (got 1: [1.0])"),
    ("masses", [1.0, NAN], "parameter 'masses' must be finite (got [1.0, nan])"),
    ("lengths", [-1.0, 1.0], "parameter 'lengths' must be > 0 (got [-1.0, 1.0])"),
    ("gravity", None, "parameter 'gravity' must be a double (got an empty list)"),
    ("gravity", "strong", "parameter 'gravity' must be a double (got the string 'strong')"),
    ("gravity", True, "parameter 'gravity' must be a double (got the bool true)"),
    ("gravity", NAN, "parameter 'gravity' must be finite and between -1000 and 1000 (got nan)"),
    ("gravity", 5000.0, "parameter 'gravity' must be finite and between -1000 and 1000 (got 5000)"),
    ("gravity", -5000, "parameter 'gravity' must be finite and between -1000 and 1000 (got -5000)"),
    ("mode", None, "parameter 'mode' must be a string (got an empty list)"),
    ("mode", 4, "parameter 'mode' must be a string (got the integer 4)"),
    ("mode", "euler", "parameter 'mode' must be one of rk4, symplectic_euler (got 'euler')"),
    ("joint_names", None, "parameter 'joint_names' must be 2 distinct non-empty names (got [])"),
    ("joint_names", [1, 2],
     "parameter 'joint_names' must be a list of strings (got the integer list [1, 2])"),
    ("joint_names", ["a", "a"],
     "parameter 'joint_names' must be 2 distinct non-empty names (got ['a', 'a'])"),
    ("joint_names", ["a", ""], "parameter 'joint_names' must be 2 distinct non-empty names (got ['a', ''])"),
    ("rate", 0.0, out_of_range("rate", "0")),
    ("rate", INF, out_of_range("rate", "inf")),
    ("gain", -INF, out_of_range("gain", "-inf")),
    ("gain", -1, out_of_range("gain", "-1")),
    ("enabled", "yes", "parameter 'enabled' must be a bool (true or false) (got the string 'yes')"),
    ("enabled", 1, "parameter 'enabled' must be a bool (true or false) (got the integer 1)"),
    ("offsets", None, "parameter 'offsets' must have exactly 2 values (got 0: [])"),
    ("offsets", "high", "parameter 'offsets' must be a list of doubles (got the string 'high')"),
    ("offsets", [True, False],
     "parameter 'offsets' must be a list of doubles (got the bool list [true, false])"),
    ("offsets", [INF, 0.0], "parameter 'offsets' must be finite (got [inf, 0.0])"),
    ("offsets", [-0.1, 0.0], "parameter 'offsets' must be >= 0 (got [-0.1, 0.0])"),
    ("target", [0.5], "parameter 'target' must have exactly 2 values (got 1: [0.5])"),
    ("limit", 200.0, "parameter 'limit' must be <= rate (100) (got 200)"),  # build's own ValueError
]


@pytest.mark.parametrize("name, value, expected", STARTUP_REFUSALS)
def test_start_up_refusals_are_one_sentence_naming_the_parameter(ros_context, name, value, expected):
    with pytest.raises(ConfigurationError) as excinfo:
        make(ros_context, **{name: value})
    assert_one_sentence(str(excinfo.value), expected)
    assert isinstance(excinfo.value, ValueError)


@pytest.mark.parametrize("name, expected", [
    ("masses", "parameter 'masses' must have exactly 2 values (got 0: [])"),
    ("offsets", "parameter 'offsets' must have exactly 2 values (got 0: [])"),
    ("gravity", "parameter 'gravity' must be a double (got an empty list)"),
    ("mode", "parameter 'mode' must be a string (got an empty list)"),
    ("joint_names", "parameter 'joint_names' must be 2 distinct non-empty names (got [])"),
])
def test_empty_list_on_the_command_line_is_refused_with_a_sentence(name, expected):
    """`-p name:=[]` through rcl's own argument parsing (it arrives with no type)."""
    ctx = with_args(["-p", f"{name}:=[]"])
    try:
        with pytest.raises(ConfigurationError) as excinfo:
            ProbeNode(context=ctx)
        assert_one_sentence(str(excinfo.value), expected)
    finally:
        rclpy.shutdown(context=ctx)


@pytest.mark.parametrize("args", [["-p", "target:=[]"], ["-p", "masses:=[2.0, 3.0]", "-p", "target:=[]"]])
def test_an_empty_list_is_accepted_where_the_default_is_empty(args):
    ctx = with_args(args)
    try:
        node = ProbeNode(context=ctx)
        p = node.get_parameter("target")
        assert (p.type_, list(p.value)) == (T.DOUBLE_ARRAY, [])
        assert node.describe_parameter("target").type == T.DOUBLE_ARRAY.value
        assert node.binding.config.target is None
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_yaml_and_command_line_values_of_every_type(tmp_path):
    """A parameters file and -p overrides reach the node with their declared types (double,
    double[], string, string[], bool), integer literals as doubles, -p over the file."""
    yaml = tmp_path / "params.yaml"
    yaml.write_text(
        "/**:\n  ros__parameters:\n    masses: [1, 2]\n    gravity: 10\n    joint_names: [a, b]\n"
        "probe:\n  ros__parameters:\n    mode: symplectic_euler\n    rate: 2000\n"
        "    gain: 50.0\n    enabled: true\n    offsets: [0.5, 0.25]\n    target: []\n")
    ctx = with_args(["--params-file", str(yaml), "-p", "lengths:=[2, 1]", "-p", "gravity:=3",
                     "-p", "verbose:=true", "-p", "limit:=2", "-p", "joint_names:=[shoulder, elbow]"])
    try:
        node = ProbeNode(context=ctx)
        want = {"masses": (T.DOUBLE_ARRAY, [1.0, 2.0]), "lengths": (T.DOUBLE_ARRAY, [2.0, 1.0]),
                "gravity": (T.DOUBLE, 3.0), "joint_names": (T.STRING_ARRAY, ["shoulder", "elbow"]),
                "mode": (T.STRING, "symplectic_euler"), "rate": (T.DOUBLE, 2000.0), "gain": (T.DOUBLE, 50.0),
                "enabled": (T.BOOL, True), "verbose": (T.BOOL, True), "limit": (T.DOUBLE, 2.0),
                "offsets": (T.DOUBLE_ARRAY, [0.5, 0.25]), "target": (T.DOUBLE_ARRAY, [])}
        for name, (type_, value) in want.items():
            p = node.get_parameter(name)
            assert p.type_ == type_, name
            assert (list(p.value) if isinstance(value, list) else p.value) == value, name
            assert node.describe_parameter(name).type == type_.value, name
        assert node.binding.config == Config(ArmParams(1.0, 2.0, 2.0, 1.0, 3.0), ("shoulder", "elbow"),
                                             2000.0, 50.0, "symplectic_euler", (0.5, 0.25), None, 2.0, True,
                                             True)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_integer_literals_are_accepted_for_doubles_at_start_up(ros_context):
    node = make(ros_context, gravity=10, masses=[1, 2], rate=500, gain=20, limit=0, offsets=[0, 1])
    try:
        for name, value in [("gravity", 10.0), ("masses", [1.0, 2.0]), ("rate", 500.0), ("gain", 20.0),
                            ("limit", 0.0), ("offsets", [0.0, 1.0])]:
            p = node.get_parameter(name)
            assert p.type_ in (T.DOUBLE, T.DOUBLE_ARRAY), name
            assert list(np.atleast_1d(p.value)) == list(np.atleast_1d(value)), name
            assert all(isinstance(x, float) for x in np.atleast_1d(p.value)), name
        c = node.binding.config
        assert (c.params.m1, c.params.m2, c.params.g, c.rate, c.gain, c.limit, c.offsets) == \
            (1.0, 2.0, 10.0, 500.0, 20.0, 0.0, (0.0, 1.0))
    finally:
        node.destroy_node()


# ----------------------------------------------------------------------- run time


class Harness:
    """The probe node and a client node in one executor, talking through the parameter
    services as `ros2 param set` does."""

    def __init__(self, ros_context, executor, **values) -> None:
        self.executor = executor
        self.node = make(ros_context, **values)
        self.client_node = Node("param_tester", context=ros_context)
        executor.add_node(self.node)
        executor.add_node(self.client_node)
        self.client = AsyncParameterClient(self.client_node, "probe")
        assert self.client.wait_for_services(timeout_sec=10.0)

    def ask(self, call):
        future = call()
        spin_until(self.executor, future.done, what="a parameter service")
        return future.result()

    def set_params(self, *params):
        return self.ask(lambda: self.client.set_parameters(list(params))).results

    def snapshot(self, names):
        """Values, types and described types of ``names``, and the configuration."""
        node = self.node
        return ({n: (node.get_parameter(n).type_, np.atleast_1d(node.get_parameter(n).value).tolist(),
                     node.describe_parameter(n).type) for n in names}, node.binding.config, len(node.applied))


GRAVITY_RANGE = "parameter 'gravity' must be finite and between -1000 and 1000 "
RUN_TIME_REFUSALS = [
    (Parameter("masses", value=[0.0, 1.0]), "parameter 'masses' must be > 0 (got [0.0, 1.0])"),
    # an integer list is coerced to doubles, then refused by the rule
    (Parameter("masses", value=[0, 1]), "parameter 'masses' must be > 0 (got [0.0, 1.0])"),
    (Parameter("masses", value="abc"), "parameter 'masses' must be a list of doubles (got the string 'abc')"),
    # `ros2 param set masses "[]"` sends an empty bool[]: taken as an empty list of doubles
    (Parameter("masses", T.BOOL_ARRAY, []), "parameter 'masses' must have exactly 2 values (got 0: [])"),
    (Parameter("masses"), "parameter 'masses' cannot be unset or deleted"),  # NOT_SET: `ros2 param delete`
    (Parameter("lengths", value=[1.0, 2.0, 3.0]), "parameter 'lengths' must have exactly 2 values "
                                                  "(got 3: [1.0, 2.0, 3.0])"),
    (Parameter("gravity", value=INF), GRAVITY_RANGE + "(got inf)"),
    (Parameter("gravity", value=NAN), GRAVITY_RANGE + "(got nan)"),
    (Parameter("gravity", value=5000), GRAVITY_RANGE + "(got 5000)"),
    (Parameter("gravity", value="strong"), "parameter 'gravity' must be a double (got the string 'strong')"),
    (Parameter("gravity", value=[9.81]), "parameter 'gravity' must be a double (got the double list [9.81])"),
    (Parameter("gravity", value=[1, 2]),
     "parameter 'gravity' must be a double (got the integer list [1, 2])"),
    (Parameter("gravity"), "parameter 'gravity' cannot be unset or deleted"),
    (Parameter("mode", value="euler"), "parameter 'mode' must be one of rk4, symplectic_euler (got 'euler')"),
    (Parameter("mode", value=[]), "parameter 'mode' must be a string (got an empty list)"),
    (Parameter("offsets", value=[-1.0, 0.0]), "parameter 'offsets' must be >= 0 (got [-1.0, 0.0])"),
    (Parameter("offsets", value="high"),
     "parameter 'offsets' must be a list of doubles (got the string 'high')"),
    (Parameter("offsets"), "parameter 'offsets' cannot be unset or deleted"),
    (Parameter("target", value=["a", "b"]),
     "parameter 'target' must be a list of doubles (got the string list ['a', 'b'])"),
    (Parameter("target", value=[NAN, 0.0]), "parameter 'target' must be finite (got [nan, 0.0])"),
    (Parameter("target"), "parameter 'target' cannot be unset or deleted"),
    (Parameter("gain", value=NAN), out_of_range("gain", "nan")),
    (Parameter("gain", value=-1), out_of_range("gain", "-1")),
    (Parameter("gain", value=-0.1), out_of_range("gain", "-0.1")),
    (Parameter("limit", value=500.0), "parameter 'limit' must be <= rate (100) (got 500)"),
    (Parameter("joint_names", value=["j", "j"]),
     "parameter 'joint_names' must be 2 distinct non-empty names (got ['j', 'j'])"),
    (Parameter("joint_names", value=[1, 2]),
     "parameter 'joint_names' must be a list of strings (got the integer list [1, 2])"),
    # fixed after start-up, whatever the value
    (Parameter("rate", value=500.0), fixed("rate")),
    (Parameter("rate", value="fast"), fixed("rate")),
    (Parameter("rate"), "parameter 'rate' cannot be unset or deleted"),
    (Parameter("enabled", value=True), fixed("enabled")),
]


@pytest.mark.parametrize("param, expected", RUN_TIME_REFUSALS)
def test_run_time_refusals_are_one_sentence_and_change_nothing(ros_context, executor, param, expected):
    h = Harness(ros_context, executor, target=[0.1, 0.2])
    names = ("masses", "gravity", "target", param.name)
    before = h.snapshot(names)
    (result,) = h.set_params(param)  # through the parameter service, as `ros2 param set` does
    assert not result.successful
    assert_one_sentence(result.reason, expected)
    assert h.snapshot(names) == before  # values, types, `ros2 param describe` types, config; not applied
    # Also when set in-process, alone and atomically with a valid change.
    (result,) = h.node.set_parameters([param])
    assert not result.successful
    assert_one_sentence(result.reason, expected)
    result = h.node.set_parameters_atomically([Parameter("gravity", value=1.5), param])
    assert not result.successful
    assert_one_sentence(result.reason, expected)
    assert h.snapshot(names) == before


def test_several_changes_at_once(ros_context, executor):
    """One call, several parameters: atomically all or nothing; otherwise each on its own."""
    h = Harness(ros_context, executor)
    result = h.node.set_parameters_atomically([Parameter("gravity", value=2.0), Parameter("gain", value=3.0),
                                               Parameter("masses", value=[2.0, 3.0])])
    assert result.successful, result.reason
    c = h.node.binding.config
    assert (c.params.g, c.gain, c.params.m1, c.params.m2) == (2.0, 3.0, 2.0, 3.0)
    assert h.node.applied == [c]  # applied once, as a whole
    results = h.set_params(Parameter("gravity", value=4.0), Parameter("gain", value=-1.0),
                           Parameter("verbose", value=True))
    assert [r.successful for r in results] == [True, False, True]
    assert results[1].reason == out_of_range("gain", "-1")
    c = h.node.binding.config
    assert (c.params.g, c.gain, c.verbose) == (4.0, 3.0, True)
    assert h.node.applied[-1] == c


def test_fixed_parameters_say_how_to_change_them_and_accept_their_own_value(ros_context, executor):
    h = Harness(ros_context, executor)
    (result,) = h.set_params(Parameter("rate", value=2000.0))
    assert not result.successful
    assert result.reason == "parameter 'rate' is fixed after start-up; restart the node with -p rate:=<value>"
    assert h.node.get_parameter("rate").value == 100.0
    # Setting a fixed parameter to the value it has is a no-op, not an error (so
    # `ros2 param load` of the start-up file works); 100 is the integer literal.
    results = h.set_params(Parameter("rate", value=100), Parameter("enabled", value=False))
    assert all(r.successful for r in results), [r.reason for r in results]
    assert h.node.get_parameter("rate").type_ == T.DOUBLE
    assert h.node.binding.config == DEFAULT


def test_run_time_changes_of_every_type_are_accepted_and_applied(ros_context, executor):
    """double, double[], string, string[] and bool (a fixed one, to the value it has)
    through the parameter service; each keeps its type, and is applied."""
    h = Harness(ros_context, executor)
    results = h.set_params(Parameter("gravity", value=2.5), Parameter("masses", value=[2.0, 3.0]),
                           Parameter("mode", value="symplectic_euler"),
                           Parameter("joint_names", value=["a", "b"]),
                           Parameter("verbose", value=True), Parameter("enabled", value=False),
                           Parameter("target", T.BOOL_ARRAY, []))  # `ros2 param set target "[]"`
    assert all(r.successful for r in results), [r.reason for r in results]
    for name, type_ in [("gravity", T.DOUBLE), ("masses", T.DOUBLE_ARRAY), ("mode", T.STRING),
                        ("joint_names", T.STRING_ARRAY), ("verbose", T.BOOL), ("enabled", T.BOOL),
                        ("target", T.DOUBLE_ARRAY)]:
        assert h.node.get_parameter(name).type_ == type_, name
        assert h.node.describe_parameter(name).type == type_.value, name
    c = h.node.binding.config
    assert (c.params.g, c.params.m1, c.params.m2, c.mode, c.joint_names, c.verbose, c.target) == \
        (2.5, 2.0, 3.0, "symplectic_euler", ("a", "b"), True, None)
    assert h.node.applied and h.node.applied[-1] == c


def test_integer_literals_are_accepted_at_run_time(ros_context, executor):
    h = Harness(ros_context, executor)
    results = h.set_params(Parameter("gravity", value=3), Parameter("masses", value=[2, 3]),
                           Parameter("gain", value=1))
    assert all(r.successful for r in results), [r.reason for r in results]
    assert h.node.get_parameter("gravity").type_ == T.DOUBLE
    assert h.node.get_parameter("gravity").value == 3.0
    assert list(h.node.get_parameter("masses").value) == [2.0, 3.0]
    c = h.node.binding.config
    assert (c.params.g, c.params.m1, c.params.m2, c.gain) == (3.0, 2.0, 3.0, 1.0)


def test_other_parameters_of_the_node_are_left_alone(ros_context, executor):
    h = Harness(ros_context, executor)
    (result,) = h.set_params(Parameter("use_sim_time", value=True))
    assert result.successful
    assert h.node.applied == [] and h.node.binding.config == DEFAULT


def test_descriptors_for_ros2_param_describe(ros_context, executor):
    """What `ros2 param describe` and `ros2 param get` show, through the node's services."""
    h = Harness(ros_context, executor)
    names = ["gravity", "rate", "masses", "mode", "joint_names", "enabled", "gain"]
    h.set_params(Parameter("gravity", value="strong"))  # refused: must not change the type shown
    d = dict(zip(names, h.ask(lambda: h.client.describe_parameters(names)).descriptors))
    types = h.ask(lambda: h.client.get_parameter_types(names)).types
    assert [T(t) for t in types] == [T.DOUBLE, T.DOUBLE, T.DOUBLE_ARRAY, T.STRING, T.STRING_ARRAY,
                                     T.BOOL, T.DOUBLE]
    assert [T(d[n].type) for n in names] == [T(t) for t in types]
    g = d["gravity"]
    assert g.description.startswith("gravity (m/s^2)")
    assert [(r.from_value, r.to_value) for r in g.floating_point_range] == [(-1000.0, 1000.0)]
    assert g.additional_constraints == \
        "must be a double (integers accepted), finite and between -1000 and 1000"
    assert [(r.from_value, r.to_value) for r in d["rate"].floating_point_range] == [(1.0, 1e6)]
    assert d["rate"].additional_constraints == ("must be a double (integers accepted), finite and between 1 "
                                                "and 1000000; fixed after start-up")
    assert d["enabled"].additional_constraints == "must be a bool (true or false); fixed after start-up"
    assert d["masses"].additional_constraints == "must be a list of doubles (integers accepted)"
    assert d["joint_names"].additional_constraints == "must be a list of strings"
    assert d["mode"].additional_constraints == "must be a string"
    assert not d["mode"].floating_point_range and not d["masses"].floating_point_range
    assert all(d[n].dynamic_typing and not d[n].read_only for n in names)  # every check is the binding's
    values = h.ask(lambda: h.client.get_parameters(names)).values
    assert values[0].double_value == 9.81 and list(values[2].double_array_value) == [1.0, 1.0]


# --------------------------------------------------------------- defaults, written once


@dataclass(frozen=True)
class _Defaults:
    rate: float = 250.0
    pair: tuple[float, float] = (0.5, -0.5)
    names: tuple[str, str] = ("a", "b")
    target: tuple[float, float] | None = None
    flag: bool = True


def test_a_spec_takes_its_default_from_a_core_dataclass_field():
    assert ParamSpec.from_field(_Defaults, "rate", "r", range=(1.0, 1e6)) == \
        ParamSpec("rate", 250.0, "r", range=(1.0, 1e6))
    assert ParamSpec.from_field(_Defaults, "pair", "p").default == [0.5, -0.5]
    assert ParamSpec.from_field(_Defaults, "names", "n").param_type == T.STRING_ARRAY
    spec = ParamSpec.from_field(_Defaults, "target", "t", type=T.DOUBLE_ARRAY)
    assert (spec.default, spec.param_type) == ([], T.DOUBLE_ARRAY)
    assert ParamSpec.from_field(_Defaults, "flag", "f", read_only=True).default is True
    with pytest.raises(ValueError, match="no field 'other'"):
        ParamSpec.from_field(_Defaults, "other", "o")
    with pytest.raises(TypeError, match="not an instance"):  # one way: the default written in the class
        ParamSpec.from_field(_Defaults(flag=False), "flag", "f")
    assert parameter_value(math.pi) == math.pi and parameter_value(("x", "y")) == ["x", "y"]


def test_the_robot_model_defaults_are_the_simulators_arm():
    from twor_sim.sim.simulation import SimConfig

    arm = SimConfig().params
    defaults = {s.name: s.default for s in ROBOT_SPECS}
    assert defaults == {"masses": [arm.m1, arm.m2], "lengths": [arm.l1, arm.l2], "gravity": arm.g,
                        "joint_names": ["joint1", "joint2"]}
