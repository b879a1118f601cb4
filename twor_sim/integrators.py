"""Fixed-step integrators over the closed-form dynamics.

A *stepper* advances the state (θ1, θ2, θ̇1, θ̇2) by one step of length ``dt`` under a
torque (τ1, τ2) held constant over the step (zero-order hold), with optional viscous
joint damping τ_d = −b θ̇ added to it:

    step(q1, q2, dq1, dq2, t1, t2) -> (q1, q2, dq1, dq2)

The same code runs on floats (one arm, :data:`~twor_sim.dynamics.SCALAR`, the fast
path) and on numpy arrays of shape (N,) (a batch of N arms,
:data:`~twor_sim.dynamics.ARRAY`).

Schemes (names are the values of the simulator's ``integrator`` parameter):

``rk4``
    Classic 4th-order Runge–Kutta in (θ, θ̇). Global error O(dt⁴); with τ = 0 and no
    damping the energy error at dt = 1 ms is ~1e-10 J over 10 s, but it is not
    symplectic and drifts slowly over very long runs.
``symplectic_euler``
    Symplectic Euler in canonical coordinates (θ, p = M(θ)θ̇), first order, implicit in
    p (solved by fixed-point iteration to round-off):

        p⁺ = p + dt (τ − b v⁺ − ∂H/∂θ(θ, v⁺)),   v⁺ = M(θ)⁻¹ p⁺
        θ⁺ = θ + dt v⁺,                          θ̇⁺ = M(θ⁺)⁻¹ p⁺

    Its energy error stays bounded with no trend for as long as you run it. (The
    "semi-implicit Euler" v += a dt; q += v dt in (θ, θ̇) is *not* symplectic for this
    arm, because M depends on θ, and drifts.)
"""

from __future__ import annotations

from typing import Callable, Sequence

from .dynamics import SCALAR, ArmParams, Backend, make_accel, make_canonical

__all__ = ["INTEGRATORS", "make_stepper"]

Stepper = Callable[..., tuple]

#: Fixed-point tolerance of the implicit symplectic step, relative to |v| + 1.
_FIXED_POINT_TOL = 4e-16
_FIXED_POINT_MAX_ITER = 60


def _rk4(p: ArmParams, dt: float, damping: Sequence[float], bk: Backend) -> Stepper:
    accel = make_accel(p, bk)
    b1, b2 = float(damping[0]), float(damping[1])
    h, h2, h6 = dt, 0.5 * dt, dt / 6.0

    def step(q1, q2, v1, v2, t1, t2):
        a1, a2 = accel(q1, q2, v1, v2, t1 - b1 * v1, t2 - b2 * v2)
        w1, w2 = v1 + h2 * a1, v2 + h2 * a2
        c1, c2 = accel(q1 + h2 * v1, q2 + h2 * v2, w1, w2, t1 - b1 * w1, t2 - b2 * w2)
        x1, x2 = v1 + h2 * c1, v2 + h2 * c2
        e1, e2 = accel(q1 + h2 * w1, q2 + h2 * w2, x1, x2, t1 - b1 * x1, t2 - b2 * x2)
        y1, y2 = v1 + h * e1, v2 + h * e2
        f1, f2 = accel(q1 + h * x1, q2 + h * x2, y1, y2, t1 - b1 * y1, t2 - b2 * y2)
        return (
            q1 + h6 * (v1 + 2.0 * (w1 + x1) + y1),
            q2 + h6 * (v2 + 2.0 * (w2 + x2) + y2),
            v1 + h6 * (a1 + 2.0 * (c1 + e1) + f1),
            v2 + h6 * (a2 + 2.0 * (c2 + e2) + f2),
        )

    return step


def _symplectic_euler(p: ArmParams, dt: float, damping: Sequence[float], bk: Backend) -> Stepper:
    mass, force = make_canonical(p, bk)
    b1, b2 = float(damping[0]), float(damping[1])
    amax = bk.amax

    def step(q1, q2, v1, v2, t1, t2):
        m11, m12, m22 = mass(q2)
        det = m11 * m22 - m12 * m12
        p1 = m11 * v1 + m12 * v2
        p2 = m12 * v1 + m22 * v2
        w1, w2 = v1, v2
        for _ in range(_FIXED_POINT_MAX_ITER):
            f1, f2 = force(q1, q2, w1, w2)
            P1 = p1 + dt * (t1 - b1 * w1 + f1)
            P2 = p2 + dt * (t2 - b2 * w2 + f2)
            n1 = (m22 * P1 - m12 * P2) / det
            n2 = (m11 * P2 - m12 * P1) / det
            done = amax(n1 - w1) + amax(n2 - w2) <= _FIXED_POINT_TOL * (1.0 + amax(n1) + amax(n2))
            w1, w2 = n1, n2
            if done:
                break
        q1n, q2n = q1 + dt * w1, q2 + dt * w2
        m11, m12, m22 = mass(q2n)
        det = m11 * m22 - m12 * m12
        return q1n, q2n, (m22 * P1 - m12 * P2) / det, (m11 * P2 - m12 * P1) / det

    return step


INTEGRATORS = {"rk4": _rk4, "symplectic_euler": _symplectic_euler}


def make_stepper(
    name: str,
    p: ArmParams,
    dt: float,
    damping: Sequence[float] = (0.0, 0.0),
    bk: Backend = SCALAR,
) -> Stepper:
    """A one-step function of scheme ``name`` (see :data:`INTEGRATORS`) for step ``dt``.

    >>> step = make_stepper("rk4", ArmParams(1.0, 1.0, 1.0, 1.0, g=0.0), 0.001)
    >>> step(0.0, 0.0, 1.0, 0.0, 0.0, 0.0)[0]  # free spin, no gravity: θ1 += ω dt
    0.001
    """
    if name not in INTEGRATORS:
        raise ValueError(f"unknown integrator {name!r}; choose one of {', '.join(INTEGRATORS)}")
    if not dt > 0.0 or dt != dt or dt == float("inf"):
        raise ValueError(f"dt must be finite and > 0 (got {dt})")
    if len(damping) != 2 or any(not (b >= 0.0) or b == float("inf") for b in damping):
        raise ValueError(f"damping must be two finite values >= 0 (got {list(damping)})")
    return INTEGRATORS[name](p, float(dt), damping, bk)
