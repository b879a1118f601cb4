"""The controllers' parameters as a contract: the specs of ``gravity_compensation`` and
``computed_torque`` (each default a field's of the control law's config) and their
configurations built from parameter values."""

from __future__ import annotations

from rclpy.parameter import Parameter

from ...control.computed_torque import ComputedTorqueConfig
from ...control.gravity_compensation import GravityCompensationConfig
from .robot import ROBOT_SPECS, arm_params_from
from .specs import ParamSpec

__all__ = ["GRAVITY_COMPENSATION_SPECS", "build_gravity_compensation_config", "COMPUTED_TORQUE_SPECS",
           "build_computed_torque_config"]

_GRAVITY = GravityCompensationConfig
#: ``gravity_compensation``'s parameters; the defaults of its own are :class:`GravityCompensationConfig`'s.
GRAVITY_COMPENSATION_SPECS = ROBOT_SPECS + [
    ParamSpec.from_field(_GRAVITY, "kp",
                         "proportional gains Kp1, Kp2 (N*m/rad), >= 0; used with target_positions"),
    ParamSpec.from_field(_GRAVITY, "kd", "derivative (damping) gains Kd1, Kd2 (N*m*s/rad), >= 0"),
    ParamSpec.from_field(_GRAVITY, "target_positions",
                         "position target theta*1, theta*2 (rad); empty: no position term",
                         type=Parameter.Type.DOUBLE_ARRAY),
    ParamSpec.from_field(_GRAVITY, "feedforward_timeout",
                         "seconds of JointState time after which a feed-forward drops to zero (0 disables)",
                         range=(0.0, 1e9)),
]


def build_gravity_compensation_config(values: dict) -> GravityCompensationConfig:
    """The node's configuration from parameter values; ValueError names the parameter
    (:class:`GravityCompensationConfig` validates the values, its fields being these parameters)."""
    own = ("joint_names", "kp", "kd", "target_positions", "feedforward_timeout")  # target []: none
    return GravityCompensationConfig(params=arm_params_from(values), **{name: values[name] for name in own})


_COMPUTED = ComputedTorqueConfig
#: ``computed_torque``'s parameters; the defaults of its own are :class:`ComputedTorqueConfig`'s.
COMPUTED_TORQUE_SPECS = ROBOT_SPECS + [
    ParamSpec.from_field(_COMPUTED, "kp", "position gains Kp1, Kp2 (1/s^2, multiplied by M), >= 0; "
                                     "natural frequency sqrt(kp)"),
    ParamSpec.from_field(_COMPUTED, "kd", "velocity gains Kd1, Kd2 (1/s, multiplied by M), >= 0; "
                                     "damping ratio kd / (2 sqrt(kp))"),
    ParamSpec.from_field(_COMPUTED, "ki",
                         "integral gains Ki1, Ki2 (1/s^3, multiplied by M), >= 0; 0: no integral term"),
    ParamSpec.from_field(_COMPUTED, "effort_limits", "commands clamped to +-limit (N*m), > 0; .inf for none"),
]


def build_computed_torque_config(values: dict) -> ComputedTorqueConfig:
    """The node's configuration from parameter values; ValueError names the parameter."""
    own = ("joint_names", "kp", "kd", "ki", "effort_limits")
    return ComputedTorqueConfig(params=arm_params_from(values), **{name: values[name] for name in own})
