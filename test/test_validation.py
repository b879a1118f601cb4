"""twor_sim.validation (no ROS): each rule once, its sentences, and that every user calls it.

The sentences are compared whole: they are what a user reads (log lines, refused
parameter changes), and the ROS tests compare the same ones through the nodes.
"""

from __future__ import annotations

import pickle
import subprocess
import sys

import numpy as np
import pytest

from twor_sim.control.gravity_compensation import GravityCompensationConfig, validate_feedforward
from twor_sim.control.joints import Rejected
from twor_sim.model.dynamics import ArmParams
from twor_sim.sim.simulation import CommandRejected, SimConfig, Simulator
from twor_sim.validation import (
    InvalidValue,
    is_real,
    is_sequence,
    joint_name_pair,
    one_of,
    parameter_message,
    real_number,
    real_pair,
    torque_pair,
)

NAN, INF = float("nan"), float("inf")


# ------------------------------------------------------------------------ the error


def test_invalid_value_keeps_field_and_problem_apart():
    e = InvalidValue("damping", "must be >= 0 (got [-1.0, 0.0])")
    assert isinstance(e, ValueError)
    assert (e.field, e.problem) == ("damping", "must be >= 0 (got [-1.0, 0.0])")
    assert str(e) == "damping must be >= 0 (got [-1.0, 0.0])"
    assert e.as_parameter() == "parameter 'damping' must be >= 0 (got [-1.0, 0.0])"
    assert e.as_parameter() == parameter_message(e.field, e.problem)


def test_invalid_value_reads_as_a_parameter():
    e = InvalidValue("kp", "must be >= 0 (got [-1.0, 0.0])")
    assert e.as_parameter() == "parameter 'kp' must be >= 0 (got [-1.0, 0.0])"
    assert str(e) == "kp must be >= 0 (got [-1.0, 0.0])"


class _OtherError(InvalidValue):
    pass


@pytest.mark.parametrize("cls", [InvalidValue, _OtherError])
def test_errors_survive_pickling(cls):
    e = pickle.loads(pickle.dumps(cls("a", "must be b")))
    assert type(e) is cls and (e.field, e.problem, str(e)) == ("a", "must be b", str(cls("a", "must be b")))


# ------------------------------------------------------------------------ predicates


@pytest.mark.parametrize("x", [0, 1.5, -INF, NAN, np.float32(1.0), np.int64(3), np.float64(2.0)])
def test_real_numbers(x):
    assert is_real(x)


@pytest.mark.parametrize("x", [True, False, np.bool_(True), "1.0", None, [1.0], 1j])
def test_not_real_numbers(x):
    assert not is_real(x)


def test_sequences():
    import array

    for x in ([], (1, 2), np.zeros(2), array.array("d", [1.0])):
        assert is_sequence(x)
    for x in ("12", b"12", {0: 1, 1: 2}, None, 3.0, iter([1, 2])):
        assert not is_sequence(x)


# ------------------------------------------------------------------- a pair of reals


@pytest.mark.parametrize("values, kwargs, expected", [
    ([1, 2], {}, (1.0, 2.0)),
    (np.array([0.5, -0.5]), {}, (0.5, -0.5)),
    ((0.0, 0.0), dict(nonnegative=True), (0.0, 0.0)),
    ([INF, 1.0], dict(positive=True, allow_inf=True), (INF, 1.0)),
    ([np.float32(0.25), np.int64(2)], {}, (0.25, 2.0)),
])
def test_real_pair_accepts_and_normalises(values, kwargs, expected):
    got = real_pair("x", values, **kwargs)
    assert got == expected and type(got) is tuple and all(type(v) is float for v in got)


