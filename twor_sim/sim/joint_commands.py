"""Torque commands given by joint name, as ros2_control's topic hardware interface sends them
(no ROS import): :func:`efforts_by_name` turns a ``joint_commands`` JointState into the torque
pair in ``joint_names`` order, or its refusal with the reason.

>>> efforts_by_name(("joint1", "joint2"), ["joint2", "joint1"], [], [], [0.5, 2.0])
(2.0, 0.5)
>>> efforts_by_name(("joint1", "joint2"), ["joint1", "joint2"], [], [], [float("nan")] * 2) is NO_COMMAND
True
>>> efforts_by_name(("joint1", "joint2"), ["joint1", "joint2"], [0.1, 0.2], [], [1.0, 1.0])
Traceback (most recent call last):
...
twor_sim.sim.command_input.CommandRejected: joint command carries positions [0.1, 0.2]: this arm is \
driven by torque (effort only; position and velocity must be empty)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ..validation import is_sequence, torque_pair
from .command_input import CommandRejected

__all__ = ["NO_COMMAND", "efforts_by_name"]

#: What :func:`efforts_by_name` returns for ros2_control's "no command" (every effort NaN).
NO_COMMAND = None


def _floats(values: Any) -> list:
    try:
        return [float(v) for v in values]
    except (TypeError, ValueError):
        return list(values)


def efforts_by_name(joint_names: Sequence[str], names: Any, positions: Any, velocities: Any,
                    efforts: Any) -> tuple[float, float] | None:
    """The torques [τ1, τ2] (N·m) of a JointState command, in ``joint_names`` order, or
    :data:`NO_COMMAND` (``None``) when every effort is NaN (ros2_control's "no command").

    The message names every joint once, in any order, torques in ``effort``, ``position`` and
    ``velocity`` empty. All-NaN efforts are not a fault: ros2_control's command interfaces
    start at NaN and stay so until a controller claims them and writes, and the interface sends
    them every cycle; nothing is taken (no warning; the previous command, or the
    ``wait_for_command`` hold, stays as it was). A NaN beside a number is a rejected command.

    ``names``, ``positions``, ``velocities``, ``efforts`` are the message's lists. Raises
    :class:`~twor_sim.sim.command_input.CommandRejected` with the reason, and nothing is taken,
    when positions or velocities are given (this arm is driven by torque), when a joint is
    unknown, repeated or missing (naming it), when there is not one effort per name, or when
    a torque is not a finite number.
    """
    for field, values in (("positions", positions), ("velocities", velocities)):
        if not is_sequence(values) or len(values) != 0:
            raise CommandRejected(f"joint command carries {field} {_floats(values)}: this arm is driven by "
                                  "torque (effort only; position and velocity must be empty)")
    if not is_sequence(names) or not all(isinstance(n, str) for n in names):
        raise CommandRejected(f"joint command names must be a list of joint names (got {names!r})")
    index: dict[str, int] = {}
    for i, name in enumerate(names):
        if name not in joint_names:
            raise CommandRejected(f"joint command names unknown joint '{name}' (this arm's joints: "
                                  f"{', '.join(joint_names)})")
        if name in index:
            raise CommandRejected(f"joint command names joint '{name}' twice")
        index[name] = i
    for name in joint_names:
        if name not in index:
            raise CommandRejected(f"joint command is missing joint '{name}' (every joint must be named once: "
                                  f"{', '.join(joint_names)})")
    if not is_sequence(efforts) or len(efforts) != len(names):
        n = len(efforts) if is_sequence(efforts) else efforts
        raise CommandRejected(f"joint command must have one effort per name ({len(names)} names, got {n} "
                              "efforts)")
    ordered = [efforts[index[name]] for name in joint_names]
    if all(isinstance(v, float) and math.isnan(v) for v in ordered):
        return NO_COMMAND
    return torque_pair(ordered, what="joint command", error=CommandRejected)
