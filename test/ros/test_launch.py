"""launch/twor_sim.launch.py: its arguments and what each does to the nodes it starts.

ROS ``launch`` / ``launch_ros`` are not on PyPI, so the file is loaded with stand-ins for
them that record what it builds (test/ros/launch_stand_ins.py), and the OpaqueFunction is
run on a context holding the arguments' values, as ``ros2 launch`` does after applying the
declared defaults. With the real tools: test/real_ros/ (`--show-args`, the launch run).

How the Node keywords become parameters is then checked with real rclpy: the command line
launch_ros builds (``__node``, ``__ns``, the config file, then the dict in a file under the
node's full name, since name and namespace are both given) is handed to the real nodes.
"""


import pytest

from conftest import REPO
from launch_stand_ins import declared_and_read, describe
from twor_sim.defaults import VIEWER_PORT

LAUNCH_FILE = REPO / "launch/twor_sim.launch.py"
CONFIG = str(REPO / "config/twor_sim.yaml")


@pytest.fixture
def described(monkeypatch):
    """(declared arguments by name, ``nodes(**values)``): the launch file's description
    built with stand-ins, and its node list for launch arguments ``values`` (the rest at
    their declared defaults)."""
    return describe(monkeypatch, LAUNCH_FILE, str(REPO))


def _by_name(nodes):
    out = {}
    for n in nodes:
        out.setdefault(n["name"], []).append(n)
    return out


def _overrides(node) -> dict:
    """The dict of parameters given after the config file (launch arguments), or {}."""
    params = node["parameters"]
    assert params[0] == CONFIG or isinstance(params[0], str)
    assert all(isinstance(p, dict) for p in params[1:]) and len(params) <= 2
    return params[1] if len(params) == 2 else {}


def test_every_argument_is_declared_with_a_description(described):
    declared, _ = described
    assert set(declared) == {"config", "namespace", "use_sim_time", "lockstep", "viewer",
                             "real_time_factor", "controller", "arms", "processes"}
    for name, kw in declared.items():
        assert len(kw["description"]) > 20, name
        if "choices" in kw:
            assert kw["default_value"] in kw["choices"], name
    assert declared["config"]["default_value"] == CONFIG  # the installed file (share/twor_sim/config)
    assert declared["viewer"]["default_value"] == "true"
    assert declared["arms"]["default_value"] == "1"
    assert declared["processes"]["default_value"] == "auto"
    assert set(declared["controller"]["choices"]) == {"gravity_compensation", "computed_torque"}
    assert set(declared["viewer"]["choices"]) == set(declared["use_sim_time"]["choices"]) == {"true", "false"}


def test_the_docs_table_reads_what_the_file_declares(monkeypatch):
    """docs/' argument table is rendered from twor_sim/launch_args.py (tools/launch_tables.py):
    the same names, defaults, descriptions and choices, in order, as the file declares when run
    (none of its own beside them)."""
    run, read = declared_and_read(monkeypatch, LAUNCH_FILE)
    assert read == run


def test_defaults_start_simulator_controller_and_viewer_with_the_config(described):
    _, nodes = described
    got = nodes()
    assert [(n["executable"], n["name"]) for n in got] == [
        ("simulator_node", "simulator"), ("gravity_compensation_node", "gravity_compensation"),
        ("viewer_node", "viewer")]
    for n in got:
        assert n["package"] == "twor_sim" and n["namespace"] == "" and n["parameters"][0] == CONFIG
        assert n["remappings"] == []
    sim, ctl, view = got
    assert _overrides(sim) == {} and _overrides(ctl) == {}  # the file's values stand
    assert _overrides(view) == {"simulator_node_name": "/simulator",
                                "controller_node_name": "/gravity_compensation"}


def test_config_argument_is_every_nodes_parameter_file(described, tmp_path):
    _, nodes = described
    mine = tmp_path / "mine.yaml"
    mine.write_text("/**:\n  ros__parameters:\n    gravity: 1.62\n")
    assert all(n["parameters"][0] == str(mine) for n in nodes(config=str(mine)))
    with pytest.raises(ValueError, match="launch argument 'config' must name an existing"):
        nodes(config=str(tmp_path / "missing.yaml"))


def test_namespace_argument_moves_every_node(described):
    _, nodes = described
    got = nodes(namespace="/robot")
    assert {n["namespace"] for n in got} == {"robot"}
    view = _by_name(got)["viewer"][0]
    assert _overrides(view)["simulator_node_name"] == "/robot/simulator"
    assert _overrides(view)["controller_node_name"] == "/robot/gravity_compensation"


