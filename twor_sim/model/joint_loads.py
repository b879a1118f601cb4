"""What the joints add to the arm's equation, as a term of the ODE evaluated at every
integrator stage (so the integrators keep their order):

    M θ̈ + C θ̇ + G = τ_applied + τ_joint,   τ_joint = −b θ̇ − Fc tanh(θ̇ / v_s) + τ_limit

* viscous damping ``b`` (N·m·s/rad);
* smooth Coulomb friction ``Fc`` (N·m), smoothing velocity ``v_s`` (rad/s);
* joint limits [lo, hi] as a one-sided spring-damper (stiffness k, damping d) that only
  pushes out of the stop:

      θ > hi:  τ_limit = −max(0, k (θ − hi) + d θ̇)
      θ < lo:  τ_limit = +max(0, k (lo − θ) − d θ̇)
      else:    τ_limit = 0

:func:`friction_and_stops` is the term on floats (the damping is
:func:`~twor_sim.model.dynamics.accel`'s), its constants an explicit tuple so that the batch
kernel compiles the same function; the public functions are its numpy front.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from math import tanh

import numpy as np

from ..validation import InvalidValue, is_real, is_sequence, real_number, real_pair

__all__ = ["JointLoads", "NO_LOADS", "friction_and_stops", "stop", "friction_torque", "limit_torque",
           "limit_energy"]

_INF = math.inf


@dataclass(frozen=True)
class JointLoads:
    """The joints' parameters (names are the simulator's parameters), validated on
    construction; a bad value raises :class:`~twor_sim.validation.InvalidValue` naming it.

    ``position_limits`` is [lo1, hi1, lo2, hi2] (rad, ±inf: no stop), lo < hi.

    >>> JointLoads(position_limits=(0.0, 1.0, -1.0, -2.0)).position_limits
    Traceback (most recent call last):
    ...
    twor_sim.validation.InvalidValue: position_limits must have lo < hi for each joint (got ...)
    """

    damping: tuple[float, float] = (0.0, 0.0)
    coulomb_friction: tuple[float, float] = (0.0, 0.0)
    friction_velocity: float = 0.01
    position_limits: tuple[float, float, float, float] = (-_INF, _INF, -_INF, _INF)
    limit_stiffness: float = 10000.0
    limit_damping: float = 50.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "damping", real_pair("damping", self.damping, nonnegative=True))
        set_(self, "coulomb_friction", real_pair("coulomb_friction", self.coulomb_friction, nonnegative=True))
        set_(self, "friction_velocity",
             real_number("friction_velocity", self.friction_velocity, minimum=0.0, strict=True))
        set_(self, "position_limits", _limits(self.position_limits))
        set_(self, "limit_stiffness", real_number("limit_stiffness", self.limit_stiffness, minimum=0.0,
                                                  strict=True))
        set_(self, "limit_damping", real_number("limit_damping", self.limit_damping, minimum=0.0))

    @property
    def has_friction(self) -> bool:
        """Any Coulomb friction (Fc > 0 on a joint)."""
        return self.coulomb_friction != (0.0, 0.0)

    @property
    def has_limits(self) -> bool:
        """Any finite stop."""
        return any(math.isfinite(x) for x in self.position_limits)

    def constants(self) -> tuple:
        """The constants of :func:`friction_and_stops`: (Fc1, Fc2, 1/v_s, lo1, hi1, lo2, hi2,
        k, d)."""
        return (*self.coulomb_friction, 1.0 / self.friction_velocity, *self.position_limits,
                self.limit_stiffness, self.limit_damping)

    def inside(self, q1: float, q2: float) -> bool:
        """True when (θ1, θ2) lies within the limits (bounds included)."""
        lo1, hi1, lo2, hi2 = self.position_limits
        return lo1 <= q1 <= hi1 and lo2 <= q2 <= hi2


def _limits(values) -> tuple[float, float, float, float]:
    floats = _four("position_limits", values)
    for i in range(2):
        lo, hi = floats[2 * i], floats[2 * i + 1]
        if not lo < hi:
            raise InvalidValue("position_limits", f"must have lo < hi for each joint (got "
                                                  f"{floats}: joint {i + 1} has lo {lo:g} >= hi {hi:g})")
    return floats[0], floats[1], floats[2], floats[3]


def _four(field: str, values) -> list[float]:
    """Four floats; NaN refused, ±inf allowed."""
    if not is_sequence(values) or not all(is_real(x) for x in values) or len(values) != 4:
        raise InvalidValue(field, f"must be a list of four numbers [lo1, hi1, lo2, hi2] (got {values!r})")
    floats = [float(x) for x in values]
    if any(math.isnan(x) for x in floats):
        raise InvalidValue(field, f"must not be NaN (got {floats})")
    return floats


#: The ideal joints: no damping, no friction, no stops.
NO_LOADS = JointLoads()


def stop(q, v, lo, hi, k, d):
    """τ_limit of one joint at angle ``q``, speed ``v``, stops [lo, hi], on floats.

    >>> stop(1.01, 0.0, -1.0, 1.0, 1e4, 50.0)  # 0.01 rad into the upper stop, k = 1e4
    -100.00000000000009
    """
    if q > hi:
        x = k * (q - hi) + d * v
        return -(x if x > 0.0 else 0.0)
    if q < lo:
        x = k * (lo - q) - d * v
        return x if x > 0.0 else 0.0
    return 0.0


def friction_and_stops(j, q1, q2, v1, v2, u1, u2):
    """``u`` + the Coulomb friction and the stops' torque at (θ, θ̇) = (q, v), on floats
    (``j``: :meth:`JointLoads.constants`; the damping −b θ̇ is the dynamics'). A stop's
    spring-damper is evaluated only past a stop.

    >>> friction_and_stops(JointLoads(coulomb_friction=(0.5, 0.0)).constants(), 0.0, 0.0, 2.0, 1.0, 1.0, 1.0)
    (0.5, 1.0)
    """
    f1, f2, ivs, lo1, hi1, lo2, hi2, k, d = j
    u1, u2 = u1 - f1 * tanh(v1 * ivs), u2 - f2 * tanh(v2 * ivs)
    if not (lo1 <= q1 <= hi1 and lo2 <= q2 <= hi2):
        u1, u2 = u1 + stop(q1, v1, lo1, hi1, k, d), u2 + stop(q2, v2, lo2, hi2, k, d)
    return u1, u2


def friction_torque(dq, loads: JointLoads) -> np.ndarray:
    """−Fc tanh(θ̇ / v_s), shape (..., 2) (the Coulomb part only, not the damping).

    >>> friction_torque([1.0, -1.0], JointLoads(coulomb_friction=(0.5, 0.2)))
    array([-0.5,  0.2])
    """
    dq = np.asarray(dq, dtype=float)
    return -np.asarray(loads.coulomb_friction) * np.tanh(dq / loads.friction_velocity)


def limit_torque(q, dq, loads: JointLoads) -> np.ndarray:
    """τ_limit of both joints, shape (..., 2).

    >>> limit_torque([2.0, 0.0], [0.0, 0.0], JointLoads(position_limits=(-1.0, 1.5, -1.0, 1.0),
    ...              limit_stiffness=100.0))
    array([-50.,   0.])
    """
    q, dq = np.broadcast_arrays(np.asarray(q, dtype=float), np.asarray(dq, dtype=float))
    lo1, hi1, lo2, hi2 = loads.position_limits
    k, d = loads.limit_stiffness, loads.limit_damping
    out = np.array([(stop(a, v, lo1, hi1, k, d), stop(b, w, lo2, hi2, k, d))
                    for (a, b), (v, w) in zip(q.reshape(-1, 2).tolist(), dq.reshape(-1, 2).tolist())])
    return out.reshape(q.shape)


def limit_energy(q, loads: JointLoads):
    """The stops' spring energy Σ ½ k penetration² (J): a float, or shape (N,) for a batch.

    >>> limit_energy([1.1, 0.0], JointLoads(position_limits=(-1.0, 1.0, -_INF, _INF), limit_stiffness=100.0))
    0.5000000000000009
    """
    q = np.asarray(q, dtype=float)
    lim = np.asarray(loads.position_limits).reshape(2, 2)
    with np.errstate(invalid="ignore"):
        pen = np.maximum(0.0, q - lim[:, 1]) + np.maximum(0.0, lim[:, 0] - q)
    e = 0.5 * loads.limit_stiffness * np.sum(pen * pen, axis=-1)
    return float(e) if np.ndim(e) == 0 else e
