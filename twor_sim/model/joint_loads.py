"""What the joints add to the arm's equation: viscous damping, Coulomb friction, joint stops.

The torque the joints exert, beside the applied command, as a term of the ODE (evaluated at
every integrator stage, so the integrators keep their order):

    M θ̈ + C θ̇ + G = τ_applied + τ_joint,   τ_joint = −b θ̇ − Fc tanh(θ̇ / v_s) + τ_limit

* viscous damping ``b`` (N·m·s/rad);
* smooth Coulomb friction ``Fc`` (N·m) with smoothing velocity ``v_s`` (rad/s): at
  |θ̇| ≫ v_s it is ∓Fc, through 0 at rest with slope Fc / v_s;
* joint limits [lo, hi] as a one-sided spring-damper (stiffness k, damping d) that only
  pushes out of the stop:

      θ > hi:  τ_limit = −max(0, k (θ − hi) + d θ̇)
      θ < lo:  τ_limit = +max(0, k (lo − θ) − d θ̇)
      else:    τ_limit = 0

  With d = 0 it is a conservative spring (potential ½ k penetration²): a bounce loses no
  energy beyond the integrator's error.

:func:`make_joint_torque` is the term for floats or arrays (the integrators also fuse it by
hand); the public functions are its numpy front. No ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..validation import InvalidValue, is_real, is_sequence, real_number, real_pair
from .dynamics import ARRAY, Backend

__all__ = ["JointLoads", "NO_LOADS", "make_joint_torque", "friction_torque", "limit_torque",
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


def make_joint_torque(loads: JointLoads, backend: Backend):
    """Return ``joint_torque(q1, q2, dq1, dq2) -> (τ1, τ2)``: τ_joint above, on floats
    (``backend`` SCALAR) or arrays of shape (N,) (ARRAY).

    >>> from twor_sim.model.dynamics import SCALAR
    >>> f = make_joint_torque(JointLoads(position_limits=(-1.0, 1.0, -_INF, _INF)), SCALAR)
    >>> f(1.01, 0.0, 0.0, 0.0)  # 0.01 rad into the upper stop of joint 1, k = 1e4
    (-100.00000000000009, 0.0)
    """
    b1, b2 = loads.damping
    f1, f2 = loads.coulomb_friction
    ivs = 1.0 / loads.friction_velocity
    lo1, hi1, lo2, hi2 = loads.position_limits
    k, d = loads.limit_stiffness, loads.limit_damping
    tanh = backend.tanh

    if backend is ARRAY:
        def stop(q, v, lo, hi):
            upper = np.where(q > hi, np.maximum(0.0, k * (q - hi) + d * v), 0.0)
            lower = np.where(q < lo, np.maximum(0.0, k * (lo - q) - d * v), 0.0)
            return lower - upper
    else:
        def stop(q, v, lo, hi):
            if q > hi:
                return -max(0.0, k * (q - hi) + d * v)
            if q < lo:
                return max(0.0, k * (lo - q) - d * v)
            return 0.0

    def joint_torque(q1, q2, dq1, dq2):
        return (-b1 * dq1 - f1 * tanh(dq1 * ivs) + stop(q1, dq1, lo1, hi1),
                -b2 * dq2 - f2 * tanh(dq2 * ivs) + stop(q2, dq2, lo2, hi2))

    return joint_torque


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
    q, dq = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
    lim = np.asarray(loads.position_limits).reshape(2, 2)
    lo, hi = lim[:, 0], lim[:, 1]
    k, d = loads.limit_stiffness, loads.limit_damping
    with np.errstate(invalid="ignore"):
        upper = np.where(q > hi, np.maximum(0.0, k * (q - hi) + d * dq), 0.0)
        lower = np.where(q < lo, np.maximum(0.0, k * (lo - q) - d * dq), 0.0)
    return lower - upper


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