def test_use_sim_time_makes_the_simulator_publish_clock_and_the_others_follow_it(described):
    _, nodes = described
    n = _by_name(nodes(use_sim_time="true"))
    assert _overrides(n["simulator"][0]) == {"publish_clock": True}
    assert _overrides(n["gravity_compensation"][0]) == {"use_sim_time": True}
    assert _overrides(n["viewer"][0])["use_sim_time"] is True
    assert all(x["remappings"] == [] for v in n.values() for x in v)  # one arm: the global /clock
    with pytest.raises(ValueError, match="launch argument 'use_sim_time' must be true or false"):
        nodes(use_sim_time="yes")


@pytest.mark.parametrize("value, expected", [("true", {"lockstep": True}), ("false", {"lockstep": False}),
                                             ("", {})])
def test_lockstep_argument_sets_the_simulators_parameter(described, value, expected):
    _, nodes = described
    n = _by_name(nodes(lockstep=value))
    assert _overrides(n["simulator"][0]) == expected
    assert "lockstep" not in _overrides(n["gravity_compensation"][0])


def test_lockstep_argument_refuses_other_values(described):
    _, nodes = described
    with pytest.raises(ValueError, match="launch argument 'lockstep' must be true or false"):
        nodes(lockstep="always")


def test_viewer_false_starts_no_viewer(described):
    _, nodes = described
    assert "viewer" not in _by_name(nodes(viewer="false"))
    assert [n["name"] for n in nodes(viewer="False")] == ["simulator", "gravity_compensation"]


@pytest.mark.parametrize("value, expected", [("0", 0.0), ("2.5", 2.5), ("1", 1.0)])
def test_real_time_factor_argument_sets_the_simulators_parameter(described, value, expected):
    _, nodes = described
    rtf = _overrides(_by_name(nodes(real_time_factor=value))["simulator"][0])["real_time_factor"]
    assert isinstance(rtf, float) and rtf == expected


@pytest.mark.parametrize("value", ["-1", "fast", "nan", "inf"])
def test_real_time_factor_argument_refuses_bad_values(described, value):
    _, nodes = described
    with pytest.raises(ValueError, match="launch argument 'real_time_factor' must be a number >= 0"):
        nodes(real_time_factor=value)


def test_controller_argument_picks_computed_torque(described):
    _, nodes = described
    got = nodes(controller="computed_torque")
    assert [(n["executable"], n["name"]) for n in got] == [
        ("simulator_node", "simulator"), ("computed_torque_node", "computed_torque"),
        ("viewer_node", "viewer")]
    assert _overrides(got[2])["controller_node_name"] == "/computed_torque"
    with pytest.raises(ValueError, match="launch argument 'controller' must be one of"):
        nodes(controller="pid")


def test_arms_argument_per_node_starts_pairs_in_arm_namespaces(described):
    _, nodes = described
    got = _by_name(nodes(arms="3", namespace="fleet", use_sim_time="true", real_time_factor="2",
                         processes="per_node"))
    for name in ("simulator", "gravity_compensation", "viewer"):
        assert [n["namespace"] for n in got[name]] == ["fleet/arm0", "fleet/arm1", "fleet/arm2"], name
        # Each arm its own simulated clock: /clock remapped into the arm's namespace.
        assert all(n["remappings"] == [("/clock", "clock")] for n in got[name])
    assert all(_overrides(n) == {"publish_clock": True, "real_time_factor": 2.0} for n in got["simulator"])
    assert [_overrides(n)["port"] for n in got["viewer"]] == [VIEWER_PORT + k for k in range(3)]
    assert [_overrides(n)["simulator_node_name"] for n in got["viewer"]] == [
        "/fleet/arm0/simulator", "/fleet/arm1/simulator", "/fleet/arm2/simulator"]
    plain = _by_name(nodes(arms="2", viewer="false", processes="per_node"))
    assert [n["namespace"] for n in plain["simulator"]] == ["arm0", "arm1"]
    assert all(n["remappings"] == [] for n in plain["simulator"])


@pytest.mark.parametrize("value", ["0", "-2", "two", "1.5"])
def test_arms_argument_refuses_bad_values(described, value):
    _, nodes = described
    with pytest.raises(ValueError, match="launch argument 'arms' must be a whole number >= 1"):
        nodes(arms=value)


def _fleets(nodes):
    return [n for n in nodes if n["executable"] == "fleet_node"]


