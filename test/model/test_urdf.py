"""urdf/twor_arm.urdf is generated from the parameters (twor_sim.model.urdf) and describes the
same arm as twor_sim.model.dynamics: Pinocchio built from the XML gives the same M, C θ̇ and G
on random states (the XML's joints, frames and point masses all enter these), with or without
limits. The XML passes the checks urdfdom's check_urdf would make, and the ``<ros2_control>``
block names the joints, interfaces and topics the simulator uses."""

import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from twor_sim.model.dynamics import ArmParams, coriolis, gravity, mass_matrix
from twor_sim.model.urdf import JOINT_COMMANDS_TOPIC, JOINT_STATES_TOPIC, arm_urdf

REPO = Path(__file__).resolve().parents[2]
COMMITTED = REPO / "urdf/twor_arm.urdf"


def pinocchio_from_urdf(xml: str, g: float):
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromXML(xml)
    model.gravity.linear = np.array([0.0, -g, 0.0])  # URDF has no gravity: the arm's is along -y
    return pin, model, model.createData()


def test_the_committed_urdf_is_the_generators_output():
    out = subprocess.run([sys.executable, "-m", "twor_sim.urdf"], cwd=REPO, capture_output=True, text=True,
                         timeout=60, check=True)
    assert out.stdout == COMMITTED.read_text(), "regenerate: python -m twor_sim.urdf -o urdf/twor_arm.urdf"


