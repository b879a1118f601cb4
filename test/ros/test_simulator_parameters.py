"""The ``simulator`` node's own parameters: its specs (the table of docs/interface.md), its
configuration, its rules' sentences at start-up and at run time, and run-time changes
taking effect. Parameter machinery common to all nodes (types, ranges, fixed
parameters, integer literals, descriptors) is tested once in test_ros_params.py.

It runs the simulator in-process with the shared harness of simulator_harness.py (its
own rclpy context, a test node beside it, one executor; synchronisation with deadlines).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from conftest import wait_until  # noqa: E402
from oracles import closed_form_accel, rk4_reference  # noqa: E402
from simulator_harness import (  # noqa: E402
    ARM,
    ARM_ARGS,
    FAST,
    QUICK,
    TOL,
    X0,
    Harness,
    deviation,
    switched,
)
from twor_sim.ros.params.binding import ConfigurationError  # noqa: E402
from twor_sim.ros.simulator_node import SPECS as SIM_SPECS  # noqa: E402
from twor_sim.ros.simulator_node import SimulatorNode  # noqa: E402

pytestmark = pytest.mark.ros

# ------------------------------------------------------------------------- parameters
# The machinery common to every node (types, ranges, fixed parameters, integer literals,
# empty and unset lists, descriptors, atomic changes) is tested once, in
# test_ros_params.py; here what is the simulator's own.

RANGES = {s.name: s.range for s in SIM_SPECS}
FIXED = "is fixed after start-up; restart the node with -p {0}:=<value>"


def out_of_range(name, got):
    """The refusal of a value outside a parameter's declared range (bounds from SPECS)."""
    lo, hi = RANGES[name]
    return f"parameter '{name}' must be finite and between {lo:.15g} and {hi:.15g} (got {got})"


def test_specs_are_the_interface_table():
    """Names, defaults, ranges and fixed parameters as docs/interface.md lists them."""
    specs = {s.name: s for s in SIM_SPECS}
    assert {n: specs[n].default for n in specs} == {
        "masses": [1.0, 1.0], "lengths": [1.0, 1.0], "gravity": 9.81, "joint_names": ["joint1", "joint2"],
        "physics_rate": 1000.0, "publish_rate": 100.0, "integrator": "rk4", "initial_positions": [0.0, 0.0],
        "initial_velocities": [0.0, 0.0], "damping": [0.0, 0.0], "effort_limits": [100.0, 100.0],
        "command_timeout": 0.5, "wait_for_command": False, "real_time_factor": 1.0, "publish_clock": False,
        "lockstep": False, "lockstep_timeout": 1.0,
        "coulomb_friction": [0.0, 0.0], "friction_velocity": 0.01,
        "position_limits": [-math.inf, math.inf, -math.inf, math.inf], "limit_stiffness": 10000.0,
        "limit_damping": 50.0, "position_noise": [0.0, 0.0], "velocity_noise": [0.0, 0.0],
        "encoder_resolution": [0.0, 0.0], "noise_seed": 0, "command_delay": 0}
    assert {n for n, spec in specs.items() if spec.read_only} == \
        {"physics_rate", "wait_for_command", "publish_clock", "lockstep"}
    assert {n: spec.range for n, spec in specs.items() if spec.range} == {
        "gravity": (-1000.0, 1000.0), "physics_rate": (1.0, 1e6), "publish_rate": (1.0, 1e6),
        "command_timeout": (0.0, 1e9), "real_time_factor": (0.0, 1e6), "lockstep_timeout": (0.0, 1e9),
        "friction_velocity": (1e-9, 1e9), "limit_stiffness": (1e-9, 1e12), "limit_damping": (0.0, 1e12)}
    from twor_sim.model.integrators import INTEGRATORS

    assert specs["integrator"].description.endswith(" | ".join(INTEGRATORS))


