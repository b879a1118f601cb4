"""Start the simulated arm, its controller and the browser view, with config/twor_sim.yaml.

    ros2 launch twor_sim twor_sim.launch.py                       # one arm, gravity compensation, viewer
    ros2 launch twor_sim twor_sim.launch.py --show-args           # the arguments below
    ros2 launch twor_sim twor_sim.launch.py arms:=8 viewer:=false # 8 arms in /arm0 ... /arm7
    ros2 launch twor_sim twor_sim.launch.py controller:=computed_torque use_sim_time:=true

Every node reads the same file: the robot model under ``/**`` (so they share one model),
each node's own settings under ``/**/<node name>`` (so they apply in any namespace). The
launch arguments ``use_sim_time``, ``lockstep`` and ``real_time_factor`` win over the file
(they are passed under the node's full name, after the file). Change other settings in a
copy of the file (``config:=my.yaml``) or at run time with
``ros2 param set /gravity_compensation kp "[20.0, 10.0]"``.

``arms:=N`` (N > 1) starts N simulator + controller pairs in the namespaces
``<namespace>/arm0`` ... ``<namespace>/arm{N-1}``, hosted by ``fleet_node`` processes
(``processes``, default: one per CPU core, at most N), the arms split evenly between them
with ``first_arm``; every hosted node reads the same file. The launch arguments reach the
hosted nodes through a small parameter file written for the launch (``/**/simulator``,
``/**/<controller>`` sections after the config's). With ``use_sim_time:=true`` each arm's
simulator publishes its own ``<ns>/armK/clock``, which that arm's nodes follow. One viewer page
shows every arm (port VIEWER_PORT). ``processes:=per_node`` keeps one process per node instead
(each arm's viewer then on port VIEWER_PORT + K, twor_sim.defaults).
"""

import math
import os
import tempfile

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from twor_sim import discovery
from twor_sim.defaults import VIEWER_PORT
from twor_sim.launch_args import TWOR_SIM, as_bool, declarations, refuse
from twor_sim.names import CONTROLLERS, FLEET, SIMULATOR, VIEWER, arm_namespaces


def node_actions(values):
    """The Node actions for the launch arguments' ``values`` (a dict of strings); a bad
    value raises ValueError with a sentence naming the argument."""
    config = values["config"]
    if not os.path.isfile(config):
        refuse("config", config, "must name an existing parameter file")
    use_sim_time = as_bool("use_sim_time", values["use_sim_time"])
    viewer = as_bool("viewer", values["viewer"])
    controller = values["controller"]
    if controller not in CONTROLLERS:
        refuse("controller", controller, "must be one of " + ", ".join(CONTROLLERS))
    try:
        arms = int(values["arms"])
    except ValueError:
        arms = 0
    if arms < 1:
        refuse("arms", values["arms"], "must be a whole number >= 1")
    sim_overrides = {}
    if values["lockstep"] != "":
        sim_overrides["lockstep"] = as_bool("lockstep", values["lockstep"])
    if values["real_time_factor"] != "":
        try:
            rtf = float(values["real_time_factor"])
        except ValueError:
            rtf = math.nan
        if not (math.isfinite(rtf) and rtf >= 0.0):
            refuse("real_time_factor", values["real_time_factor"], "must be a number >= 0")
        sim_overrides["real_time_factor"] = rtf
    if use_sim_time:
        sim_overrides["publish_clock"] = True
    others = {"use_sim_time": True} if use_sim_time else {}

    processes = _processes(values["processes"], arms)
    base = values["namespace"].strip("/")
    if processes is not None:
        return _fleet_actions(base, arms, processes, controller, config, sim_overrides, others, viewer)
    spaces = arm_namespaces(arms, base)
    actions = []
    for k, ns in enumerate(spaces):
        # Several arms: each arm's /clock is its own (remapped into the arm's namespace).
        remap = [("/clock", "clock")] if arms > 1 and use_sim_time else []
        prefix = f"/{ns}" if ns else ""

        actions.append(_node(SIMULATOR, ns, config, sim_overrides, remap))
        actions.append(_node(controller, ns, config, others, remap))
        if viewer:
            view = {**others, "simulator_node_name": f"{prefix}/{SIMULATOR}",
                    "controller_node_name": f"{prefix}/{controller}"}
            if arms > 1:
                view["port"] = VIEWER_PORT + k
            actions.append(_node(VIEWER, ns, config, view, remap))
    return actions


