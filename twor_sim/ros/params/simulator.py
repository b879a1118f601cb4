"""The ``simulator`` node's parameters as a contract: their specs (each default a field's of
:class:`~twor_sim.sim.config.SimConfig`, :class:`~twor_sim.sim.time_modes.Timing` or
:class:`NodeConfig`) and the node's configuration built from their values.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

from ...model.integrators import INTEGRATORS
from ...sim.config import SimConfig
from ...sim.time_modes import MIN_PUBLISH_RATE, Timing
from .robot import ROBOT_SPECS, arm_params_from, joint_names_from
from .specs import ParamSpec

__all__ = ["SPECS", "NodeConfig", "build_config", "IMPERFECTIONS"]


@dataclass(frozen=True)
class NodeConfig:
    """The simulator node's configuration: the core's, the joint names, and ``/clock``."""

    sim: SimConfig
    timing: Timing
    joint_names: tuple[str, str]
    publish_clock: bool = False

    def summary(self) -> str:
        """The configuration in words, for the start-up log line."""
        s, t = self.sim, self.timing
        speed = "as fast as possible" if t.real_time_factor == 0.0 else f"real time x{t.real_time_factor:g}"
        return (f"{s.integrator} at {s.physics_rate:g} Hz, joint_states at {t.publish_rate:g} Hz, {speed}"
                f"{', lockstep' if t.lockstep else ''} (wait_for_command={str(s.wait_for_command).lower()}, "
                f"publish_clock={str(self.publish_clock).lower()})")


# Each default is the field's of the same name of the core dataclass.
_sim, _timing = partial(ParamSpec.from_field, SimConfig), partial(ParamSpec.from_field, Timing)
#: The ``simulator`` node's parameters: the robot model's, then its own.
SPECS = ROBOT_SPECS + [
    _sim("physics_rate", "integration steps per simulated second (dt = 1/physics_rate)",
         read_only=True, range=(1.0, 1e6)),
    _timing("publish_rate", "JointState messages per simulated second, <= physics_rate",
            range=(MIN_PUBLISH_RATE, 1e6)),
    _sim("integrator", "integration scheme: " + " | ".join(INTEGRATORS)),
    _sim("initial_positions", "theta1, theta2 at start and after ~/reset (rad)"),
    _sim("initial_velocities", "joint velocities at start and after ~/reset (rad/s)"),
    _sim("damping", "viscous joint friction b1, b2 (N*m*s/rad), >= 0"),
    _sim("effort_limits", "applied torque is clamped to +-limit (N*m), > 0 (.inf: none)"),
    _sim("command_timeout",
         "simulated seconds without a valid command before the torque drops to 0 (0 disables)",
         range=(0.0, 1e9)),
    _sim("wait_for_command", "hold the arm still until the first valid command", read_only=True),
    _timing("real_time_factor", "simulated seconds per wall second; 0 = as fast as possible",
            range=(0.0, 1e6)),
    ParamSpec.from_field(NodeConfig, "publish_clock", "publish the simulated time on /clock", read_only=True),
    _timing("lockstep", "wait for the controller's answer to every sample", read_only=True),
    _timing("lockstep_timeout",
            "wall seconds to wait for an answer before going on without it; 0 = wait for ever",
            range=(0.0, 1e9)),
    # Imperfections (all off by default: the ideal arm).
    _sim("coulomb_friction",
         "Coulomb friction Fc1, Fc2 (N*m), >= 0: torque -Fc*tanh(velocity/friction_velocity)"),
    _sim("friction_velocity", "smoothing velocity v_s of the Coulomb friction (rad/s), > 0",
         range=(1e-9, 1e9)),
    _sim("position_limits",
         "joint stops [lo1, hi1, lo2, hi2] (rad), lo < hi, +-.inf: none; initial_positions inside"),
    _sim("limit_stiffness", "stiffness k of the stops (N*m/rad), > 0", range=(1e-9, 1e12)),
    _sim("limit_damping", "damping d of the stops (N*m*s/rad), >= 0", range=(0.0, 1e12)),
    _sim("position_noise", "standard deviation of the noise on the published positions (rad), >= 0"),
    _sim("velocity_noise", "standard deviation of the noise on the published velocities (rad/s), >= 0"),
    _sim("encoder_resolution", "published positions are rounded to multiples of this (rad per count), >= 0; "
         "0: none"),
    _sim("noise_seed", "seed of the noise (numpy default_rng), >= 0"),
    _sim("command_delay", "sample periods between a command and its effect, >= 0"),
]

#: The parameters of the imperfections (SimConfig fields of the same names).
IMPERFECTIONS = ("coulomb_friction", "friction_velocity", "position_limits", "limit_stiffness",
                 "limit_damping", "position_noise", "velocity_noise", "encoder_resolution", "noise_seed",
                 "command_delay")


def build_config(values: dict) -> NodeConfig:
    """The node's configuration from parameter values; the ``ValueError`` names the
    parameter (the core's :class:`~twor_sim.validation.InvalidValue` names its field,
    which is the parameter of the same name: :class:`ParameterBinding` phrases it)."""
    sim = SimConfig(
        params=arm_params_from(values),
        **{name: values[name] for name in ("physics_rate", "integrator", "initial_positions",
                                           "initial_velocities", "damping", "effort_limits",
                                           "command_timeout", "wait_for_command", *IMPERFECTIONS)})
    timing = Timing(sim.physics_rate, **{name: values[name] for name in (
        "publish_rate", "real_time_factor", "lockstep", "lockstep_timeout")})
    return NodeConfig(sim, timing, joint_names_from(values), bool(values["publish_clock"]))