def test_build_config_maps_every_parameter_to_the_configuration():
    """The node's configuration building (no ROS): each parameter to its field."""
    from twor_sim.ros.simulator_node import build_config

    values = {"masses": [1.5, 2.5], "lengths": [0.7, 0.3], "gravity": 3.5, "joint_names": ["a", "b"],
              "physics_rate": 2000.0, "publish_rate": 50.0, "integrator": "symplectic_euler",
              "initial_positions": [0.25, -0.5], "initial_velocities": [1.0, -2.0], "damping": [0.1, 0.2],
              "effort_limits": [5.0, float("inf")], "command_timeout": 2.0, "wait_for_command": True,
              "real_time_factor": 4.0, "publish_clock": True, "lockstep": True, "lockstep_timeout": 0.5,
              "coulomb_friction": [0.3, 0.4], "friction_velocity": 0.5,
              "position_limits": [-3.0, 3.0, -2.0, 2.0],
              "limit_stiffness": 100.0, "limit_damping": 1.0, "position_noise": [1e-3, 2e-3],
              "velocity_noise": [3e-3, 4e-3], "encoder_resolution": [1e-4, 2e-4], "noise_seed": 9,
              "command_delay": 2}
    cfg = build_config(values)
    s, t, p = cfg.sim, cfg.timing, cfg.sim.params
    assert (p.m1, p.m2, p.l1, p.l2, p.g) == (1.5, 2.5, 0.7, 0.3, 3.5)
    assert (s.physics_rate, s.integrator, s.initial_positions, s.initial_velocities, s.damping,
            s.effort_limits, s.command_timeout, s.wait_for_command) == \
        (2000.0, "symplectic_euler", (0.25, -0.5), (1.0, -2.0), (0.1, 0.2), (5.0, float("inf")), 2.0, True)
    assert (t.physics_rate, t.publish_rate, t.real_time_factor, t.lockstep, t.lockstep_timeout) == \
        (2000.0, 50.0, 4.0, True, 0.5)
    assert (cfg.joint_names, cfg.publish_clock) == (("a", "b"), True)
    assert (s.coulomb_friction, s.friction_velocity, s.position_limits, s.limit_stiffness, s.limit_damping,
            s.position_noise, s.velocity_noise, s.encoder_resolution, s.noise_seed, s.command_delay) == \
        ((0.3, 0.4), 0.5, (-3.0, 3.0, -2.0, 2.0), 100.0, 1.0, (1e-3, 2e-3), (3e-3, 4e-3), (1e-4, 2e-4), 9, 2)


def graph_has_node(h_node, name):
    return name in h_node.get_node_names()


# The simulator's own rules, each refused with a sentence naming the parameter.
STARTUP_REFUSALS = [
    ("masses", [0.0, 1.0], "parameter 'masses' must be > 0 (got [0.0, 1.0])"),
    ("masses", [1.0], "parameter 'masses' must have exactly 2 values (got 1: [1.0])"),
    ("masses", [1.0, float("nan")], "parameter 'masses' must be finite (got [1.0, nan])"),
    ("lengths", [-1.0, 1.0], "parameter 'lengths' must be > 0 (got [-1.0, 1.0])"),
    ("physics_rate", 0.0, out_of_range("physics_rate", "0")),
    ("physics_rate", float("inf"), out_of_range("physics_rate", "inf")),
    ("publish_rate", 2000.0, "parameter 'publish_rate' must be >= 1 and <= physics_rate (1000) (got 2000)"),
    ("publish_rate", 0.0, out_of_range("publish_rate", "0")),
    ("integrator", "euler", "parameter 'integrator' must be one of rk4, symplectic_euler (got 'euler')"),
    ("initial_positions", [float("inf"), 0.0],
     "parameter 'initial_positions' must be finite (got [inf, 0.0])"),
    ("initial_positions", None, "parameter 'initial_positions' must have exactly 2 values (got 0: [])"),
    ("initial_positions", [True, False],
     "parameter 'initial_positions' must be a list of doubles (got the bool list [true, false])"),
    ("initial_velocities", [0.0], "parameter 'initial_velocities' must have exactly 2 values (got 1: [0.0])"),
    ("damping", [-0.1, 0.0], "parameter 'damping' must be >= 0 (got [-0.1, 0.0])"),
    ("effort_limits", [0.0, 1.0], "parameter 'effort_limits' must be > 0 (got [0.0, 1.0])"),
    ("command_timeout", -1, out_of_range("command_timeout", "-1")),
    ("real_time_factor", -1.0, out_of_range("real_time_factor", "-1")),
    ("real_time_factor", float("-inf"), out_of_range("real_time_factor", "-inf")),
    ("joint_names", ["a", "a"],
     "parameter 'joint_names' must be 2 distinct non-empty names (got ['a', 'a'])"),
    ("joint_names", ["a", ""], "parameter 'joint_names' must be 2 distinct non-empty names (got ['a', ''])"),
    ("wait_for_command", "yes",
     "parameter 'wait_for_command' must be a bool (true or false) (got the string 'yes')"),
    ("publish_clock", 1, "parameter 'publish_clock' must be a bool (true or false) (got the integer 1)"),
]