def _fleet_split(node) -> tuple:
    own = node["parameters"][-1]
    return own["first_arm"], own["arms"]


@pytest.mark.parametrize("arms, processes, split", [
    ("8", "2", [(0, 4), (4, 4)]), ("5", "2", [(0, 3), (3, 2)]), ("3", "4", [(0, 1), (1, 1), (2, 1)]),
    ("7", "1", [(0, 7)]), ("64", "2", [(0, 32), (32, 32)])])
def test_arms_run_in_fleet_processes_splitting_the_arms_evenly(described, arms, processes, split):
    """arms:=N processes:=P: P fleet_node processes (never more than N), each hosting a
    consecutive range of arms (first_arm, arms), together every arm once, no other
    simulator or controller process."""
    _, nodes = described
    got = nodes(arms=arms, processes=processes, viewer="false", namespace="lab")
    fleets = _fleets(got)
    assert len(fleets) == len(got) == len(split)
    assert [_fleet_split(f) for f in fleets] == split
    assert sum(n for _, n in split) == int(arms)
    names = [f["name"] for f in fleets]
    assert names == (["fleet"] if len(split) == 1 else [f"fleet{i}" for i in range(len(split))])
    for f in fleets:
        assert f["package"] == "twor_sim" and f["namespace"] == "lab"
        assert f["parameters"][0] == CONFIG and f["parameters"][-1]["controller"] == "gravity_compensation"


def test_processes_default_is_one_per_cpu_core_at_most_the_arms(described, monkeypatch):
    _, nodes = described
    import os

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    assert [_fleet_split(f) for f in _fleets(nodes(arms="16", viewer="false"))] == [(0, 8), (8, 8)]
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(8)), raising=False)
    assert len(_fleets(nodes(arms="3", viewer="false"))) == 3
    assert not _fleets(nodes(arms="1", viewer="false"))  # one arm: the nodes as always


@pytest.mark.parametrize("value", ["0", "-1", "many", "1.5"])
def test_processes_argument_refuses_bad_values(described, value):
    _, nodes = described
    with pytest.raises(ValueError, match="launch argument 'processes' must be auto, per_node or a whole"):
        nodes(arms="4", processes=value)


def test_fleet_processes_get_the_launch_arguments_in_a_file_of_their_own(described):
    """lockstep / real_time_factor / use_sim_time reach the hosted nodes through a parameter
    file read after the config, its sections keyed /**/<node name>; one viewer for the fleet."""
    import yaml

    _, nodes = described
    got = nodes(arms="4", processes="2", lockstep="true", real_time_factor="0", use_sim_time="true",
                controller="computed_torque")
    fleets = _fleets(got)
    files = {f["parameters"][1] for f in fleets}
    assert len(files) == 1 and all(len(f["parameters"]) == 3 for f in fleets)
    written = yaml.safe_load(open(files.pop()).read())
    assert written == {"/**/simulator": {"ros__parameters": {"lockstep": True, "real_time_factor": 0.0,
                                                             "publish_clock": True}},
                       "/**/computed_torque": {"ros__parameters": {"use_sim_time": True}}}
    assert all(f["parameters"][-1]["controller"] == "computed_torque" for f in fleets)
    # one viewer for the whole fleet, in the fleet's namespace: it finds the arms from the graph
    (view,) = [n for n in got if n["executable"] == "viewer_node"]
    assert view["namespace"] == "" and view["remappings"] == [] and view["parameters"] == [CONFIG]
    lab = [n for n in nodes(arms="4", processes="2", namespace="lab") if n["executable"] == "viewer_node"]
    assert [v["namespace"] for v in lab] == ["lab"]
    plain = _fleets(nodes(arms="4", processes="2", viewer="false"))
    assert all(len(f["parameters"]) == 2 for f in plain)  # no arguments given: the config alone


# ------------------------------------------------------------------------ real rclpy


def _launch_ros_args(node: dict, tmp_path) -> list:
    """The ROS arguments launch_ros builds for a Node: name, namespace, then each parameter
    source in order, a dict as a file keyed by the node's full name (name and namespace
    given; launch_ros/actions/node.py ``_create_params_file_from_dict``)."""
    import yaml

    ns = "/" + node["namespace"] if node["namespace"] else "/"
    fqn = (ns.rstrip("/") + "/" + node["name"])
    out = ["--ros-args", "-r", f"__node:={node['name']}", "-r", f"__ns:={ns}"]
    for k, p in enumerate(node["parameters"]):
        if isinstance(p, dict):
            path = tmp_path / f"{node['name']}_{k}.yaml"
            path.write_text(yaml.safe_dump({fqn: {"ros__parameters": p}}))
            p = str(path)
        out += ["--params-file", p]
    for a, b in node["remappings"]:
        out += ["-r", f"{a}:={b}"]
    return out


