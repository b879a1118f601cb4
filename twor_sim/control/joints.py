"""The arm's joints found by *name* in a JointState's arrays, without ROS.

Every node that reads ``joint_states`` (the controllers, the viewer, the monitor, the
demo's trajectory) matches the configured joint names with :func:`match_joints`; input it
cannot use raises :class:`Rejected`, with the reason in words meant for a log line.

>>> match_joints(("joint1", "joint2"), ["joint2", "joint1"], [0.5, 0.25], [])
((0.25, 0.5), None)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["Rejected", "match_joints"]

Pair = tuple[float, float]


class Rejected(ValueError):
    """An input the controller does not use (no command is computed); the message says why."""


def match_joints(joint_names: Sequence[str], names: Sequence[str], positions: Sequence[float],
                 velocities: Sequence[float]) -> tuple[Pair, Pair | None]:
    """θ and θ̇ of the configured joints, found by *name* in a JointState's arrays.

    Extra joints in the message are ignored. ``velocities`` may be empty (no velocity
    measured: returns None for θ̇), as sensor_msgs/JointState allows; otherwise every
    array must have one entry per name. Raises :class:`Rejected` for a configured joint
    missing or named twice, arrays of the wrong length, or a NaN/±inf value.

    >>> match_joints(("a", "b"), ["x", "b", "a"], [1.0, 2.0, 3.0], [4.0, 5.0, 6.0])
    ((3.0, 2.0), (6.0, 5.0))
    >>> match_joints(("a", "b"), ["a"], [0.0], [])
    Traceback (most recent call last):
    ...
    twor_sim.control.joints.Rejected: joint 'b' is missing (JointState names: ['a'])
    """
    n = len(names)
    if len(positions) != n:
        raise Rejected(f"JointState has {n} names but {len(positions)} positions")
    if len(velocities) not in (0, n):
        raise Rejected(f"JointState has {n} names but {len(velocities)} velocities")
    names = list(names)
    idx = []
    for j in joint_names:
        count = names.count(j)
        if count == 0:
            raise Rejected(f"joint '{j}' is missing (JointState names: {names})")
        if count > 1:
            raise Rejected(f"joint '{j}' appears {count} times (JointState names: {names})")
        idx.append(names.index(j))
    q = (float(positions[idx[0]]), float(positions[idx[1]]))
    for j, v in zip(joint_names, q):
        if not math.isfinite(v):
            raise Rejected(f"position of joint '{j}' is {v}")
    if not velocities:
        return q, None
    dq = (float(velocities[idx[0]]), float(velocities[idx[1]]))
    for j, v in zip(joint_names, dq):
        if not math.isfinite(v):
            raise Rejected(f"velocity of joint '{j}' is {v}")
    return q, dq
