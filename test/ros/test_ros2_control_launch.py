"""launch/twor_sim_ros2_control.launch.py: the simulator remapped to the topics of the URDF's
<ros2_control> block, and the ros2_control pieces around it.

As in test_launch.py, ROS ``launch`` / ``launch_ros`` are not on PyPI, so the file is loaded
with stand-ins that record what it builds (test/ros/launch_stand_ins.py), and its
OpaqueFunction is run on the arguments' values. What the real tools do with it (the
controller manager, the spawners, the topic hardware interface and the simulator talking on
the block's topics) is test/real_ros/test_real_ros2_control.py's; kept here what those runs do
not cover: other configs' URDFs, rviz:=true (no RViz in the overlay), every refusal.
"""

import xml.etree.ElementTree as ET

import pytest

from conftest import REPO
from launch_stand_ins import declared_and_read, describe

LAUNCH_FILE = REPO / "launch/twor_sim_ros2_control.launch.py"
CONFIG = str(REPO / "config/twor_sim.yaml")
CONTROLLERS = str(REPO / "config/ros2_controllers.yaml")


@pytest.fixture
def described(monkeypatch):
    """(declared arguments by name, ``nodes(**values)``), as in test_launch.py."""
    return describe(monkeypatch, LAUNCH_FILE, str(REPO))


def _block(urdf: str) -> dict:
    (b,) = ET.fromstring(urdf.encode()).findall("ros2_control")
    return {p.get("name"): p.text.strip() for p in b.find("hardware").findall("param")}, \
        [j.get("name") for j in b.findall("joint")]


def test_every_argument_is_declared_with_a_description(described):
    declared, _ = described
    assert set(declared) == {"config", "controllers", "controller", "ros2_control", "rviz", "thread_priority"}
    assert declared["thread_priority"]["default_value"] == "0"  # an ordinary thread, root or not
    assert declared["config"]["default_value"] == CONFIG
    assert declared["controllers"]["default_value"] == CONTROLLERS  # installed by setup.py's config glob
    for name, kw in declared.items():
        assert len(kw["description"]) > 20, name
        if "choices" in kw:
            assert kw["default_value"] in kw["choices"], name


def test_the_docs_table_reads_what_the_file_declares(monkeypatch):
    """docs/' argument table is rendered from twor_sim/launch_args.py (tools/launch_tables.py):
    the same names, defaults, descriptions and choices, in order, as the file declares when run
    (none of its own beside them)."""
    run, read = declared_and_read(monkeypatch, LAUNCH_FILE)
    assert read == run


def test_defaults_start_the_simulator_remapped_to_the_blocks_topics_and_ros2_control(described):
    _, nodes = described
    got = nodes()
    assert [(n["package"], n["executable"]) for n in got] == [
        ("twor_sim", "simulator_node"), ("robot_state_publisher", "robot_state_publisher"),
        ("controller_manager", "ros2_control_node"), ("controller_manager", "spawner"),
        ("controller_manager", "spawner"), ("controller_manager", "spawner")]
    # Only the active controller's spawner waits for an event (the arm's state reached the
    # controller manager: test/real_ros/test_real_ros2_control.py runs it for real).
    assert ["on_event" in n for n in got] == [False] * 5 + [True]
    sim, rsp, cm, *spawners = got
    assert sim["name"] == "simulator" and sim["parameters"] == [CONFIG]
    remaps = dict(sim["remappings"])
    urdf = rsp["parameters"][0]["robot_description"]
    params, joints = _block(urdf)
    # What the topic hardware interface sends and reads is what the simulator takes and publishes.
    assert remaps["joint_commands"] == params["joint_commands_topic"]
    assert remaps["joint_states"] == params["joint_states_topic"]
    # /joint_states (the broadcaster's) and /robot_description (robot_state_publisher's) stay free.
    assert "/joint_states" not in remaps.values() and remaps["robot_description"] != "/robot_description"
    assert joints == ["joint1", "joint2"]  # the file's joint_names
    assert cm["parameters"] == [CONTROLLERS, {"thread_priority": 0}]
    assert "remappings" not in cm  # it subscribes to robot_description (relative): /robot_description
    assert [s["arguments"] for s in spawners] == [
        ["joint_state_broadcaster", "--controller-manager", "/controller_manager"],
        ["effort_controller", "--controller-manager", "/controller_manager", "--inactive"],
        ["joint_trajectory_controller", "--controller-manager", "/controller_manager"]]
    assert nodes(thread_priority="50")[2]["parameters"] == [CONTROLLERS, {"thread_priority": 50}]


def test_the_urdf_is_the_configured_arm(described, tmp_path):
    """The URDF is made from the same file's values as the simulator's (robot under /**,
    the simulator's own section after it)."""
    _, nodes = described
    mine = tmp_path / "arm.yaml"
    mine.write_text("/**:\n  ros__parameters:\n    lengths: [0.7, 0.4]\n    joint_names: [shoulder, elbow]\n"
                    "/**/simulator:\n  ros__parameters:\n    effort_limits: [12.0, 6.0]\n")
    got = nodes(config=str(mine))
    assert got[0]["parameters"] == [str(mine)]
    urdf = got[1]["parameters"][0]["robot_description"]
    from twor_sim.model.dynamics import ArmParams
    from twor_sim.model.urdf import arm_urdf

    assert urdf == arm_urdf(ArmParams(1.0, 1.0, 0.7, 0.4), ("shoulder", "elbow"), effort_limits=(12.0, 6.0),
                            ros2_control=True)
    assert _block(urdf)[1] == ["shoulder", "elbow"]
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    lengths: [0.7, -0.4]\n")
    with pytest.raises(ValueError, match="'config' must configure a valid simulator.*lengths"):
        nodes(config=str(bad))


def test_ros2_control_false_starts_only_the_simulator_and_rviz_true_adds_rviz(described):
    _, nodes = described
    alone = nodes(ros2_control="false")
    assert [n["executable"] for n in alone] == ["simulator_node"]
    assert dict(alone[0]["remappings"])["joint_commands"] == "/twor_sim/joint_commands"
    assert [n["executable"] for n in nodes(rviz="true")][-1] == "rviz2"


def test_controller_argument_picks_the_active_controller(described):
    _, nodes = described
    spawners = [n["arguments"] for n in nodes(controller="effort_controller") if n["executable"] == "spawner"]
    assert spawners[2][0] == "effort_controller" and "--inactive" not in spawners[2]
    assert spawners[1][0] == "joint_trajectory_controller" and spawners[1][-1] == "--inactive"


@pytest.mark.parametrize("name, value, words", [
    ("controller", "pid", "must be one of"), ("ros2_control", "yes", "must be true or false"),
    ("rviz", "1", "must be true or false"), ("controllers", "/no/such.yaml", "must name an existing"),
    ("config", "/no/such.yaml", "must name an existing"),
    ("thread_priority", "100", "must be an integer from 0 to 99"),
    ("thread_priority", "-1", "must be an integer from 0 to 99"),
    ("thread_priority", "fifo", "must be an integer from 0 to 99"),
])
def test_bad_arguments_are_refused_naming_them(described, name, value, words):
    _, nodes = described
    with pytest.raises(ValueError, match=f"launch argument '{name}' {words}"):
        nodes(**{name: value})
