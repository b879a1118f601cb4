"""The robot model's parameters, the same on every node (``masses``, ``lengths``, ``gravity``,
``joint_names``), and the core values they stand for.
"""

from __future__ import annotations

from typing import Any

from ...defaults import DEFAULT_JOINT_NAMES
from ...model.arm_params import DEFAULT_ARM, ArmParams
from ...validation import joint_name_pair, real_number, real_pair
from .specs import ParamSpec

__all__ = ["ROBOT_SPECS", "arm_params_from", "joint_names_from"]


#: The robot model's parameters, alike on every node (defaults: ``DEFAULT_ARM``, ``DEFAULT_JOINT_NAMES``).
ROBOT_SPECS = [
    ParamSpec("masses", [DEFAULT_ARM.m1, DEFAULT_ARM.m2],
              "m1, m2: point masses at the ends of links 1 and 2 (kg), > 0"),
    ParamSpec("lengths", [DEFAULT_ARM.l1, DEFAULT_ARM.l2], "L1, L2: link lengths (m), > 0"),
    ParamSpec("gravity", DEFAULT_ARM.g, "gravity (m/s^2) along -y of the base frame",
              range=(-1000.0, 1000.0)),
    ParamSpec("joint_names", list(DEFAULT_JOINT_NAMES), "names of the two joints in JointState"),
]


def arm_params_from(values: dict[str, Any]) -> ArmParams:
    """ArmParams from the ``masses``, ``lengths``, ``gravity`` parameter values;
    an :class:`~twor_sim.validation.InvalidValue` names the parameter."""
    m1, m2 = real_pair("masses", values["masses"], positive=True)
    l1, l2 = real_pair("lengths", values["lengths"], positive=True)
    g = real_number("gravity", values["gravity"])
    return ArmParams(m1, m2, l1, l2, g)


def joint_names_from(values: dict[str, Any]) -> tuple[str, str]:
    """The ``joint_names`` parameter value as two distinct non-empty names."""
    return joint_name_pair("joint_names", values["joint_names"])