def assert_sentence(reason, expected):
    assert reason == expected
    assert "\n" not in reason and "Traceback" not in reason


@pytest.mark.parametrize("name, value, expected", STARTUP_REFUSALS)
def test_invalid_parameters_are_refused_at_startup(ros_context, name, value, expected):
    watcher = Node("watcher", context=ros_context)
    try:
        with pytest.raises(ConfigurationError) as excinfo:
            SimulatorNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])
        assert_sentence(str(excinfo.value), expected)
        # The refused node does not linger half-started in the ROS graph (with its
        # parameter services): a valid node built after it is seen, it is not.
        ok = SimulatorNode(node_name="valid_sim", context=ros_context, autostart=False)
        try:
            wait_until(lambda: graph_has_node(watcher, "valid_sim"), 5.0, "the valid node in the graph")
            assert not graph_has_node(watcher, "simulator"), watcher.get_node_names()
        finally:
            ok.destroy_node()
    finally:
        watcher.destroy_node()


def test_the_shipped_configuration_starts_the_node_and_loads_again_at_run_time():
    """config/twor_sim.yaml: every value reaches the node with its type; loading it again at
    run time (`ros2 param load`, fixed parameters included, at the values they have) is
    accepted."""
    import yaml

    from conftest import REPO

    path = REPO / "config/twor_sim.yaml"
    doc = yaml.safe_load(path.read_text())
    values = {**doc["/**"]["ros__parameters"], **doc["/**/simulator"]["ros__parameters"]}
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["--ros-args", "--params-file", str(path)])
    try:
        sim = SimulatorNode(context=ctx, autostart=False)
        for name, value in values.items():
            got = sim.get_parameter(name).value
            assert (list(got) if isinstance(value, list) else got) == value, name
        results = sim.set_parameters([Parameter(name, value=value) for name, value in values.items()])
        assert all(r.successful for r in results), [r.reason for r in results]
        sim.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_integer_literals_are_accepted_for_doubles_at_startup(ros_context, executor):
    h = Harness(ros_context, executor, autostart=False, real_time_factor=20, command_timeout=0,
                gravity=10, masses=[1, 2], lengths=[1, 1], physics_rate=500, publish_rate=50,
                initial_positions=[0, 1], damping=[0, 0])
    for name, value in [("gravity", 10.0), ("masses", [1.0, 2.0]), ("physics_rate", 500.0),
                        ("real_time_factor", 20.0), ("command_timeout", 0.0),
                        ("initial_positions", [0.0, 1.0])]:
        p = h.sim.get_parameter(name)
        assert p.type_ in (Parameter.Type.DOUBLE, Parameter.Type.DOUBLE_ARRAY), name
        assert list(np.atleast_1d(p.value)) == list(np.atleast_1d(value)), name
    # ... and the node runs with them: 1 s at 500 Hz, g = 10 (so its model is m = (1, 2), L = (1, 1)).
    ref = rk4_reference(closed_form_accel(1.0, 2.0, 1.0, 1.0, 10.0), (0.0, 1.0, 0.0, 0.0), 1.0 / 500, 500)
    h.sim.start()
    h.until_step(500)
    assert deviation([s for s in h.samples if s.step <= 500], ref) < TOL