@pytest.mark.parametrize("values, kwargs, problem", [
    (None, {}, "must be a list of two numbers (got None)"),
    ("12", {}, "must be a list of two numbers (got '12')"),
    (["a", "b"], {}, "must be a list of two numbers (got ['a', 'b'])"),
    ([True, False], {}, "must be a list of two numbers (got [True, False])"),
    ([], {}, "must have exactly 2 values (got 0: [])"),
    ([1.0], {}, "must have exactly 2 values (got 1: [1.0])"),
    ([1, 2, 3], {}, "must have exactly 2 values (got 3: [1.0, 2.0, 3.0])"),
    ([NAN, 0.0], {}, "must be finite (got [nan, 0.0])"),
    ([0.0, INF], {}, "must be finite (got [0.0, inf])"),
    ([NAN, 1.0], dict(allow_inf=True), "must be finite (got [nan, 1.0])"),
    ([1.0, 0.0], dict(positive=True), "must be > 0 (got [1.0, 0.0])"),
    ([-0.1, 0.0], dict(nonnegative=True), "must be >= 0 (got [-0.1, 0.0])"),
    ([-1.0, NAN], dict(nonnegative=True), "must be >= 0 (got [-1.0, nan])"),  # in order, each in full
])
def test_real_pair_refuses_with_a_problem(values, kwargs, problem):
    with pytest.raises(InvalidValue) as e:
        real_pair("x", values, **kwargs)
    assert type(e.value) is InvalidValue and (e.value.field, e.value.problem) == ("x", problem)


def test_real_pair_raises_the_error_asked_for():
    with pytest.raises(_OtherError, match=r"^kp must be >= 0 \(got \[-1.0, 0.0\]\)$"):
        real_pair("kp", [-1.0, 0.0], nonnegative=True, error=_OtherError)


# ------------------------------------------------------------------- a scalar real


@pytest.mark.parametrize("value, kwargs, expected", [
    (0, {}, 0.0), (-3.5, {}, -3.5), (0.0, dict(minimum=0.0), 0.0),
    (1e-9, dict(minimum=0.0, strict=True), 1e-9),
    (np.float64(2.0), dict(minimum=1.0), 2.0),
])
def test_real_number_accepts(value, kwargs, expected):
    got = real_number("x", value, **kwargs)
    assert got == expected and type(got) is float


@pytest.mark.parametrize("value, kwargs, problem", [
    ("fast", {}, "must be a number (got 'fast')"),
    (None, dict(minimum=0.0), "must be a number (got None)"),
    (True, {}, "must be a number (got True)"),
    (NAN, {}, "must be finite (got nan)"),
    (-INF, {}, "must be finite (got -inf)"),
    (INF, dict(minimum=0.0), "must be finite and >= 0 (got inf)"),
    (-0.1, dict(minimum=0.0), "must be finite and >= 0 (got -0.1)"),
    (0.0, dict(minimum=0.0, strict=True), "must be finite and > 0 (got 0.0)"),
    (-1, dict(minimum=0.0, hint="0 disables it"), "must be finite and >= 0 (got -1); 0 disables it"),
])
def test_real_number_refuses_with_a_problem(value, kwargs, problem):
    with pytest.raises(InvalidValue) as e:
        real_number("x", value, **kwargs)
    assert (e.value.field, e.value.problem) == ("x", problem)


# ------------------------------------------------------------------- a torque vector


@pytest.mark.parametrize("values, message", [
    (None, "must be a list of 2 torques (got None)"),
    ("12", "must be a list of 2 torques (got '12')"),
    ([], "must have 2 torques [tau1, tau2], got 0"),
    ([1.0, 2.0, 3.0], "must have 2 torques [tau1, tau2], got 3"),
    (["a", 1.0], "torques must be numbers (got ['a', 1.0])"),
    ([True, False], "torques must be numbers (got [True, False])"),
    ([NAN, 0.0], "torques must be finite (got [nan, 0.0])"),
    ([0.0, -INF], "torques must be finite (got [0.0, -inf])"),
])
def test_one_torque_rule_for_commands_and_feedforward(values, message):
    """The simulator's commands and the controller's feed-forward: the same rule and
    sentence, each naming itself and raising its own exception."""
    for what, error, call in [("command", CommandRejected, Simulator().set_command),
                              ("feed-forward", Rejected, validate_feedforward),
                              ("torque", ValueError,
                               lambda values: torque_pair(values, what="torque", error=ValueError))]:
        with pytest.raises(error) as e:
            call(values)
        assert type(e.value) is error and str(e.value) == f"{what} {message}"


def test_torque_pair_accepts_numbers_of_any_real_type():
    assert torque_pair([np.float32(1.5), np.int64(-2)], what="x", error=ValueError) == (1.5, -2.0)
    assert validate_feedforward(np.array([0.5, 0.25])) == (0.5, 0.25)


# --------------------------------------------------------------------- joint names


