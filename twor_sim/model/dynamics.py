"""Closed-form dynamics of the 2R planar arm (Lynch & Park, *Modern Robotics*, ch. 8).

Two revolute joints about +z, massless links of lengths L1, L2 (m), point masses m1, m2 (kg)
at the link ends; θ1 (rad) from the base +x axis, θ2 relative to link 1, gravity g (m/s²)
along −y of the base frame:

    M(θ) θ̈ + C(θ, θ̇) θ̇ + G(θ) = τ

The only place the equations are written. :func:`accel`, θ̈ on floats (the joints' torque of
:mod:`~twor_sim.model.joint_loads` added), its constants explicit tuples, is what every integrator calls,
on one arm and (compiled by numba) in the batch kernel; the terms M, Cθ̇, G are also written as *kernels*
on floats or numpy arrays alike, whose numpy front are the public functions (a state of shape (2,) or a
batch (N, 2)); the tests hold the two forms to each other and to oracles.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from math import cos, sin
from typing import NamedTuple

import numpy as np

from .arm_params import ArmParams
from .joint_loads import NO_LOADS, JointLoads, friction_and_stops

__all__ = ["ArmParams", "mass_matrix", "coriolis", "gravity", "forward_dynamics", "inverse_dynamics",
           "energy", "accel", "make_accel", "make_gravity", "make_manipulator", "make_canonical", "Backend",
           "SCALAR", "ARRAY"]


class Backend(NamedTuple):
    """The few functions a kernel needs that differ between floats and arrays."""

    cos: Callable
    sin: Callable
    amax: Callable  # largest absolute value, as a float


#: The kernels on floats (one arm; :mod:`math`).
SCALAR = Backend(math.cos, math.sin, abs)
#: The kernels on numpy arrays (a batch of arms).
ARRAY = Backend(np.cos, np.sin, lambda x: float(np.max(np.abs(x))))


class Coefficients(NamedTuple):
    """Constant groups of the equations, computed once from :class:`ArmParams`.

    M11 = a + 2 b cos θ2,  M12 = d + b cos θ2,  M22 = d,
    b = m2 L1 L2,  G1 = g1 cos θ1 + g2 cos(θ1+θ2),  G2 = g2 cos(θ1+θ2).
    """

    a: float  # m1 L1² + m2 (L1² + L2²)
    b: float  # m2 L1 L2
    d: float  # m2 L2²
    g1: float  # (m1 + m2) L1 g
    g2: float  # m2 L2 g


def coefficients(params: ArmParams) -> Coefficients:
    """The constant groups of M, C and G for parameters ``params``."""
    return Coefficients(
        a=params.m1 * params.l1**2 + params.m2 * (params.l1**2 + params.l2**2),
        b=params.m2 * params.l1 * params.l2,
        d=params.m2 * params.l2**2,
        g1=(params.m1 + params.m2) * params.l1 * params.g,
        g2=params.m2 * params.l2 * params.g,
    )


# --------------------------------------------------------------------------- kernels
# Each works on floats or arrays: components in, components out.


def _mass(k: Coefficients, q2, backend: Backend):
    """(M11, M12, M22) of M(θ)."""
    c2 = backend.cos(q2)
    return k.a + 2.0 * k.b * c2, k.d + k.b * c2, k.d + 0.0 * c2


def _coriolis(k: Coefficients, q2, dq1, dq2, backend: Backend):
    """(Cθ̇)1 = −m2 L1 L2 sin θ2 (2 θ̇1 θ̇2 + θ̇2²),  (Cθ̇)2 = m2 L1 L2 sin θ2 θ̇1²."""
    bs2 = k.b * backend.sin(q2)
    return -bs2 * (2.0 * dq1 * dq2 + dq2 * dq2), bs2 * dq1 * dq1


def _gravity(k: Coefficients, q1, q2, backend: Backend):
    """G1 = (m1+m2) L1 g cos θ1 + m2 g L2 cos(θ1+θ2),  G2 = m2 g L2 cos(θ1+θ2)."""
    g2c12 = k.g2 * backend.cos(q1 + q2)
    return k.g1 * backend.cos(q1) + g2c12, g2c12


def _solve(m11, m12, m22, r1, r2):
    """x = M⁻¹ r for the symmetric 2×2 M (det M > 0 whenever m1, m2 > 0)."""
    det = m11 * m22 - m12 * m12
    return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


def constants(params: ArmParams, joints: JointLoads = NO_LOADS) -> tuple:
    """The constants of :func:`accel`: the :class:`Coefficients` of ``params``, then the
    joints' damping b1, b2, and whether they have friction or a finite stop."""
    return (*coefficients(params), *joints.damping, joints.has_friction or joints.has_limits)


