"""The arm's constants: :class:`ArmParams` (masses in kg, lengths in m, gravity in m/s²;
validated) and :data:`DEFAULT_ARM`, the arm every node, the simulator and the URDF describe
unless configured.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from ..validation import real_number

__all__ = ["ArmParams", "DEFAULT_ARM"]


@dataclass(frozen=True)
class ArmParams:
    """The arm's constants: masses m1, m2 (kg), lengths l1, l2 (m), gravity g (m/s²).

    Validated on construction: masses and lengths must be finite and > 0, g finite
    (any sign; 0 is a horizontal arm). A bad value raises
    :class:`~twor_sim.validation.InvalidValue` (a ``ValueError``) naming the field.

    >>> ArmParams(1.0, 2.0, 0.5, 0.5).m2
    2.0
    >>> ArmParams(0.0, 1.0, 1.0, 1.0)
    Traceback (most recent call last):
    ...
    twor_sim.validation.InvalidValue: m1 must be finite and > 0 (got 0.0)
    """

    m1: float
    m2: float
    l1: float
    l2: float
    g: float = 9.81

    def __post_init__(self) -> None:
        for f in fields(self):
            minimum = None if f.name == "g" else 0.0
            value = real_number(f.name, getattr(self, f.name), minimum=minimum, strict=True)
            object.__setattr__(self, f.name, value)


#: The arm unless configured: m1 = m2 = 1 kg, L1 = L2 = 1 m, ArmParams' gravity (9.81 m/s²).
DEFAULT_ARM: ArmParams = ArmParams(1.0, 1.0, 1.0, 1.0)
