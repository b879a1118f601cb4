"""The arm as URDF, generated from its parameters (``python -m twor_sim.urdf``).

The model of :mod:`twor_sim.model.dynamics`: joints about +z, massless links drawn as thin
cylinders, a point mass (zero rotational inertia) at each link end; gravity, which URDF does
not carry, acts along −y of ``base_link``. For visualisation and other tools' models: the
simulator takes its model from its parameters. The installed ``urdf/twor_arm.urdf`` is the
default arm's output (regenerate: ``python -m twor_sim.urdf -o urdf/twor_arm.urdf``).

>>> from twor_sim.model.dynamics import ArmParams
>>> xml = arm_urdf(ArmParams(1.0, 2.0, 0.5, 0.25), ("shoulder", "elbow"))
>>> '<joint name="elbow" type="continuous">' in xml, '<mass value="2.0"/>' in xml
(True, True)
>>> xml = arm_urdf(ArmParams(1.0, 2.0, 0.5, 0.25), ("shoulder", "elbow"), effort_limits=(5.0, 2.0),
...                position_limits=(-1.0, 1.0, -math.inf, math.inf), ros2_control=True)
>>> '<joint name="shoulder" type="revolute">' in xml, '<param name="max">2.0</param>' in xml
(True, True)
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from xml.sax.saxutils import escape

from ..defaults import DEFAULT_EFFORT_LIMITS, DEFAULT_JOINT_NAMES
from ..validation import InvalidValue, real_pair
from .arm_params import DEFAULT_ARM, ArmParams

__all__ = ["arm_urdf", "main", "HARDWARE_PLUGIN", "JOINT_COMMANDS_TOPIC", "JOINT_STATES_TOPIC",
           "ROS2_CONTROL_NAME", "VELOCITY_LIMIT"]

#: Radius (m) of the cylinders drawn for the (massless) links.
LINK_RADIUS = 0.02
#: Radius (m) of the spheres drawn for the point masses.
MASS_RADIUS = 0.06
#: rad/s: the velocity of every ``<limit>`` (URDF requires one; the arm has no velocity limit).
VELOCITY_LIMIT = 1e6
#: The ros2_control hardware plugin of the ``<ros2_control>`` block (the topic hardware interface).
HARDWARE_PLUGIN = "joint_state_topic_hardware_interface/JointStateTopicSystem"
#: The ``name`` of the ``<ros2_control>`` block.
ROS2_CONTROL_NAME = "twor_arm"
#: The topics the block names (the simulator's ``joint_commands`` and ``joint_states``,
#: remapped to these by launch/twor_sim_ros2_control.launch.py), apart from the
#: ``/joint_states`` that ros2_control's joint_state_broadcaster publishes.
JOINT_COMMANDS_TOPIC = "/twor_sim/joint_commands"
JOINT_STATES_TOPIC = "/twor_sim/joint_states"


def _attr(text: str) -> str:
    return escape(text, {'"': "&quot;"})


def _link(index: int, length: float, mass: float) -> str:
    """Link ``index`` (a drawn, massless segment along its +x) and its point mass at the end."""
    return f"""\
  <link name="link{index}">
    <visual>
      <origin xyz="{length / 2!r} 0 0" rpy="0 {math.pi / 2!r} 0"/>
      <geometry><cylinder radius="{LINK_RADIUS!r}" length="{length!r}"/></geometry>
    </visual>
  </link>
  <joint name="mass{index}_fixed" type="fixed">
    <parent link="link{index}"/>
    <child link="mass{index}"/>
    <origin xyz="{length!r} 0 0"/>
  </joint>
  <link name="mass{index}">
    <inertial>
      <mass value="{mass!r}"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual><geometry><sphere radius="{MASS_RADIUS!r}"/></geometry></visual>
  </link>
"""


def _joint(name: str, parent: str, child: str, x: float | None, effort: float, lower: float,
           upper: float) -> str:
    """A joint about +z at ``x`` along the parent's +x (None: at its origin)."""
    bounded = math.isfinite(lower) and math.isfinite(upper)
    lines = [f'  <joint name="{_attr(name)}" type="{"revolute" if bounded else "continuous"}">',
             f'    <parent link="{parent}"/>', f'    <child link="{child}"/>']
    if x is not None:
        lines.append(f'    <origin xyz="{x!r} 0 0"/>')
    lines.append('    <axis xyz="0 0 1"/>')
    if bounded or math.isfinite(effort):
        # A revolute joint must have a <limit> with an effort: "none" is the largest double.
        position = f'lower="{lower!r}" upper="{upper!r}" ' if bounded else ""
        e = effort if math.isfinite(effort) else sys.float_info.max
        lines.append(f'    <limit {position}effort="{e!r}" velocity="{VELOCITY_LIMIT!r}"/>')
    lines.append("  </joint>\n")
    return "\n".join(lines)


def _ros2_control(joint_names: Sequence[str], effort_limits: Sequence[float], topics: Sequence[str]) -> str:
    """The ``<ros2_control>`` block for the topic hardware interface: an ``effort`` command
    interface per joint (``min`` / ``max`` = ∓ its finite effort limit), ``position``,
    ``velocity`` and ``effort`` state interfaces, talking on ``topics`` (commands, states)."""
    commands, states = topics
    out = [f'  <ros2_control name="{ROS2_CONTROL_NAME}" type="system">',
           "    <hardware>",
           f"      <plugin>{HARDWARE_PLUGIN}</plugin>",
           f'      <param name="joint_commands_topic">{escape(commands)}</param>',
           f'      <param name="joint_states_topic">{escape(states)}</param>',
           "      <!-- -1: always send (its default compares position commands, which effort-only",
           "           joints do not have, with the positions read, and skips near zero) -->",
           '      <param name="trigger_joint_command_threshold">-1</param>',
           "    </hardware>"]
    for name, limit in zip(joint_names, effort_limits):
        out.append(f'    <joint name="{_attr(name)}">')
        if math.isfinite(limit):
            out += ['      <command_interface name="effort">',
                    f'        <param name="min">{-limit!r}</param>',
                    f'        <param name="max">{limit!r}</param>',
                    "      </command_interface>"]
        else:
            out.append('      <command_interface name="effort"/>')
        out += ['      <state_interface name="position"/>', '      <state_interface name="velocity"/>',
                '      <state_interface name="effort"/>', "    </joint>"]
    out.append("  </ros2_control>\n")
    return "\n".join(out)