def _built(node_kwargs, tmp_path, make):
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(args=_launch_ros_args(node_kwargs, tmp_path), context=ctx)
    try:
        node = make(ctx)
    except BaseException:
        rclpy.shutdown(context=ctx)
        raise
    return ctx, node


@pytest.mark.parametrize("namespace, arms", [("", "1"), ("", "2"), ("robot", "1")])
def test_launch_arguments_win_over_the_file_and_the_file_applies_in_any_namespace(
        described, tmp_path, namespace, arms):
    """The config file's node sections reach namespaced nodes, and the launch arguments'
    values beat the file's own (config/twor_sim.yaml says real_time_factor 1.0)."""
    pytest.importorskip("rclpy")
    pytest.importorskip("yaml")
    import rclpy

    from twor_sim.ros.gravity_compensation_node import GravityCompensationNode
    from twor_sim.ros.simulator_node import SimulatorNode

    _, nodes = described
    got = _by_name(nodes(namespace=namespace, arms=arms, real_time_factor="0", use_sim_time="true",
                         viewer="false", processes="per_node"))
    sim_kw, ctl_kw = got["simulator"][-1], got["gravity_compensation"][-1]
    ctx, sim = _built(sim_kw, tmp_path, lambda c: SimulatorNode(context=c, autostart=False))
    try:
        expected_ns = "/" + sim_kw["namespace"] if sim_kw["namespace"] else "/"
        assert sim.get_namespace() == expected_ns and sim.get_name() == "simulator"
        value = {n: sim.get_parameter(n).value for n in
                 ("real_time_factor", "publish_clock", "initial_positions", "wait_for_command")}
        assert value["real_time_factor"] == 0.0 and value["publish_clock"] is True  # the arguments
        assert list(value["initial_positions"]) == [0.3, -0.5] and value["wait_for_command"] is True  # file
        clock_topics = {t for t, _ in sim.get_publisher_names_and_types_by_node("simulator", expected_ns)
                        if t.endswith("clock")}
        assert clock_topics == ({"/clock"} if arms == "1" else {f"{expected_ns}/clock"})
    finally:
        sim.destroy_node()
        rclpy.shutdown(context=ctx)
    ctx, ctl = _built(ctl_kw, tmp_path, lambda c: GravityCompensationNode(context=c))
    try:
        assert ctl.get_parameter("use_sim_time").value is True
        assert list(ctl.get_parameter("masses").value) == [1.0, 1.0]
    finally:
        ctl.destroy_node()
        rclpy.shutdown(context=ctx)


def test_a_fleet_process_as_launched_hosts_its_arms_with_the_launch_arguments(described, tmp_path):
    """The command line launch_ros builds for the second of two fleet processes, handed to
    the real FleetNode: /lab/arm2, /lab/arm3, the launch arguments beating the config's
    real_time_factor, the config's pose, use_sim_time on the controllers; the process's
    __node remap (fleet1) renames only the fleet."""
    pytest.importorskip("rclpy")
    import rclpy

    from twor_sim.ros.fleet_node import FleetNode

    _, nodes = described
    fleet_kw = _fleets(nodes(arms="4", processes="2", namespace="lab", real_time_factor="0",
                             use_sim_time="true", viewer="false"))[1]
    ctx, fleet = _built(fleet_kw, tmp_path, lambda c: FleetNode(context=c, autostart=False))
    try:
        assert fleet.get_fully_qualified_name() == "/lab/fleet1"
        assert [n.get_fully_qualified_name() for n in fleet.nodes] == [
            "/lab/arm2/simulator", "/lab/arm2/gravity_compensation",
            "/lab/arm3/simulator", "/lab/arm3/gravity_compensation"]
        for sim in fleet.simulators:
            assert sim.get_parameter("real_time_factor").value == 0.0
            assert sim.get_parameter("publish_clock").value is True
            assert list(sim.get_parameter("initial_positions").value) == [0.3, -0.5]
        for ctl in fleet.nodes[1::2]:
            assert ctl.get_parameter("use_sim_time").value is True
    finally:
        fleet.destroy_node()
        rclpy.shutdown(context=ctx)
