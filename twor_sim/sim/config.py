"""The configuration of a :class:`~twor_sim.sim.simulation.Simulator`, validated as a whole.

:class:`SimConfig` holds the arm, the step and the command rules; every field is named after
the ``simulator`` node's parameter it comes from, so a refusal names that parameter. Beyond
each field's own rule it refuses what cannot be integrated stably, whatever the commands
(:mod:`twor_sim.model.stability`): masses and lengths so far apart that the mass matrix is
numerically singular, and a step too long for the arm (``physics_rate`` too low for its
masses, lengths, gravity and damping).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..defaults import DEFAULT_ARM
from ..model.dynamics import ArmParams
from ..model.integrators import INTEGRATORS
from ..model.stability import check_conditioning, check_step
from ..validation import InvalidValue, real_number, real_pair

__all__ = ["SimConfig", "MAX_SPEED"]

#: Joint speed (rad/s) above which a state is taken as diverged, not physics: 1e6 rad/s is
#: 160 000 revolutions per second, far beyond any arm, and far below where the
#: integrators overflow (a state past it would be garbage within a few steps anyway).
MAX_SPEED = 1e6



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
    effort_limits: tuple[float, float] = (100.0, 100.0)
    command_timeout: float = 0.5
    wait_for_command: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.params, ArmParams):
            raise InvalidValue("params", "must be an ArmParams")
        object.__setattr__(self, "physics_rate",
                           real_number("physics_rate", self.physics_rate, minimum=0.0, strict=True))
        if self.integrator not in INTEGRATORS:
            raise InvalidValue("integrator",
                               f"must be one of {', '.join(INTEGRATORS)} (got {self.integrator!r})")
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
        for v in self.initial_velocities:
            if abs(v) > MAX_SPEED:
                raise InvalidValue("initial_velocities", f"must be at most {MAX_SPEED:g} rad/s in magnitude "
                                                         f"(got {list(self.initial_velocities)})")
        check_step(self.params, self.damping, self.physics_rate)

    @property
    def dt(self) -> float:
        return 1.0 / self.physics_rate