def _processes(value, arms):
    """The number of fleet processes for ``arms`` arms, or None: one process per node (one
    arm, or ``per_node``)."""
    value = value.strip().lower()
    if value not in ("auto", "per_node"):
        try:
            wanted = int(value)
        except ValueError:
            wanted = 0
        if wanted < 1:
            refuse("processes", value, "must be auto, per_node or a whole number >= 1")
    if arms == 1 or value == "per_node":
        return None
    if value == "auto":
        wanted = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return min(wanted, arms)


def split_arms(arms, processes):
    """(first_arm, arms) of each fleet process: the arms split evenly, in order.

    >>> split_arms(7, 3)
    [(0, 3), (3, 2), (5, 2)]
    """
    size, extra = divmod(arms, processes)
    out, first = [], 0
    for i in range(processes):
        n = size + (i < extra)
        out.append((first, n))
        first += n
    return out


def _fleet_actions(base, arms, processes, controller, config, sim_overrides, others, viewer):
    """fleet_node processes hosting the arms; the launch arguments' values for the hosted
    nodes in a parameter file of their own, read after the config."""
    files = [config]
    sections = {}
    if sim_overrides:
        sections[f"/**/{SIMULATOR}"] = sim_overrides
    if others:
        sections[f"/**/{controller}"] = others
    if sections:
        files.append(_write_parameter_file(sections))
    actions = []
    for i, (first, n) in enumerate(split_arms(arms, processes)):
        name = FLEET if processes == 1 else f"{FLEET}{i}"
        fleet = {"arms": n, "first_arm": first, "controller": controller}
        actions.append(Node(package="twor_sim", executable=f"{FLEET}_node", name=name, namespace=base,
                            parameters=[*files, fleet], remappings=[], output="screen"))
    if viewer:
        # One page for the whole fleet: the viewer in the fleet's namespace finds every arm
        # below it from the ROS graph (it keeps the steady clock: each arm has a clock of its own).
        actions.append(_node(VIEWER, base, config, {}, []))
    return actions


def _write_parameter_file(sections):
    """A YAML parameter file holding ``sections`` ({node pattern: {name: value}}), written
    for this launch (as launch_ros writes its own for a Node's dict); returns its path."""
    lines = []
    for pattern, params in sections.items():
        lines += [f"{pattern}:", "  ros__parameters:"]
        lines += [f"    {k}: {'true' if v is True else 'false' if v is False else repr(v)}"
                  for k, v in params.items()]
    fd, path = tempfile.mkstemp(prefix="twor_sim_launch_", suffix=".yaml")
    with os.fdopen(fd, "w") as f:
        f.write("\n".join(lines) + "\n")
    return path


def _node(name, namespace, config, overrides, remappings):
    # Name and namespace both given: launch_ros writes the overrides under the node's full
    # name, after the file, so they win over the file's /**/<name> section. Each node's
    # executable is <name>_node.
    return Node(package="twor_sim", executable=f"{name}_node", name=name, namespace=namespace,
                parameters=[config, overrides] if overrides else [config], remappings=remappings,
                output="screen")


def _launch_nodes(context):
    return node_actions({a.name: LaunchConfiguration(a.name).perform(context) for a in TWOR_SIM})


def generate_launch_description():
    share = get_package_share_directory("twor_sim")
    declared = [DeclareLaunchArgument(name, **kw) for name, kw in declarations(TWOR_SIM, share)]
    # The project's discovery profile for every node (0.5 s announcements), unless one is set.
    env = [SetEnvironmentVariable(k, v) for k, v in discovery.discovery_env().items()]
    return LaunchDescription([*declared, *env, OpaqueFunction(function=_launch_nodes)])
