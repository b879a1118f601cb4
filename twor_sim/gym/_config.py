"""The simulator's parameters as env arguments: the ``simulator`` node's names, the core's
defaults and validation (:class:`~twor_sim.sim.config.SimConfig`,
:class:`~twor_sim.sim.time_modes.Timing`, :class:`~twor_sim.model.arm_params.ArmParams`),
nothing restated here."""

from __future__ import annotations

from dataclasses import fields

from ..model.arm_params import DEFAULT_ARM, ArmParams
from ..sim.config import SimConfig
from ..sim.time_modes import Timing
from ..validation import real_number, real_pair

__all__ = ["SIM_ARGUMENTS", "EPISODE_ARGUMENTS", "build"]

#: SimConfig's fields, each an env argument of the same name (``params`` is split into the
#: node's ``masses``, ``lengths``, ``gravity``).
_SIM_FIELDS = tuple(f.name for f in fields(SimConfig) if f.name != "params")
#: Set per episode by the env (its Starting State) unless given: None draws them.
EPISODE_ARGUMENTS = ("initial_positions", "initial_velocities", "noise_seed")
#: Every simulator parameter an env takes: the arm, SimConfig's fields, Timing's publish_rate
#: (its other fields pace wall time, which an env does not have).
SIM_ARGUMENTS = ("masses", "lengths", "gravity", *_SIM_FIELDS, "publish_rate")


def build(arguments: dict) -> tuple[SimConfig, Timing]:
    """(SimConfig, Timing) from simulator parameters by name (any of :data:`SIM_ARGUMENTS`;
    the others at the simulator's defaults; the episode arguments at the simulator's defaults
    when None). Raises TypeError for an unknown name, and the core's
    :class:`~twor_sim.validation.InvalidValue` (a ValueError) naming the parameter."""
    unknown = sorted(set(arguments) - set(SIM_ARGUMENTS))
    if unknown:
        raise TypeError(f"unknown simulator parameter(s) {', '.join(unknown)} "
                        f"(known: {', '.join(SIM_ARGUMENTS)})")
    a = {k: v for k, v in arguments.items() if v is not None or k not in EPISODE_ARGUMENTS}
    m1, m2 = real_pair("masses", a.get("masses", (DEFAULT_ARM.m1, DEFAULT_ARM.m2)), positive=True)
    l1, l2 = real_pair("lengths", a.get("lengths", (DEFAULT_ARM.l1, DEFAULT_ARM.l2)), positive=True)
    g = real_number("gravity", a.get("gravity", DEFAULT_ARM.g))
    sim = SimConfig(params=ArmParams(m1, m2, l1, l2, g), **{k: a[k] for k in _SIM_FIELDS if k in a})
    timing = Timing(sim.physics_rate, **({"publish_rate": a["publish_rate"]} if "publish_rate" in a else {}))
    return sim, timing
