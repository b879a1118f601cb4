"""The misspelled-override warning (twor_sim.ros.params.overrides): which overrides a node is told
about (command line, sections keyed to it; not ``/**``), and the nearest declared name."""

from __future__ import annotations

import pytest

from twor_sim.ros.params.overrides import override_sources

ARGS_FILE = """
/**:
  ros__parameters:
    history: 10.0
    masses: [1.0, 1.0]
/**/simulator:
  ros__parameters:
    limit_stifness: 1.0
    nested:
      deep: 1
/**/gravity_compensation:
  ros__parameters:
    kp_typo: [1.0, 1.0]
"""


@pytest.fixture
def params_file(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(ARGS_FILE)
    return str(path)


def test_sources_are_the_command_line_and_sections_keyed_to_the_node(params_file):
    args = ["prog", "--ros-args", "-p", "coulomb_frictoin:=[0.5,0.5]", "-p", "viewer:port:=1",
            "-p", "simulator:noise_sed:=3", "--params-file", params_file, "--", "-p", "outside:=1"]
    loud, shared = override_sources(args, "/arm0/simulator")
    assert loud == {"coulomb_frictoin", "noise_sed", "limit_stifness", "nested.deep"}
    assert shared == {"history", "masses"}
    loud, _ = override_sources(args, "/gravity_compensation")
    assert loud == {"coulomb_frictoin", "kp_typo"}


def test_section_keys_match_as_rcl_does(params_file, tmp_path):
    from twor_sim.ros.params.overrides import _key_matches

    assert _key_matches("/**/simulator", "/simulator") and _key_matches("/**/simulator", "/a/b/simulator")
    assert _key_matches("simulator", "/simulator") and not _key_matches("simulator", "/arm0/simulator")
    assert _key_matches("/arm*/simulator", "/arm3/simulator")
    assert not _key_matches("/*/simulator", "/simulator")
    assert not _key_matches("/**/simulator", "/simulator_2")


rclpy = pytest.importorskip("rclpy")


@pytest.fixture
def context_with_args(params_file):
    """An rclpy context initialised with a command line (as ``ros2 run ... --ros-args``)."""
    args = ["simulator_node", "--ros-args", "-p", "coulomb_frictoin:=[0.5,0.5]", "-p", "noise_seed:=3",
            "--params-file", params_file]
    context = rclpy.Context()
    rclpy.init(context=context, args=args)
    try:
        yield context, args
    finally:
        if context.ok():
            rclpy.shutdown(context=context)


@pytest.mark.ros
def test_a_misspelled_override_is_reported_with_the_nearest_name_and_shared_ones_are_not(context_with_args):
    from twor_sim.ros.params.overrides import unknown_overrides, warn_unknown_overrides
    from twor_sim.ros.simulator_node import SimulatorNode

    context, args = context_with_args
    node = SimulatorNode(context=context, autostart=False, enable_rosout=False)
    try:
        assert node.get_parameter("noise_seed").value == 3  # (the overrides did reach it)
        found = dict(unknown_overrides(node, args))
        assert found["coulomb_frictoin"] == "coulomb_friction"
        assert found["limit_stifness"] == "limit_stiffness"
        assert set(found) == {"coulomb_frictoin", "limit_stifness", "nested.deep"}  # not history, masses
        lines = warn_unknown_overrides(node, args)
        assert "'coulomb_frictoin'" in lines[0] and "did you mean 'coulomb_friction'?" in lines[0]
        assert not any("history" in line for line in lines)  # a /** section: quiet
        assert unknown_overrides(node, ["simulator_node"]) == []  # none on this command line
    finally:
        node.destroy_node()
