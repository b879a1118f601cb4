"""The robot model's parameters, the same on every node (``masses``, ``lengths``, ``gravity``,
``joint_names``), and the core values they stand for.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ...defaults import DEFAULT_JOINT_NAMES
from ...model.arm_params import DEFAULT_ARM, ArmParams
from ...validation import joint_name_pair, real_number, real_pair
from .specs import ParamSpec

__all__ = ["ROBOT_SPECS", "robot_specs", "arm_params_from", "joint_names_from"]


def robot_specs(params: ArmParams, joint_names: Sequence[str]) -> list[ParamSpec]:
    """The robot model's parameters (``masses``, ``lengths``, ``gravity``, ``joint_names``)
    with the defaults of ``params`` and ``joint_names``."""
    return [
        ParamSpec("masses", [params.m1, params.m2],
                  "m1, m2: point masses at the ends of links 1 and 2 (kg), > 0"),
        ParamSpec("lengths", [params.l1, params.l2], "L1, L2: link lengths (m), > 0"),
        ParamSpec("gravity", params.g, "gravity (m/s^2) along -y of the base frame", range=(-1000.0, 1000.0)),
        ParamSpec("joint_names", list(joint_names), "names of the two joints in JointState"),
    ]


#: The robot model's parameters, alike on every node (defaults: ``DEFAULT_ARM``, ``DEFAULT_JOINT_NAMES``).
ROBOT_SPECS = robot_specs(DEFAULT_ARM, DEFAULT_JOINT_NAMES)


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
