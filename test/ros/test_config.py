"""config/twor_sim.yaml agrees with the code: the release pose written once, and every
key a parameter that its node declares (a typo there would be silently ignored by ROS)."""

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


@pytest.mark.parametrize("section, module", [
    ("simulator", "twor_sim.ros.simulator_node"),
    ("gravity_compensation", "twor_sim.ros.gravity_compensation_node"),
])
def test_every_yaml_key_is_a_declared_parameter(section, module):
    pytest.importorskip("rclpy")
    import importlib

    declared = {spec.name for spec in importlib.import_module(module).SPECS}
    # Node sections are keyed /**/<node name>: they apply in any namespace (launch arms:=N).
    keys = set(CONFIG[f"/**/{section}"]["ros__parameters"]) | set(CONFIG["/**"]["ros__parameters"])
    assert keys <= declared, keys - declared