@pytest.mark.parametrize("param, expected", [
    (Parameter("masses", value=[0.0, 1.0]), "parameter 'masses' must be > 0 (got [0.0, 1.0])"),
    (Parameter("lengths", value=[1.0, 2.0, 3.0]),
     "parameter 'lengths' must have exactly 2 values (got 3: [1.0, 2.0, 3.0])"),
    (Parameter("publish_rate", value=5000.0),
     "parameter 'publish_rate' must be >= 1 and <= physics_rate (1000) (got 5000)"),
    (Parameter("publish_rate", value=0.0), out_of_range("publish_rate", "0")),
    (Parameter("integrator", value="euler"),
     "parameter 'integrator' must be one of rk4, symplectic_euler (got 'euler')"),
    (Parameter("damping", value=[-1.0, 0.0]), "parameter 'damping' must be >= 0 (got [-1.0, 0.0])"),
    (Parameter("effort_limits", value=[1.0, -1.0]),
     "parameter 'effort_limits' must be > 0 (got [1.0, -1.0])"),
    (Parameter("command_timeout", value=float("nan")), out_of_range("command_timeout", "nan")),
    (Parameter("command_timeout", value=-1), out_of_range("command_timeout", "-1")),
    (Parameter("real_time_factor", value=-2.0), out_of_range("real_time_factor", "-2")),
    (Parameter("joint_names", value=["j", "j"]),
     "parameter 'joint_names' must be 2 distinct non-empty names (got ['j', 'j'])"),
    (Parameter("initial_positions", value=[float("nan"), 0.0]),
     "parameter 'initial_positions' must be finite (got [nan, 0.0])"),
    # fixed after start-up
    (Parameter("physics_rate", value=500.0), "parameter 'physics_rate' " + FIXED.format("physics_rate")),
    (Parameter("wait_for_command", value=True),
     "parameter 'wait_for_command' " + FIXED.format("wait_for_command")),
    (Parameter("publish_clock", value=True), "parameter 'publish_clock' " + FIXED.format("publish_clock")),
])
def test_invalid_parameters_are_refused_at_run_time(ros_context, param, expected):
    sim = SimulatorNode(context=ros_context, autostart=False)
    try:
        before = {n: sim.get_parameter(n).value for n in ("masses", param.name)}
        (result,) = sim.set_parameters([param])
        assert not result.successful
        assert_sentence(result.reason, expected)
        result = sim.set_parameters_atomically([Parameter("gravity", value=1.5), param])
        assert not result.successful
        assert_sentence(result.reason, expected)
        for n, value in before.items():
            assert np.array_equal(np.atleast_1d(sim.get_parameter(n).value), np.atleast_1d(value)), n
        assert sim.get_parameter("gravity").value == 9.81
    finally:
        sim.destroy_node()


def test_descriptors_say_what_is_fixed_and_the_ranges(ros_context):
    sim = SimulatorNode(context=ros_context, autostart=False)
    try:
        lo, hi = RANGES["physics_rate"]
        d = sim.describe_parameter("physics_rate")
        assert [(r.from_value, r.to_value) for r in d.floating_point_range] == [(lo, hi)]
        assert d.additional_constraints.endswith("; fixed after start-up")
        assert sim.describe_parameter("publish_clock").additional_constraints == \
            "must be a bool (true or false); fixed after start-up"
        assert sim.describe_parameter("integrator").additional_constraints == "must be a string"
    finally:
        sim.destroy_node()


