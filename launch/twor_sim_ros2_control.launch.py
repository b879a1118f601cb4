"""The simulated arm driven by ros2_control and shown in RViz (docs/ros2_control.md).

    ros2 launch twor_sim twor_sim_ros2_control.launch.py                  # simulator + ros2_control + RSP
    ros2 launch twor_sim twor_sim_ros2_control.launch.py rviz:=true       # ... and RViz
    ros2 launch twor_sim twor_sim_ros2_control.launch.py ros2_control:=false   # the simulator alone
    ros2 launch twor_sim twor_sim_ros2_control.launch.py thread_priority:=50   # the CM loop real-time (root)
    ros2 launch twor_sim twor_sim_ros2_control.launch.py --show-args

Starts:

* the ``simulator`` (config/twor_sim.yaml) with its ``joint_commands`` and ``joint_states``
  remapped to the topics the URDF's ``<ros2_control>`` block names
  (``/twor_sim/joint_commands``, ``/twor_sim/joint_states``) and its ``robot_description`` to
  ``/twor_sim/robot_description``, so that ``/joint_states`` and ``/robot_description`` are
  ros2_control's and robot_state_publisher's, as usual;
* with ``ros2_control:=true`` (default): ``robot_state_publisher`` with the URDF made from the
  same file's arm (``python3 -m twor_sim.urdf --ros2-control``), ``ros2_control_node`` with
  config/ros2_controllers.yaml (it reads the URDF from ``/robot_description``) and the launch
  argument ``thread_priority``, and spawners for ``joint_state_broadcaster``, the other
  controller (inactive) and, **only once the arm's state has reached the controller manager**,
  the active ``controller``: the first ``/joint_states`` from joint_state_broadcaster whose
  positions and velocities are all finite (the interface's state interfaces are NaN until its
  first ``/twor_sim/joint_states`` message). A controller activated before that would take NaN
  for the state it holds (joint_trajectory_controller: "hold where it is" = NaN, NaN efforts).
  An event gate, whatever the start order of the processes or the machine's load: the
  spawner's process starts on the event, no sleep;
* with ``rviz:=true``: ``rviz2`` (add a RobotModel display and set the fixed frame to
  ``base_link``).

ros2_control, its topic hardware interface, robot_state_publisher and RViz come from apt
(``ros-<distro>-ros2-control``, ``-ros2-controllers``, ``-joint-state-topic-hardware-interface``,
``-robot-state-publisher``, ``-rviz2``); none of them is on PyPI.
"""

import math
import os

from ament_index_python.packages import get_package_share_directory
from launch import Event, EventHandler, LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    OpaqueCoroutine,
    OpaqueFunction,
    RegisterEventHandler,
    SetEnvironmentVariable,
)
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from twor_sim import discovery
from twor_sim.launch_args import ROS2_CONTROL, as_bool, declarations, refuse
from twor_sim.launch_args import ROS2_CONTROLLERS as CONTROLLERS

#: The simulator's topics remapped (its name -> the name ros2_control and RViz setups use).
SIMULATOR_REMAPS = {
    "joint_commands": "/twor_sim/joint_commands",  # = the block's joint_commands_topic
    "joint_states": "/twor_sim/joint_states",  # = the block's joint_states_topic
    "robot_description": "/twor_sim/robot_description",  # /robot_description is robot_state_publisher's
}
CONTROLLER_MANAGER = "/controller_manager"
#: joint_state_broadcaster's output: the controller manager's own view of the arm's state.
BROADCAST_STATES = "/joint_states"
#: How often the gate says it is still waiting for the arm's state (s).
GATE_REMINDER_S = 10.0


def _simulator_values(config):
    """The simulator's parameter values from the file ``config``, as a node named ``simulator``
    in the root namespace reads them (sections ``/**``, then ``/**/simulator``, then its
    own name), over the declared defaults."""
    import yaml

    from twor_sim.ros.params.simulator import SPECS

    with open(config) as f:
        sections = yaml.safe_load(f) or {}
    values = {spec.name: spec.default for spec in SPECS}
    for key in ("/**", "/**/simulator", "simulator", "/simulator"):
        values.update((sections.get(key) or {}).get("ros__parameters") or {})
    return values


def description(config):
    """The URDF with the ``<ros2_control>`` block for the simulator configured by ``config``."""
    from twor_sim.model.urdf import arm_urdf
    from twor_sim.ros.params.simulator import build_config

    try:
        cfg = build_config(_simulator_values(config))
    except ValueError as e:
        refuse("config", config, f"must configure a valid simulator: {e}")
    sim = cfg.sim
    return arm_urdf(sim.params, cfg.joint_names, effort_limits=sim.effort_limits,
                    position_limits=getattr(sim, "position_limits", None), ros2_control=True,
                    topics=(SIMULATOR_REMAPS["joint_commands"], SIMULATOR_REMAPS["joint_states"]))