def _position_limits(values: Sequence[float] | None) -> tuple[float, float, float, float]:
    if values is None:
        return (-math.inf, math.inf, -math.inf, math.inf)
    lo1, hi1, lo2, hi2 = (float(v) for v in values)
    for lo, hi in ((lo1, hi1), (lo2, hi2)):
        if not lo < hi:  # (NaN fails too)
            raise InvalidValue("position_limits", f"must be [lo1, hi1, lo2, hi2] with lo < hi (got "
                               f"{[lo1, hi1, lo2, hi2]})")
    return lo1, hi1, lo2, hi2


def arm_urdf(params: ArmParams, joint_names: Sequence[str], *,
             effort_limits: Sequence[float] = (math.inf, math.inf),
             position_limits: Sequence[float] | None = None, ros2_control: bool = False,
             topics: Sequence[str] = (JOINT_COMMANDS_TOPIC, JOINT_STATES_TOPIC)) -> str:
    """URDF of the arm ``params`` (masses, lengths; gravity is not part of URDF).

    ``joint_names``: the two joints' names (as in JointState). ``effort_limits``: N·m, > 0
    (``inf``: none), each finite one the joint's ``<limit effort>``. ``position_limits``:
    [lo1, hi1, lo2, hi2] in rad (None: none); a joint with both finite is ``revolute``,
    otherwise ``continuous``. ``ros2_control``: add the ``<ros2_control>`` block talking on
    ``topics`` (joint commands, joint states). Raises
    :class:`~twor_sim.validation.InvalidValue` (naming the parameter) for bad limits."""
    j1, j2 = joint_names
    e1, e2 = real_pair("effort_limits", effort_limits, positive=True, allow_inf=True)
    lo1, hi1, lo2, hi2 = _position_limits(position_limits)
    block = _ros2_control(joint_names, (e1, e2), topics) if ros2_control else ""
    return f"""\
<?xml version="1.0"?>
<!-- The 2R planar arm of Modern Robotics ch. 8: m1 = {params.m1!r} kg, m2 = {params.m2!r} kg,
     L1 = {params.l1!r} m, L2 = {params.l2!r} m. Joints about +z, massless links, point masses at
     the link ends; gravity acts along -y of base_link. For visualisation (robot_state_publisher
     + RViz with twor_sim's joint_states); the simulator takes its model from its parameters,
     not from this file. Generated by `python -m twor_sim.urdf` (twor_sim/model/urdf.py): do not edit. -->
<robot name="twor_arm">
  <link name="base_link"/>
{_joint(j1, "base_link", "link1", None, e1, lo1, hi1)}\
{_link(1, params.l1, params.m1)}\
{_joint(j2, "link1", "link2", params.l1, e2, lo2, hi2)}\
{_link(2, params.l2, params.m2)}\
{block}</robot>
"""


def main(argv: Sequence[str] | None = None) -> int:
    params, names = DEFAULT_ARM, DEFAULT_JOINT_NAMES
    ap = argparse.ArgumentParser(prog="python -m twor_sim.urdf",
                                 description="Print (or write) the URDF of the 2R arm.")
    ap.add_argument("--masses", nargs=2, type=float, default=(params.m1, params.m2), metavar=("M1", "M2"))
    ap.add_argument("--lengths", nargs=2, type=float, default=(params.l1, params.l2), metavar=("L1", "L2"))
    ap.add_argument("--joint-names", nargs=2, default=names, metavar=("J1", "J2"))
    ap.add_argument("--effort-limits", nargs=2, type=float, default=DEFAULT_EFFORT_LIMITS,
                    metavar=("E1", "E2"), help="N*m, > 0 (inf: none); default: the simulator's")
    ap.add_argument("--position-limits", nargs=4, type=float, default=None,
                    metavar=("LO1", "HI1", "LO2", "HI2"), help="rad (default: none, continuous joints)")
    ap.add_argument("--ros2-control", action="store_true",
                    help="add the <ros2_control> block for ros2_control's topic hardware interface")
    ap.add_argument("--joint-commands-topic", default=JOINT_COMMANDS_TOPIC,
                    help=f"with --ros2-control: where it sends commands (default {JOINT_COMMANDS_TOPIC})")
    ap.add_argument("--joint-states-topic", default=JOINT_STATES_TOPIC,
                    help=f"with --ros2-control: where it reads states (default {JOINT_STATES_TOPIC})")
    ap.add_argument("-o", "--output", default=None, metavar="FILE", help="write here (default: stdout)")
    args = ap.parse_args(argv)
    try:
        arm = ArmParams(*args.masses, *args.lengths, params.g)
        xml = arm_urdf(arm, args.joint_names, effort_limits=args.effort_limits,
                       position_limits=args.position_limits, ros2_control=args.ros2_control,
                       topics=(args.joint_commands_topic, args.joint_states_topic))
    except ValueError as e:
        ap.error(str(e))
    if args.output is None:
        sys.stdout.write(xml)
    else:
        with open(args.output, "w") as f:
            f.write(xml)
    return 0


if __name__ == "__main__":
    sys.exit(main())