@pytest.mark.parametrize("names", [["a", "a"], ["a", ""], ["a"], ["a", "b", "c"], [1, 2], [], "ab", None])
def test_joint_names_must_be_two_distinct_non_empty_strings(names):
    with pytest.raises(InvalidValue) as e:
        joint_name_pair("joint_names", names)
    assert e.value.field == "joint_names"
    assert e.value.problem.startswith("must be 2 distinct non-empty names (got ")


def test_joint_names_sentence():
    with pytest.raises(InvalidValue) as e:
        joint_name_pair("joint_names", ("j", "j"))
    assert e.value.as_parameter() == \
        "parameter 'joint_names' must be 2 distinct non-empty names (got ['j', 'j'])"
    assert joint_name_pair("joint_names", ("a", "b")) == ("a", "b")


@pytest.mark.parametrize("value", ["euler", "RK4", "", ["rk4"], None, 4])
def test_one_of_names_the_field_and_lists_the_choices(value):
    with pytest.raises(InvalidValue) as e:
        one_of("integrator", value, ("rk4", "symplectic_euler"))
    assert (e.value.field, e.value.problem) == ("integrator",
                                                f"must be one of rk4, symplectic_euler (got {value!r})")
    assert one_of("integrator", "symplectic_euler", ("rk4", "symplectic_euler")) == "symplectic_euler"


def test_make_stepper_refuses_through_the_same_rules():
    from twor_sim.model.integrators import make_stepper

    arm = ArmParams(1.0, 1.0, 1.0, 1.0)
    for kwargs, field, problem in [
        (dict(name="euler"), "integrator", "must be one of rk4, symplectic_euler (got 'euler')"),
        (dict(dt=0.0), "dt", "must be finite and > 0 (got 0.0)"),
        (dict(dt=NAN), "dt", "must be finite and > 0 (got nan)"),
        (dict(damping=(0.1, -1.0)), "damping", "must be >= 0 (got [0.1, -1.0])"),
        (dict(damping=(0.1,)), "damping", "must have exactly 2 values (got 1: [0.1])"),
    ]:
        args = {"name": "rk4", "params": arm, "dt": 1e-3, **kwargs}
        with pytest.raises(InvalidValue) as e:
            make_stepper(**args)
        assert (e.value.field, e.value.problem) == (field, problem)


# ----------------------------------------------------------------- the users' words


def test_simconfig_errors_name_the_field_in_both_phrasings():
    with pytest.raises(InvalidValue) as e:
        SimConfig(damping=(-1.0, 0.0))
    assert str(e.value) == "damping must be >= 0 (got [-1.0, 0.0])"
    assert e.value.as_parameter() == "parameter 'damping' must be >= 0 (got [-1.0, 0.0])"
    with pytest.raises(InvalidValue) as e:
        SimConfig(integrator="bogus")
    assert e.value.field == "integrator" and e.value.problem.startswith("must be one of ")
    for field, value, problem in [("physics_rate", 0.0, "must be finite and > 0 (got 0.0)"),
                                  ("command_timeout", -0.5, "must be finite and >= 0 (got -0.5)"),
                                  ("wait_for_command", "no", "must be true or false (got 'no')")]:
        with pytest.raises(InvalidValue) as e:
            SimConfig(**{field: value})
        assert (e.value.field, e.value.problem) == (field, problem)


def test_control_config_errors_read_as_parameters():
    p = ArmParams(1.0, 1.0, 1.0, 1.0)
    with pytest.raises(InvalidValue) as e:
        GravityCompensationConfig(p, feedforward_timeout=-1.0)
    assert e.value.as_parameter() == ("parameter 'feedforward_timeout' must be finite and >= 0 (got -1.0); "
                                      "0 disables the timeout")
    with pytest.raises(InvalidValue) as e:
        GravityCompensationConfig(p, target_positions=[0.1])
    assert e.value.as_parameter().startswith("parameter 'target_positions' must have exactly 2 values")
    with pytest.raises(InvalidValue, match=r"^params must be an ArmParams$"):
        GravityCompensationConfig((1.0, 1.0, 1.0, 1.0))
    assert GravityCompensationConfig(p, target_positions=np.array([])).target_positions is None


def test_validation_needs_no_ros():
    code = ("import sys, twor_sim.validation, twor_sim.sim.simulation, "
            "twor_sim.control.gravity_compensation, twor_sim.control.computed_torque; "
            "print(any(m == 'rclpy' or m.startswith('rclpy.') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"

