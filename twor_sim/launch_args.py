"""The launch files' arguments as data, and their rules (ROS-free): ``TWOR_SIM`` and
``ROS2_CONTROL`` are the records launch/twor_sim.launch.py and twor_sim_ros2_control.launch.py
declare (:func:`declarations`) and ``python -m tools.param_tables`` renders in docs/.

>>> as_bool("viewer", "True")
True
>>> as_bool("viewer", "yes")
Traceback (most recent call last):
...
ValueError: launch argument 'viewer' must be true or false (got 'yes')
"""

from __future__ import annotations

from typing import NamedTuple

from .defaults import VIEWER_PORT
from .names import CONTROLLERS, FLEET, VIEWER

__all__ = ["Argument", "TWOR_SIM", "ROS2_CONTROL", "ROS2_CONTROLLERS", "SHARE", "declarations",
           "BOOLS", "refuse", "as_bool"]

#: The values a boolean launch argument takes (any case).
BOOLS = ("true", "false")
#: The package's share directory in a default, as the docs write it; a launch file puts the real one.
SHARE = "$(ros2 pkg prefix --share twor_sim)"
#: The ros2_control launch's controllers, each -> the other one, loaded inactive (both claim the
#: joints' effort command interfaces).
ROS2_CONTROLLERS = {"joint_trajectory_controller": "effort_controller",
                    "effort_controller": "joint_trajectory_controller"}


class Argument(NamedTuple):
    """One launch argument, as ``ros2 launch ... --show-args`` lists it."""

    name: str
    default: str
    description: str
    choices: tuple[str, ...] | None = None


TWOR_SIM = (
    Argument("config", f"{SHARE}/config/twor_sim.yaml", "The parameter file every node reads: the robot "
             "model under /**, each node's settings under /**/<node name>. To change settings the "
             "arguments do not cover, pass a copy of the installed one (config:=my.yaml)."),
    Argument("namespace", "", "The namespace of the nodes; empty: the root namespace. With arms > 1 the "
             "arms go in <namespace>/arm0, <namespace>/arm1, ..."),
    Argument("use_sim_time", "false", "true: the simulator publishes its simulated time on /clock (its "
             "publish_clock parameter) and every other node follows it; with arms > 1 each arm has its "
             "own <namespace>/armK/clock, which that arm's nodes follow.", BOOLS),
    Argument("lockstep", "", "The simulator's lockstep parameter. true: the simulator waits for the "
             "controller's answer to every sample; false: it does not; empty: as the config file says "
             "(false if it says nothing, as the installed one).", ("", *BOOLS)),
    Argument("viewer", "true", f"true: start the browser view ({VIEWER}_node, node {VIEWER}), on port "
             f"{VIEWER_PORT} unless the config file sets another; with arms > 1 one page shows every "
             "arm (processes:=per_node: one page per arm, see processes).", BOOLS),
    Argument("real_time_factor", "", "The simulator's real_time_factor parameter: simulated seconds per "
             "wall-clock second, a number >= 0; 0: as fast as possible; empty: as the config file says "
             "(the installed one: 1.0)."),
    Argument("controller", CONTROLLERS[0], f"The arm's controller: {CONTROLLERS[0]} (gravity "
             f"compensation + PD: holds the arm, at a target pose if given one) or {CONTROLLERS[1]} "
             "(follows trajectories).", CONTROLLERS),
    Argument("arms", "1", "The number of simulator + controller pairs, a whole number >= 1. More than 1: "
             f"the arms go in <namespace>/arm0 ... <namespace>/arm{{N-1}}, hosted by {FLEET}_node "
             "processes (see processes), and one viewer page shows them all (see docs/fleets.md)."),
    Argument("processes", "auto", f"With arms > 1, the processes hosting the arms: auto (one {FLEET}_node "
             f"per CPU core, at most arms) or a whole number N (N {FLEET}_node processes), the arms split "
             "evenly between them (their first_arm parameter); or per_node: one process per node, each "
             f"arm's viewer on port {VIEWER_PORT} + K. With arms:=1 every node has its own process."),
)

ROS2_CONTROL = (
    Argument("config", f"{SHARE}/config/twor_sim.yaml", "The simulator's parameter file: the robot model "
             "under /**, its settings under /**/simulator. The URDF given to ros2_control and "
             "robot_state_publisher is made from the same values."),
    Argument("controllers", f"{SHARE}/config/ros2_controllers.yaml", "The controller manager's parameter "
             "file: the controllers it can load and their settings (the installed one: "
             "joint_state_broadcaster and the two controller choices)."),
    Argument("controller", "joint_trajectory_controller", "The controller spawned active, once the arm's "
             "state has reached the controller manager; the other one is loaded inactive (both claim "
             "the joints' effort command interfaces).", tuple(ROS2_CONTROLLERS)),
    Argument("ros2_control", "true", "true: start ros2_control_node, the spawners and "
             "robot_state_publisher; false: only the simulator, remapped, for a ros2_control setup of "
             "your own (see docs/ros2_control.md).", BOOLS),
    Argument("rviz", "false", "true: start rviz2, then add a RobotModel display and set the fixed frame "
             "to base_link (RViz comes from apt: ros-<distro>-rviz2).", BOOLS),
    Argument("thread_priority", "0", "The controller manager's loop thread priority, an integer from 0 to "
             "99; it wins over the controllers file. 0: an ordinary thread, like every other node's; "
             "ros2_control's own default, 50, makes the loop SCHED_FIFO 50 when run as root (or with an "
             "rtprio limit)."),
)


def declarations(arguments: tuple[Argument, ...], share: str) -> list[tuple[str, dict]]:
    """(name, keywords of ``DeclareLaunchArgument``) of each argument, ``share`` (the package's
    share directory) in its defaults."""
    return [(a.name, {"default_value": a.default.replace(SHARE, share), "description": a.description,
                      **({"choices": list(a.choices)} if a.choices else {})}) for a in arguments]


def refuse(name: str, value: str, rule: str):
    """Refuse ``value`` of the launch argument ``name`` with a sentence naming it."""
    raise ValueError(f"launch argument '{name}' {rule} (got '{value}')")


def as_bool(name: str, value: str) -> bool:
    """``value`` of the boolean launch argument ``name`` (true / false, any case)."""
    if value.lower() not in BOOLS:
        refuse(name, value, "must be true or false")
    return value.lower() == "true"
