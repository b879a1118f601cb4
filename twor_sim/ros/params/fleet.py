"""The ``fleet`` node's parameters as a contract: :class:`FleetConfig` (validated) and its specs."""

from __future__ import annotations

from dataclasses import dataclass

from ...names import CONTROLLERS
from ...validation import InvalidValue
from .specs import ParamSpec

__all__ = ["FleetConfig", "FLEET_CONTROLLERS", "SPECS", "build_config"]

#: The ``controller`` parameter: the hosted controller node's name, or ``none`` (no controller).
FLEET_CONTROLLERS = (*CONTROLLERS, "none")


@dataclass(frozen=True)
class FleetConfig:
    """The ``fleet`` node's parameters, validated (ValueError names the parameter).

    >>> FleetConfig(arms=3, first_arm=4).indices
    range(4, 7)
    """

    arms: int = 2
    first_arm: int = 0
    controller: str = "gravity_compensation"

    def __post_init__(self) -> None:
        if not isinstance(self.arms, int) or isinstance(self.arms, bool) or self.arms < 1:
            raise InvalidValue("arms", f"must be an integer >= 1 (got {self.arms!r})")
        if not isinstance(self.first_arm, int) or isinstance(self.first_arm, bool) or self.first_arm < 0:
            raise InvalidValue("first_arm", f"must be an integer >= 0 (got {self.first_arm!r})")
        if self.controller not in FLEET_CONTROLLERS:
            raise InvalidValue("controller", f"must be one of {', '.join(FLEET_CONTROLLERS)} "
                                             f"(got {self.controller!r})")

    @property
    def indices(self) -> range:
        return range(self.first_arm, self.first_arm + self.arms)


_DEFAULTS = FleetConfig()
#: The ``fleet`` node's parameters (fixed after start-up); the defaults are :class:`FleetConfig`'s.
SPECS = [
    ParamSpec("arms", _DEFAULTS.arms, "number of arms hosted (simulator + controller each), >= 1",
              read_only=True),
    ParamSpec("first_arm", _DEFAULTS.first_arm,
              "index of the first arm (namespace arm{first_arm}), >= 0: several processes or hosts "
              "split one fleet", read_only=True),
    ParamSpec("controller", _DEFAULTS.controller,
              "each arm's controller: " + " | ".join(FLEET_CONTROLLERS) + " (none: simulators only)",
              read_only=True),
]


def build_config(values: dict) -> FleetConfig:
    return FleetConfig(arms=values["arms"], first_arm=values["first_arm"], controller=values["controller"])
