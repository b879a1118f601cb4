"""config/twor_sim.yaml agrees with the code: the release pose written once, every section
a node of the package, and every key of every section a parameter that the nodes it reaches
declare, of the declared type and accepted by the node (a typo there would be silently
ignored by ROS)."""

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from twor_sim.defaults import RELEASE_POSE

REPO = Path(__file__).resolve().parents[2]
CONFIG = yaml.safe_load((REPO / "config/twor_sim.yaml").read_text())


def test_the_yaml_releases_the_arm_from_the_release_pose():
    assert tuple(CONFIG["/**/simulator"]["ros__parameters"]["initial_positions"]) == RELEASE_POSE


def test_the_cli_releases_the_arm_from_the_release_pose_by_default():
    out = subprocess.run([sys.executable, "-m", "twor_sim", "--duration", "0"], cwd=REPO,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    t, q1, q2, dq1, dq2, _ = map(float, out.stdout.splitlines()[1].split())
    assert (t, q1, q2, dq1, dq2) == (0.0, *RELEASE_POSE, 0.0, 0.0)


#: Every node that reads the file (the launch file passes it to the first four, the demo of
#: ``make run`` to all), by the name its section is keyed with: ``/**/<node name>``.
NODES = {
    "simulator": "twor_sim.ros.simulator_node",
    "gravity_compensation": "twor_sim.ros.gravity_compensation_node",
    "computed_torque": "twor_sim.ros.computed_torque_node",
    "viewer": "twor_sim.ros.viewer_node",
}
#: Nodes that read the file for the shared robot model (``/**``) alone.
MODEL_ONLY = ["twor_sim.ros.monitor_node", "twor_sim.ros.demo_trajectory"]


def _specs(module):
    import importlib

    return {spec.name: spec for spec in importlib.import_module(module).SPECS}


def _of_its_type(spec, value) -> bool:
    """Whether the YAML value is of the parameter's declared type (ints for doubles, as the
    nodes accept them; an empty list for any list)."""
    from rclpy.parameter import Parameter

    T = Parameter.Type
    real = lambda v: isinstance(v, int | float) and not isinstance(v, bool)  # noqa: E731
    if isinstance(value, list) and not value and spec.param_type.name.endswith("_ARRAY"):
        return True
    return {
        T.BOOL: lambda v: isinstance(v, bool),
        T.INTEGER: lambda v: isinstance(v, int) and not isinstance(v, bool),
        T.DOUBLE: real,
        T.STRING: lambda v: isinstance(v, str),
        T.DOUBLE_ARRAY: lambda v: isinstance(v, list) and all(map(real, v)),
        T.STRING_ARRAY: lambda v: isinstance(v, list) and all(isinstance(x, str) for x in v),
    }[spec.param_type](value)


def test_every_section_is_a_node_of_the_package():
    """``/**`` and ``/**/<node>`` for a node listed in NODES: nothing else (a section for a
    node name that does not exist, or keyed without ``/**/``, would be silently ignored)."""
    assert set(CONFIG) <= {"/**"} | {f"/**/{name}" for name in NODES}, set(CONFIG)
    assert {"/**", "/**/simulator", "/**/gravity_compensation", "/**/computed_torque"} <= set(CONFIG)
    assert all(set(section) == {"ros__parameters"} for section in CONFIG.values())


@pytest.mark.parametrize("section", sorted(CONFIG))
def test_every_yaml_key_is_a_declared_parameter_of_its_type(section):
    """Each key of a section is declared by every node the section reaches (``/**``: every
    node that reads the file), with a value of the declared type."""
    pytest.importorskip("rclpy")
    import importlib

    keys = CONFIG[section]["ros__parameters"]
    modules = list(NODES.values()) if section == "/**" else [NODES[section.removeprefix("/**/")]]
    for module in modules:
        specs = _specs(module)
        assert set(keys) <= set(specs), (module, set(keys) - set(specs))
        wrong = {k: v for k, v in keys.items() if not _of_its_type(specs[k], v)}
        assert not wrong, (module, wrong)
    if section == "/**":  # the nodes that read only the model declare it too (ROBOT_SPECS)
        from twor_sim.ros.params.robot import ROBOT_SPECS

        assert set(keys) <= {spec.name for spec in ROBOT_SPECS}
        for module in MODEL_ONLY:
            assert "ROBOT_SPECS" in vars(importlib.import_module(module)), module


@pytest.mark.parametrize("name", sorted(NODES))
def test_each_node_builds_its_configuration_from_the_file(name):
    """The defaults, then ``/**``, then the node's section (as ROS applies them): the
    node's own validation (``build_config``, what it runs at start-up) accepts the result."""
    pytest.importorskip("rclpy")
    import importlib

    module = importlib.import_module(NODES[name])
    values = {spec.name: spec.default for spec in module.SPECS}
    values.update(CONFIG["/**"]["ros__parameters"])
    values.update(CONFIG.get(f"/**/{name}", {}).get("ros__parameters", {}))
    module.build_config(values)  # raises ValueError naming the parameter if the file is wrong