def accel(k, j, q1, q2, dq1, dq2, tau1, tau2):
    """θ̈ = M⁻¹(τ − b θ̇ [+ friction + stops] − Cθ̇ − G) on floats: ``k`` the arm's
    :func:`constants`, ``j`` its joints' (:meth:`~twor_sim.model.joint_loads.JointLoads.constants`,
    used by :func:`~twor_sim.model.joint_loads.friction_and_stops` when ``k`` says so). The
    kernels above written out in one function (cheaper on floats than four kernel calls)."""
    a, b, d, g1, g2, b1, b2, loaded = k
    tau1, tau2 = tau1 - b1 * dq1, tau2 - b2 * dq2
    if loaded:
        tau1, tau2 = friction_and_stops(j, q1, q2, dq1, dq2, tau1, tau2)
    c2 = cos(q2)
    bs2 = b * sin(q2)
    g2c12 = g2 * cos(q1 + q2)
    m12 = d + b * c2
    m11 = a + 2.0 * b * c2
    r1 = tau1 + bs2 * (2.0 * dq1 * dq2 + dq2 * dq2) - g1 * cos(q1) - g2c12
    r2 = tau2 - bs2 * dq1 * dq1 - g2c12
    det = m11 * d - m12 * m12
    return (d * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


def make_accel(params: ArmParams, backend: Backend = SCALAR):
    """Return ``accel(q1, q2, dq1, dq2, tau1, tau2) -> (ddq1, ddq2)`` for ``params``, ideal
    joints: on floats :func:`accel` with the constants bound, on arrays the kernels composed."""
    if backend is SCALAR:
        k, j = constants(params), NO_LOADS.constants()

        def bound(q1, q2, dq1, dq2, tau1, tau2):
            return accel(k, j, q1, q2, dq1, dq2, tau1, tau2)

        return bound

    terms = make_manipulator(params, backend)

    def composed(q1, q2, dq1, dq2, tau1, tau2):
        m, (h1, h2) = terms(q1, q2, dq1, dq2)
        return _solve(*m, tau1 - h1, tau2 - h2)

    return composed


def make_gravity(params: ArmParams, backend: Backend = SCALAR):
    """Return ``gravity(q1, q2) -> (G1, G2)``: the gravity kernel with the constants of
    ``params`` bound (for controllers: on floats, the same value as :func:`gravity` gives).

    >>> make_gravity(ArmParams(1.0, 1.0, 1.0, 1.0, g=10.0))(0.0, 0.0)
    (30.0, 10.0)
    """
    k = coefficients(params)

    def gravity(q1, q2):
        return _gravity(k, q1, q2, backend)

    return gravity


def make_manipulator(params: ArmParams, backend: Backend = SCALAR):
    """Return ``terms(q1, q2, dq1, dq2) -> ((M11, M12, M22), (h1, h2))``: M(θ) and
    h = C(θ, θ̇)θ̇ + G(θ), from the kernels with the constants of ``params`` bound, so that
    τ = M a + h is the inverse dynamics for any acceleration ``a`` (computed-torque
    control evaluates both once per sample, on floats).

    >>> make_manipulator(ArmParams(1.0, 1.0, 1.0, 1.0, g=10.0))(0.0, 0.0, 0.0, 0.0)
    ((5.0, 2.0, 1.0), (30.0, 10.0))
    """
    k = coefficients(params)

    def terms(q1, q2, dq1, dq2):
        c1, c2 = _coriolis(k, q2, dq1, dq2, backend)
        g1, g2 = _gravity(k, q1, q2, backend)
        return _mass(k, q2, backend), (c1 + g1, c2 + g2)

    return terms


def make_canonical(params: ArmParams, backend: Backend = SCALAR):
    """Return the pieces of the Hamiltonian H(θ, p) = ½ pᵀM(θ)⁻¹p + V(θ), p = M(θ)θ̇.

    ``mass(q2) -> (M11, M12, M22)``, and ``force(q1, q2, v1, v2) -> (F1, F2)`` with
    F = −∂H/∂θ evaluated at θ̇ = v = M⁻¹p:

        F1 = −G1,   F2 = −G2 − m2 L1 L2 sin θ2 (v1² + v1 v2)

    (only θ2 enters M; ½ vᵀ ∂M/∂θ2 v = −m2 L1 L2 sin θ2 (v1² + v1 v2)).
    """
    k = coefficients(params)

    def mass(q2):
        return _mass(k, q2, backend)

    def force(q1, q2, v1, v2):
        gr1, gr2 = _gravity(k, q1, q2, backend)
        return -gr1, -gr2 - k.b * backend.sin(q2) * (v1 * v1 + v1 * v2)

    return mass, force


# --------------------------------------------------------------------- numpy front


def _split(x, name: str):
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != (2,):
        raise ValueError(f"{name} must have shape (2,) or (N, 2), got {x.shape}")
    return x[..., 0], x[..., 1]


def _join(c1, c2) -> np.ndarray:
    return np.stack(np.broadcast_arrays(c1, c2), axis=-1)


def mass_matrix(q, params: ArmParams) -> np.ndarray:
    """M(θ), shape (..., 2, 2).

        M11 = m1 L1² + m2 (L1² + 2 L1 L2 cos θ2 + L2²)
        M12 = M21 = m2 (L1 L2 cos θ2 + L2²)
        M22 = m2 L2²

    >>> mass_matrix([0.0, 0.0], ArmParams(1.0, 1.0, 1.0, 1.0))
    array([[5., 2.],
           [2., 1.]])
    """
    _, q2 = _split(q, "q")
    m11, m12, m22 = _mass(coefficients(params), q2, ARRAY)
    m11, m12, m22 = np.broadcast_arrays(m11, m12, m22)
    return np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)


