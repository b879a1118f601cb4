"""The configuration of a :class:`~twor_sim.sim.simulation.Simulator`, validated as a whole.

:class:`SimConfig`'s fields are named after the ``simulator`` node's parameters, so a refusal
(:class:`~twor_sim.validation.InvalidValue`) names the parameter. Beyond each field's own rule
it refuses what cannot be integrated stably (:mod:`twor_sim.model.stability`). The
imperfections (joint friction and stops, encoder noise, ``command_delay``) are off by default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..defaults import DEFAULT_EFFORT_LIMITS
from ..model.arm_params import DEFAULT_ARM, ArmParams
from ..model.integrators import INTEGRATORS
from ..model.joint_loads import JointLoads
from ..model.stability import check_conditioning, check_step
from ..validation import InvalidValue, one_of, real_number, real_pair, shown_number
from .sensors import SensorConfig

__all__ = ["SimConfig", "MAX_SPEED", "keepable"]

#: Joint speed (rad/s) above which a state is taken as diverged: far beyond any arm, far below overflow.
MAX_SPEED = 1e6


def keepable(q1, q2, v1, v2, isfinite=math.isfinite):
    """Whether a state may be kept: finite, and no joint faster than :data:`MAX_SPEED` (NaN
    fails every comparison, inf the speed test). Floats, or arrays with ``numpy.isfinite``."""
    return (abs(v1) <= MAX_SPEED) & (abs(v2) <= MAX_SPEED) & isfinite(q1 + q2)


@dataclass(frozen=True)
class SimConfig:
    """Everything a :class:`Simulator` is configured with, validated on construction.

    Raises :class:`~twor_sim.validation.InvalidValue` (a ``ValueError``) naming the
    offending field, which is also the name of the ROS parameter it comes from (the ROS
    layer phrases it with :meth:`~twor_sim.validation.InvalidValue.as_parameter`).
    """

    params: ArmParams = DEFAULT_ARM
    physics_rate: float = 1000.0
    integrator: str = "rk4"
    initial_positions: tuple[float, float] = (0.0, 0.0)
    initial_velocities: tuple[float, float] = (0.0, 0.0)
    damping: tuple[float, float] = (0.0, 0.0)
    effort_limits: tuple[float, float] = DEFAULT_EFFORT_LIMITS
    command_timeout: float = 0.5
    wait_for_command: bool = False
    coulomb_friction: tuple[float, float] = (0.0, 0.0)
    friction_velocity: float = 0.01
    position_limits: tuple[float, float, float, float] = (-math.inf, math.inf, -math.inf, math.inf)
    limit_stiffness: float = 10000.0
    limit_damping: float = 50.0
    position_noise: tuple[float, float] = (0.0, 0.0)
    velocity_noise: tuple[float, float] = (0.0, 0.0)
    encoder_resolution: tuple[float, float] = (0.0, 0.0)
    noise_seed: int = 0
    command_delay: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.params, ArmParams):
            raise InvalidValue("params", "must be an ArmParams")
        object.__setattr__(self, "physics_rate",
                           real_number("physics_rate", self.physics_rate, minimum=0.0, strict=True))
        one_of("integrator", self.integrator, INTEGRATORS)
        for name in ("initial_positions", "initial_velocities"):
            object.__setattr__(self, name, real_pair(name, getattr(self, name)))
        object.__setattr__(self, "damping", real_pair("damping", self.damping, nonnegative=True))
        object.__setattr__(self, "effort_limits",
                           real_pair("effort_limits", self.effort_limits, positive=True, allow_inf=True))
        object.__setattr__(self, "command_timeout",
                           real_number("command_timeout", self.command_timeout, minimum=0.0))
        if not isinstance(self.wait_for_command, bool):
            raise InvalidValue("wait_for_command", f"must be true or false (got {self.wait_for_command!r})")
        check_conditioning(self.params)
        if any(abs(v) > MAX_SPEED for v in self.initial_velocities):
            raise InvalidValue("initial_velocities", f"must be at most {MAX_SPEED:g} rad/s in magnitude "
                                                     f"(got {list(self.initial_velocities)})")
        joints = JointLoads(self.damping, self.coulomb_friction, self.friction_velocity, self.position_limits,
                            self.limit_stiffness, self.limit_damping)
        for name in ("friction_velocity", "position_limits", "limit_stiffness", "limit_damping"):
            object.__setattr__(self, name, getattr(joints, name))
        object.__setattr__(self, "coulomb_friction", joints.coulomb_friction)
        if not joints.inside(*self.initial_positions):
            raise InvalidValue("initial_positions", (
                f"must lie within position_limits {[shown_number(x) for x in self.position_limits]} "
                f"(got {list(self.initial_positions)})"))
        sensors = SensorConfig(self.position_noise, self.velocity_noise, self.encoder_resolution,
                               self.noise_seed)
        for name in ("position_noise", "velocity_noise", "encoder_resolution", "noise_seed"):
            object.__setattr__(self, name, getattr(sensors, name))
        d = self.command_delay
        if isinstance(d, bool) or not isinstance(d, int) or d < 0:
            raise InvalidValue("command_delay", f"must be a whole number of samples >= 0 (got {d!r})")
        check_step(self.params, self.damping, self.physics_rate, joints)
        object.__setattr__(self, "_joints", joints)
        object.__setattr__(self, "_sensors", sensors)

    @property
    def dt(self) -> float:
        return 1.0 / self.physics_rate

    @property
    def joints(self) -> JointLoads:
        """Damping, friction and stops: the joints' terms of the ODE."""
        return self._joints

    @property
    def sensors(self) -> SensorConfig:
        """Noise and resolution of the encoders (what the published samples carry)."""
        return self._sensors