def node_actions(values):
    """The Node actions for the launch arguments' ``values`` (a dict of strings); a bad
    value raises ValueError with a sentence naming the argument."""
    for name in ("config", "controllers"):
        if not os.path.isfile(values[name]):
            refuse(name, values[name], "must name an existing parameter file")
    controller = values["controller"]
    if controller not in CONTROLLERS:
        refuse("controller", controller, "must be one of " + ", ".join(CONTROLLERS))
    ros2_control = as_bool("ros2_control", values["ros2_control"])
    rviz = as_bool("rviz", values["rviz"])
    priority = values["thread_priority"]
    if not (priority.isdigit() and 0 <= int(priority) <= 99):
        refuse("thread_priority", priority, "must be an integer from 0 to 99")

    actions = [Node(package="twor_sim", executable="simulator_node", name="simulator",
                    parameters=[values["config"]], remappings=list(SIMULATOR_REMAPS.items()),
                    output="screen")]
    if ros2_control:
        urdf = description(values["config"])
        actions += [
            Node(package="robot_state_publisher", executable="robot_state_publisher",
                 parameters=[{"robot_description": urdf}], output="screen"),
            Node(package="controller_manager", executable="ros2_control_node",
                 parameters=[values["controllers"], {"thread_priority": int(priority)}], output="screen"),
            _spawner("joint_state_broadcaster"),
            _spawner(CONTROLLERS[controller], "--inactive"),
            *_after_the_arms_state(_spawner(controller)),
        ]
    if rviz:
        actions.append(Node(package="rviz2", executable="rviz2", output="screen"))
    return actions


def _spawner(name, *extra):
    return Node(package="controller_manager", executable="spawner",
                arguments=[name, "--controller-manager", CONTROLLER_MANAGER, *extra], output="screen")


class ArmStateReached(Event):
    """Emitted once joint_state_broadcaster has published a finite state of every joint."""

    name = "twor_sim.ArmStateReached"


def finite_state(msg) -> bool:
    """Whether a JointState names joints and carries a finite position and velocity for each."""
    return (len(msg.name) > 0 and len(msg.position) == len(msg.name) == len(msg.velocity)
            and all(math.isfinite(v) for v in (*msg.position, *msg.velocity)))


async def _wait_for_the_arms_state(context):
    """Until ``BROADCAST_STATES`` carries a finite state (through the launch's own ROS node),
    then emit :class:`ArmStateReached`. Cancelled at shutdown (OpaqueCoroutine)."""
    import asyncio

    import launch.logging
    from launch_ros.ros_adapters import get_ros_node
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState

    logger = launch.logging.get_logger("twor_sim_ros2_control")
    loop = asyncio.get_running_loop()
    reached = asyncio.Event()
    node = get_ros_node(context)
    sub = node.create_subscription(JointState, BROADCAST_STATES,
                                   lambda m: finite_state(m) and loop.call_soon_threadsafe(reached.set),
                                   QoSProfile(depth=10))
    try:
        waited = 0.0
        while True:
            try:
                await asyncio.wait_for(reached.wait(), GATE_REMINDER_S)
                break
            except TimeoutError:
                waited += GATE_REMINDER_S
                logger.info(f"still waiting ({waited:.0f} s) for a finite arm state on {BROADCAST_STATES} "
                            "before activating the controller")
    finally:
        try:
            node.destroy_subscription(sub)
        except Exception:  # noqa: BLE001  (the launch's node may be shutting down with us)
            pass
    logger.info(f"the arm's state reached the controller manager ({BROADCAST_STATES} finite): "
                "spawning the active controller")
    await context.emit_event(ArmStateReached())


def _after_the_arms_state(action):
    """``action`` started on :class:`ArmStateReached`, and the coroutine that emits it."""
    return [RegisterEventHandler(EventHandler(matcher=lambda event: isinstance(event, ArmStateReached),
                                              entities=[action])),
            OpaqueCoroutine(coroutine=_wait_for_the_arms_state)]


def _launch_nodes(context):
    return node_actions({a.name: LaunchConfiguration(a.name).perform(context) for a in ROS2_CONTROL})


def generate_launch_description():
    share = get_package_share_directory("twor_sim")
    declared = [DeclareLaunchArgument(name, **kw) for name, kw in declarations(ROS2_CONTROL, share)]
    # The project's discovery profile for every node (0.5 s announcements), unless one is set.
    env = [SetEnvironmentVariable(k, v) for k, v in discovery.discovery_env().items()]
    return LaunchDescription([*declared, *env, OpaqueFunction(function=_launch_nodes)])