def coriolis(q, dq, params: ArmParams) -> np.ndarray:
    """The vector C(θ, θ̇)θ̇, shape (..., 2).

        (Cθ̇)1 = −m2 L1 L2 sin θ2 (2 θ̇1 θ̇2 + θ̇2²)
        (Cθ̇)2 =  m2 L1 L2 sin θ2 θ̇1²

    >>> coriolis([0.0, np.pi / 2], [1.0, 1.0], ArmParams(1.0, 1.0, 1.0, 1.0))
    array([-3.,  1.])
    """
    _, q2 = _split(q, "q")
    dq1, dq2 = _split(dq, "dq")
    return _join(*_coriolis(coefficients(params), q2, dq1, dq2, ARRAY))


def gravity(q, params: ArmParams) -> np.ndarray:
    """G(θ), shape (..., 2).

        G1 = (m1 + m2) L1 g cos θ1 + m2 g L2 cos(θ1 + θ2)
        G2 = m2 g L2 cos(θ1 + θ2)

    >>> gravity([0.0, 0.0], ArmParams(1.0, 1.0, 1.0, 1.0, g=10.0))
    array([30., 10.])
    """
    q1, q2 = _split(q, "q")
    return _join(*_gravity(coefficients(params), q1, q2, ARRAY))


def _manipulator_terms(q, dq, params: ArmParams):
    """((M11, M12, M22), (h1, h2)) with h = C(θ, θ̇)θ̇ + G(θ), on arrays."""
    return make_manipulator(params, ARRAY)(*_split(q, "q"), *_split(dq, "dq"))


def forward_dynamics(q, dq, tau, params: ArmParams) -> np.ndarray:
    """θ̈ = M(θ)⁻¹ (τ − C(θ, θ̇)θ̇ − G(θ)), shape (..., 2).

    >>> forward_dynamics([0.0, 0.0], [0.0, 0.0], [30.0, 10.0], ArmParams(1.0, 1.0, 1.0, 1.0, g=10.0))
    array([0., 0.])
    """
    tau1, tau2 = _split(tau, "tau")
    (m11, m12, m22), (h1, h2) = _manipulator_terms(q, dq, params)
    return _join(*_solve(m11, m12, m22, tau1 - h1, tau2 - h2))


def inverse_dynamics(q, dq, ddq, params: ArmParams) -> np.ndarray:
    """τ = M(θ) θ̈ + C(θ, θ̇)θ̇ + G(θ), shape (..., 2).

    >>> inverse_dynamics([0.0, 0.0], [0.0, 0.0], [1.0, 0.0], ArmParams(1.0, 1.0, 1.0, 1.0, g=0.0))
    array([5., 2.])
    """
    a1, a2 = _split(ddq, "ddq")
    (m11, m12, m22), (h1, h2) = _manipulator_terms(q, dq, params)
    return _join(m11 * a1 + m12 * a2 + h1, m12 * a1 + m22 * a2 + h2)


def energy(q, dq, params: ArmParams):
    """(T, V): kinetic energy T = ½ θ̇ᵀ M(θ) θ̇ and potential energy
    V = g [(m1 + m2) L1 sin θ1 + m2 L2 sin(θ1 + θ2)] (V = 0 at base height).

    Floats for a single state, arrays of shape (N,) for a batch.

    >>> energy([np.pi / 2, 0.0], [1.0, 0.0], ArmParams(1.0, 1.0, 1.0, 1.0, g=10.0))
    (2.5, 30.0)
    """
    q1, q2 = _split(q, "q")
    dq1, dq2 = _split(dq, "dq")
    k = coefficients(params)
    m11, m12, m22 = _mass(k, q2, ARRAY)
    t = 0.5 * (m11 * dq1 * dq1 + 2.0 * m12 * dq1 * dq2 + m22 * dq2 * dq2)
    v = k.g1 * np.sin(q1) + k.g2 * np.sin(q1 + q2)
    if np.ndim(t) == 0:
        return float(t), float(v)
    return t, v
