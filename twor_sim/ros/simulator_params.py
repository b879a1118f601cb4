"""The ``simulator`` node's parameters as a contract: their specs (defaults taken from the
core's :class:`~twor_sim.sim.simulation.SimConfig` and :class:`~twor_sim.sim.pacing.Timing`, so
each is written once) and the node's configuration built from their values."""

from __future__ import annotations

from dataclasses import dataclass

from ..model.integrators import INTEGRATORS
from ..sim.pacing import MIN_PUBLISH_RATE, Timing
from ..sim.simulation import SimConfig
from .params import ROBOT_SPECS, ParamSpec, arm_params_from, joint_names_from

__all__ = ["SPECS", "NodeConfig", "build_config", "IMPERFECTIONS"]

_SIM, _TIMING = SimConfig(), Timing(SimConfig().physics_rate)  # the defaults, written once: there
SPECS = ROBOT_SPECS + [
    ParamSpec("physics_rate", _SIM.physics_rate,
              "integration steps per simulated second (dt = 1/physics_rate)",
              read_only=True, range=(1.0, 1e6)),
    ParamSpec("publish_rate", _TIMING.publish_rate,
              "JointState messages per simulated second, <= physics_rate", range=(MIN_PUBLISH_RATE, 1e6)),
    ParamSpec("integrator", _SIM.integrator, "integration scheme: " + " | ".join(INTEGRATORS)),
    ParamSpec("initial_positions", list(_SIM.initial_positions),
              "theta1, theta2 at start and after ~/reset (rad)"),
    ParamSpec("initial_velocities", list(_SIM.initial_velocities),
              "joint velocities at start and after ~/reset (rad/s)"),
    ParamSpec("damping", list(_SIM.damping), "viscous joint friction b1, b2 (N*m*s/rad), >= 0"),
    ParamSpec("effort_limits", list(_SIM.effort_limits),
              "applied torque is clamped to +-limit (N*m), > 0 (.inf: none)"),
    ParamSpec("command_timeout", _SIM.command_timeout,
              "simulated seconds without a valid command before the torque drops to 0 (0 disables)",
              range=(0.0, 1e9)),
    ParamSpec("wait_for_command", _SIM.wait_for_command, "hold the arm still until the first valid command",
              read_only=True),
    ParamSpec("real_time_factor", _TIMING.real_time_factor,
              "simulated seconds per wall second; 0 = as fast as possible", range=(0.0, 1e6)),
    ParamSpec("publish_clock", False, "publish the simulated time on /clock", read_only=True),
    ParamSpec("lockstep", _TIMING.lockstep, "wait for the controller's answer to every sample",
              read_only=True),
    ParamSpec("lockstep_timeout", _TIMING.lockstep_timeout,
              "wall seconds to wait for an answer before going on without it; 0 = wait for ever",
              range=(0.0, 1e9)),
    # Imperfections (all off by default: the ideal arm).
    ParamSpec("coulomb_friction", list(_SIM.coulomb_friction),
              "Coulomb friction Fc1, Fc2 (N*m), >= 0: torque -Fc*tanh(velocity/friction_velocity)"),
    ParamSpec("friction_velocity", _SIM.friction_velocity,
              "smoothing velocity v_s of the Coulomb friction (rad/s), > 0", range=(1e-9, 1e9)),
    ParamSpec("position_limits", list(_SIM.position_limits),
              "joint stops [lo1, hi1, lo2, hi2] (rad), lo < hi, +-.inf: none; initial_positions inside"),
    ParamSpec("limit_stiffness", _SIM.limit_stiffness, "stiffness k of the stops (N*m/rad), > 0",
              range=(1e-9, 1e12)),
    ParamSpec("limit_damping", _SIM.limit_damping, "damping d of the stops (N*m*s/rad), >= 0",
              range=(0.0, 1e12)),
    ParamSpec("position_noise", list(_SIM.position_noise),
              "standard deviation of the noise on the published positions (rad), >= 0"),
    ParamSpec("velocity_noise", list(_SIM.velocity_noise),
              "standard deviation of the noise on the published velocities (rad/s), >= 0"),
    ParamSpec("encoder_resolution", list(_SIM.encoder_resolution),
              "published positions are rounded to multiples of this (rad per count), >= 0; 0: none"),
    ParamSpec("noise_seed", _SIM.noise_seed, "seed of the noise (numpy default_rng), >= 0"),
    ParamSpec("command_delay", _SIM.command_delay,
              "sample periods between a command and its effect, >= 0"),
]

#: The parameters of the imperfections (SimConfig fields of the same names).
IMPERFECTIONS = ("coulomb_friction", "friction_velocity", "position_limits", "limit_stiffness",
                 "limit_damping", "position_noise", "velocity_noise", "encoder_resolution", "noise_seed",
                 "command_delay")


@dataclass(frozen=True)
class NodeConfig:
    sim: SimConfig
    timing: Timing
    joint_names: tuple[str, str]
    publish_clock: bool

    def summary(self) -> str:
        """The configuration in words, for the start-up log line."""
        s, t = self.sim, self.timing
        speed = "as fast as possible" if t.real_time_factor == 0.0 else f"real time x{t.real_time_factor:g}"
        return (f"{s.integrator} at {s.physics_rate:g} Hz, joint_states at {t.publish_rate:g} Hz, {speed}"
                f"{', lockstep' if t.lockstep else ''} (wait_for_command={str(s.wait_for_command).lower()}, "
                f"publish_clock={str(self.publish_clock).lower()})")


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