def test_run_time_changes_of_gravity_damping_and_limits_take_effect(ros_context, executor):
    tau = (1.0, -1.0)
    h = Harness(ros_context, executor, autostart=False, real_time_factor=QUICK, command_timeout=0.0,
                initial_positions=list(X0[:2]), initial_velocities=list(X0[2:]), **ARM)
    b = h.send_and_wait(tau, start=True)
    h.until_step(b + 400)
    change = h.pause(True)
    results = h.set_params(Parameter("gravity", value=3), Parameter("damping", value=[0.4, 0.2]),
                           Parameter("effort_limits", value=[0.5, 0.25]))
    assert all(r.successful for r in results), [r.reason for r in results]
    assert h.steps() == change
    h.pause(False)
    n = change + 800
    h.until_step(n)
    phase1 = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1e-3, change, torque=switched(b, tau))
    phase2 = rk4_reference(closed_form_accel(1.0, 2.0, 0.8, 0.6, 3.0), phase1[-1], 1e-3, n - change,
                           torque=(0.5, -0.25), damping=(0.4, 0.2))
    ref = np.vstack([phase1, phase2[1:]])
    unchanged = rk4_reference(closed_form_accel(*ARM_ARGS), X0, 1e-3, n, torque=switched(b, tau))
    assert np.max(np.abs(ref[-1] - unchanged[-1])) > 0.05  # the change matters
    samples = [s for s in h.samples if s.step <= n]
    assert deviation(samples, ref) < TOL
    for s in samples:
        assert s.effort == ((0.0, 0.0) if s.step <= b else tau if s.step <= change else (0.5, -0.25)), s.step


@pytest.mark.parametrize("rtf", [FAST, QUICK])
def test_run_time_change_of_publish_rate(ros_context, executor, rtf):
    h = Harness(ros_context, executor, real_time_factor=rtf, publish_rate=30.0)
    h.until_step(100)
    change = h.pause(True)
    (result,) = h.set_params(Parameter("publish_rate", value=20.0))
    assert result.successful, result.reason
    h.pause(False)
    h.until_step(change + 1000)
    after = h.after(change)
    assert after and all(s.step % 50 == 0 for s in after)  # the new 20 Hz grid
    assert any(s.step % 50 != 0 for s in h.samples if s.step <= change)  # (not the old 30 Hz one)


def test_run_time_change_from_fast_to_real_time(ros_context, executor):
    h = Harness(ros_context, executor, real_time_factor=FAST)
    h.until_step(2000)
    (result,) = h.set_params(Parameter("real_time_factor", value=1.0))
    assert result.successful, result.reason
    # (Measured on the simulator's step count: the test's queue still holds fast-mode
    # samples for a while.)
    wall0, steps0 = time.monotonic(), h.steps()
    h.spin_for(0.6)
    ratio = (h.steps() - steps0) / 1000.0 / (time.monotonic() - wall0)
    assert 0.7 < ratio < 1.3, ratio



def test_run_time_initial_state_and_joint_names_apply_at_reset(ros_context, executor):
    h = Harness(ros_context, executor, real_time_factor=FAST, wait_for_command=True)
    h.until_step(100)
    results = h.set_params(Parameter("initial_positions", value=[1, -1]),
                           Parameter("joint_names", value=["a", "b"]))
    assert all(r.successful for r in results), [r.reason for r in results]
    step = h.steps()
    h.until_step(step + 100)
    assert all(s.x[:2] == (0.0, 0.0) for s in h.samples)  # the new initial state waits for a reset
    assert h.samples[-1].names == ("a", "b")  # the names change at once
    reset_step = h.reset_and_wait(lambda s: s.x == (1.0, -1.0, 0.0, 0.0), exact=False)
    h.until_step(reset_step + 100)
    assert all(s.x == (1.0, -1.0, 0.0, 0.0) for s in h.after(reset_step))