@pytest.mark.parametrize("params, names", [
    (ArmParams(1.0, 1.0, 1.0, 1.0), None),  # the committed file
    (ArmParams(0.7, 2.5, 0.4, 1.3, g=3.7), ("shoulder", "elbow")),
    (ArmParams(3.0, 0.2, 1.6, 0.3, g=-9.81), ("a", "b")),
])
def test_pinocchio_built_from_the_urdf_matches_the_dynamics(params, names):
    xml = COMMITTED.read_text() if names is None else arm_urdf(params, names)
    pin, model, data = pinocchio_from_urdf(xml, params.g)
    # "continuous" joints are Pinocchio's unbounded revolute joints: configuration
    # (cos θ, sin θ), velocity θ̇.
    assert (model.nq, model.nv) == (4, 2)
    assert [model.names[i] for i in (1, 2)] == list(names or ("joint1", "joint2"))
    rng = np.random.default_rng(7)
    for _ in range(50):
        q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3.0, 3.0, 2)
        config = np.array([np.cos(q[0]), np.sin(q[0]), np.cos(q[1]), np.sin(q[1])])
        M = pin.crba(model, data, config)
        M = np.triu(M) + np.triu(M, 1).T  # CRBA fills the upper triangle
        G = pin.computeGeneralizedGravity(model, data, config)
        C = pin.nonLinearEffects(model, data, config, dq) - G
        np.testing.assert_allclose(M, mass_matrix(q, params), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(G, gravity(q, params), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(C, coriolis(q, dq, params), rtol=1e-12, atol=1e-12)


def test_the_urdf_names_the_joints_as_given():
    xml = arm_urdf(ArmParams(1.0, 1.0, 1.0, 1.0), ("shoulder", "elbow"))
    assert xml.count('type="continuous"') == 2
    for name in ("shoulder", "elbow"):
        assert f'<joint name="{name}" type="continuous">' in xml


# ------------------------------------------------------------- limits, check_urdf, ros2_control

INF = math.inf
LIMITED = dict(effort_limits=(5.0, 2.5), position_limits=(-1.0, 2.0, -0.5, 0.5))


def _config(q, model):
    """Pinocchio's configuration for θ: (cos θ, sin θ) for a continuous joint, θ for a revolute one."""
    out = []
    for j, angle in zip((1, 2), q):
        out += [np.cos(angle), np.sin(angle)] if model.joints[j].nq == 2 else [angle]
    return np.array(out)


@pytest.mark.parametrize("limits", [
    dict(effort_limits=(5.0, 2.5)),
    LIMITED,
    dict(effort_limits=(INF, 3.0), position_limits=(-1.0, 1.0, -INF, INF)),
])
def test_pinocchio_reads_the_limits_and_still_matches_the_dynamics(limits):
    params = ArmParams(0.7, 2.5, 0.4, 1.3, g=3.7)
    pin, model, data = pinocchio_from_urdf(arm_urdf(params, ("shoulder", "elbow"), **limits), params.g)
    lo1, hi1, lo2, hi2 = limits.get("position_limits", (-INF, INF, -INF, INF))
    bounded = [math.isfinite(lo1 + hi1), math.isfinite(lo2 + hi2)]
    assert [model.joints[j].nq for j in (1, 2)] == [1 if b else 2 for b in bounded]
    for j, (b, lo, hi) in enumerate(zip(bounded, (lo1, lo2), (hi1, hi2))):
        if b:  # revolute: its one configuration coordinate carries the limits
            idx = model.joints[j + 1].idx_q
            assert (model.lowerPositionLimit[idx], model.upperPositionLimit[idx]) == (lo, hi)
    e1, e2 = limits["effort_limits"]
    for k, e in enumerate((e1, e2)):
        assert model.effortLimit[k] == (e if math.isfinite(e) else sys.float_info.max)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3.0, 3.0, 2)
        config = _config(q, model)
        M = pin.crba(model, data, config)
        M = np.triu(M) + np.triu(M, 1).T
        G = pin.computeGeneralizedGravity(model, data, config)
        C = pin.nonLinearEffects(model, data, config, dq) - G
        np.testing.assert_allclose(M, mass_matrix(q, params), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(G, gravity(q, params), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(C, coriolis(q, dq, params), rtol=1e-12, atol=1e-12)


def check_urdf(xml: str) -> ET.Element:
    """What ``check_urdf`` (urdfdom) would refuse, checked here: one ``robot``, unique link
    and joint names, every joint's parent and child links exist, each link the child of at
    most one joint, one root, every link reached from it; a revolute joint has a ``<limit>``
    with finite lower < upper, every ``<limit>`` a finite effort > 0 and a finite velocity
    > 0 (both required by urdfdom's parser). Returns the root element."""
    robot = ET.fromstring(xml.encode())
    assert robot.tag == "robot" and robot.get("name")
    links = [link.get("name") for link in robot.findall("link")]
    joints = robot.findall("joint")
    assert len(set(links)) == len(links) and all(links)
    assert len({j.get("name") for j in joints}) == len(joints)
    children: dict[str, str] = {}
    for j in joints:
        parent, child = j.find("parent").get("link"), j.find("child").get("link")
        assert parent in links and child in links, j.get("name")
        assert child not in children, f"link {child} has two parents"
        children[child] = parent
        kind = j.get("type")
        assert kind in ("revolute", "continuous", "fixed", "prismatic", "floating", "planar")
        limit = j.find("limit")
        if kind == "revolute":
            assert limit is not None, f"revolute joint {j.get('name')} without <limit>"
            lo, hi = float(limit.get("lower")), float(limit.get("upper"))
            assert math.isfinite(lo) and math.isfinite(hi) and lo < hi
        if limit is not None:
            effort, velocity = float(limit.get("effort")), float(limit.get("velocity"))
            assert math.isfinite(effort) and effort > 0 and math.isfinite(velocity) and velocity > 0
        if kind != "fixed":
            axis = [float(v) for v in j.find("axis").get("xyz").split()]
            assert axis == [0.0, 0.0, 1.0]
    roots = [link for link in links if link not in children]
    assert roots == ["base_link"]
    for link in links:  # every link reaches the root (no cycle, nothing detached)
        seen = set()
        while link in children:
            assert link not in seen
            seen.add(link)
            link = children[link]
        assert link == "base_link"
    return robot


@pytest.mark.parametrize("limits", [{}, dict(effort_limits=(5.0, 2.5)), LIMITED,
                                    dict(effort_limits=(INF, INF), position_limits=(-1.0, 1.0, -2.0, 2.0))])
@pytest.mark.parametrize("ros2_control", [False, True])
def test_the_urdf_passes_check_urdf_style_checks(limits, ros2_control):
    check_urdf(arm_urdf(ArmParams(1.0, 1.0, 1.0, 1.0), ("shoulder", "elbow"), ros2_control=ros2_control,
                        **limits))


def test_the_committed_urdf_passes_check_urdf_style_checks_and_has_the_default_effort_limits():
    robot = check_urdf(COMMITTED.read_text())
    assert [j.find("limit").get("effort") for j in robot.findall("joint") if j.get("type") != "fixed"] \
        == ["100.0", "100.0"]
    assert robot.find("ros2_control") is None


def test_bad_limits_are_refused_naming_the_parameter():
    p = ArmParams(1.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="position_limits"):
        arm_urdf(p, ("a", "b"), position_limits=(1.0, -1.0, -INF, INF))
    with pytest.raises(ValueError, match="effort_limits"):
        arm_urdf(p, ("a", "b"), effort_limits=(0.0, 1.0))


def ros2_control_block(xml: str) -> dict:
    """The ``<ros2_control>`` block as data: name, type, plugin, hardware params, and per joint
    its command interfaces (name -> params) and state interface names."""
    (block,) = ET.fromstring(xml.encode()).findall("ros2_control")
    hw = block.find("hardware")
    joints = {}
    for j in block.findall("joint"):
        commands = {c.get("name"): {p.get("name"): float(p.text) for p in c.findall("param")}
                    for c in j.findall("command_interface")}
        joints[j.get("name")] = (commands, [s.get("name") for s in j.findall("state_interface")])
    return dict(name=block.get("name"), type=block.get("type"), plugin=hw.find("plugin").text.strip(),
                params={p.get("name"): p.text.strip() for p in hw.findall("param")}, joints=joints)


def test_the_ros2_control_block_is_for_the_topic_hardware_interface():
    xml = arm_urdf(ArmParams(1.0, 1.0, 1.0, 1.0), ("shoulder", "elbow"), effort_limits=(5.0, INF),
                   ros2_control=True)
    b = ros2_control_block(xml)
    assert (b["name"], b["type"]) == ("twor_arm", "system")
    assert b["plugin"] == "joint_state_topic_hardware_interface/JointStateTopicSystem"
    # The topics the ros2_control launch file remaps the simulator's joint_commands / joint_states to.
    assert b["params"] == {"joint_commands_topic": JOINT_COMMANDS_TOPIC,
                           "joint_states_topic": JOINT_STATES_TOPIC, "trigger_joint_command_threshold": "-1"}
    assert float(b["params"]["trigger_joint_command_threshold"]) < 0  # "always send" (its test is diff <= t)
    # The joints in joint_names order (the order of the interface's messages), effort only,
    # ±effort_limits where finite (an infinite limit: no min/max).
    assert list(b["joints"]) == ["shoulder", "elbow"]
    states = ["position", "velocity", "effort"]
    assert b["joints"]["shoulder"] == ({"effort": {"min": -5.0, "max": 5.0}}, states)
    assert b["joints"]["elbow"] == ({"effort": {}}, states)
    # The block's joints are the URDF's movable joints.
    joints = ET.fromstring(xml.encode()).findall("joint")
    movable = [j.get("name") for j in joints if j.get("type") != "fixed"]
    assert movable == list(b["joints"])


def test_the_command_line_prints_the_block_with_ros2_control():
    out = subprocess.run([sys.executable, "-m", "twor_sim.urdf", "--ros2-control", "--joint-names", "a", "b",
                          "--effort-limits", "3", "4", "--position-limits", "-1", "1", "-2", "2",
                          "--joint-commands-topic", "/x/cmd"],
                         cwd=REPO, capture_output=True, text=True, timeout=60, check=True)
    robot = check_urdf(out.stdout)
    b = ros2_control_block(out.stdout)
    assert b["params"]["joint_commands_topic"] == "/x/cmd"
    assert b["params"]["joint_states_topic"] == JOINT_STATES_TOPIC
    assert b["joints"]["b"][0] == {"effort": {"min": -4.0, "max": 4.0}}
    assert [j.get("type") for j in robot.findall("joint")] == ["revolute", "fixed", "revolute", "fixed"]
    bad = subprocess.run([sys.executable, "-m", "twor_sim.urdf", "--position-limits", "1", "-1", "0", "1"],
                         cwd=REPO, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "position_limits" in bad.stderr and "Traceback" not in bad.stderr
