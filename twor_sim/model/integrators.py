"""Fixed-step integrators over the closed-form dynamics.

A *stepper* advances the state (θ1, θ2, θ̇1, θ̇2) by one step of length ``dt`` under a
torque (τ1, τ2) held constant over the step (zero-order hold), with the joints' own torque
added to it at every stage: viscous damping −b θ̇ and, with a
:class:`~twor_sim.model.joint_loads.JointLoads`, Coulomb friction and joint stops
(:mod:`twor_sim.model.joint_loads`):

    step(q1, q2, dq1, dq2, tau1, tau2) -> (q1, q2, dq1, dq2)

The same code runs on floats (one arm, :data:`~twor_sim.model.dynamics.SCALAR`, the fast
path) and on numpy arrays of shape (N,) (a batch of N arms,
:data:`~twor_sim.model.dynamics.ARRAY`).

Schemes (names are the values of the simulator's ``integrator`` parameter):

``rk4``
    Classic 4th-order Runge–Kutta in (θ, θ̇). Global error O(dt⁴); with τ = 0 and no
    damping the energy error at dt = 1 ms is ~1e-10 J over 10 s, but it is not
    symplectic and drifts slowly over very long runs.
``symplectic_euler``
    Symplectic Euler in canonical coordinates (θ, p = M(θ)θ̇), first order, implicit in
    p (solved by fixed-point iteration to round-off):

        p⁺ = p + dt (τ − b w − ∂H/∂θ(θ, w)),   w = M(θ)⁻¹ p⁺
        θ⁺ = θ + dt w,                         θ̇⁺ = M(θ⁺)⁻¹ p⁺

    (In the code: ``p1, p2`` the momentum p, ``w1, w2`` the velocity w of the implicit
    stage; ``params`` is always the arm's :class:`~twor_sim.model.dynamics.ArmParams`.)

    Its energy error stays bounded with no trend for as long as you run it. (The
    "semi-implicit Euler" v += a dt; q += v dt in (θ, θ̇) is *not* symplectic for this
    arm, because M depends on θ, and drifts.)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from ..validation import InvalidValue, one_of, real_number, real_pair
from .dynamics import SCALAR, ArmParams, Backend, coefficients, make_accel, make_canonical
from .joint_loads import JointLoads, make_joint_torque

__all__ = ["INTEGRATORS", "make_stepper", "run_steps"]

Stepper = Callable[..., tuple]

#: Fixed-point tolerance of the implicit symplectic step, relative to |v| + 1.
_FIXED_POINT_TOL = 4e-16
#: Most fixed-point iterations of the implicit symplectic step.
_FIXED_POINT_MAX_ITER = 60


def _rk4(params: ArmParams, dt: float, damping: tuple[float, float], backend: Backend) -> Stepper:
    """RK4 over :func:`~twor_sim.model.dynamics.make_accel`; on floats the fused form
    (:func:`_rk4_fused`), which gives the same floats."""
    if backend is SCALAR:
        return _rk4_fused(params, dt, damping)
    return _rk4_staged(params, dt, damping, backend)


def _rk4_staged(params: ArmParams, dt: float, damping: tuple[float, float], backend: Backend) -> Stepper:
    accel = make_accel(params, backend)
    b1, b2 = damping
    h, h2, h6 = dt, 0.5 * dt, dt / 6.0

    def step(q1, q2, dq1, dq2, tau1, tau2):
        # Stages k1..k4 of θ̇ are dq, w, x, y; of θ̈ they are a, c, e, f.
        a1, a2 = accel(q1, q2, dq1, dq2, tau1 - b1 * dq1, tau2 - b2 * dq2)
        w1, w2 = dq1 + h2 * a1, dq2 + h2 * a2
        c1, c2 = accel(q1 + h2 * dq1, q2 + h2 * dq2, w1, w2, tau1 - b1 * w1, tau2 - b2 * w2)
        x1, x2 = dq1 + h2 * c1, dq2 + h2 * c2
        e1, e2 = accel(q1 + h2 * w1, q2 + h2 * w2, x1, x2, tau1 - b1 * x1, tau2 - b2 * x2)
        y1, y2 = dq1 + h * e1, dq2 + h * e2
        f1, f2 = accel(q1 + h * x1, q2 + h * x2, y1, y2, tau1 - b1 * y1, tau2 - b2 * y2)
        return (
            q1 + h6 * (dq1 + 2.0 * (w1 + x1) + y1),
            q2 + h6 * (dq2 + 2.0 * (w2 + x2) + y2),
            dq1 + h6 * (a1 + 2.0 * (c1 + e1) + f1),
            dq2 + h6 * (a2 + 2.0 * (c2 + e2) + f2),
        )

    return step


def _rk4_fused(params: ArmParams, dt: float, damping: tuple[float, float]) -> Stepper:
    """:func:`_rk4_staged` on floats with ``accel`` written out in each stage and the steps
    looped inside one call: ``step.run(n, q1, q2, dq1, dq2, tau1, tau2)`` runs ``n`` steps
    (what the simulator calls: it saves the calls of the staged step and of ``accel``). The
    same operations in the same order, so the same floats, bit for bit (test_integrators
    holds the two to each other); the stages' names as in :func:`_rk4_staged`, and in each
    stage, as in ``make_accel``: the
    stage's torque ``t``, ``M`` (``m11``, ``m12``, d), ``r`` = τ − Cθ̇ − G, θ̈ = M⁻¹ r."""
    a, b, d, g1, g2 = coefficients(params)
    b1, b2 = damping
    h, h2, h6 = dt, 0.5 * dt, dt / 6.0
    cos, sin = math.cos, math.sin

    def run(n, q1, q2, dq1, dq2, tau1, tau2):
        for _ in range(n):
            t1, t2 = tau1 - b1 * dq1, tau2 - b2 * dq2  # k1 at (q, dq)
            c2, bs2, g2c12 = cos(q2), b * sin(q2), g2 * cos(q1 + q2)
            m12, m11 = d + b * c2, a + 2.0 * b * c2
            r1 = t1 + bs2 * (2.0 * dq1 * dq2 + dq2 * dq2) - g1 * cos(q1) - g2c12
            r2 = t2 - bs2 * dq1 * dq1 - g2c12
            det = m11 * d - m12 * m12
            a1, a2 = (d * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det
            w1, w2 = dq1 + h2 * a1, dq2 + h2 * a2

            p1, p2 = q1 + h2 * dq1, q2 + h2 * dq2  # k2 at (q + h/2 dq, w)
            t1, t2 = tau1 - b1 * w1, tau2 - b2 * w2
            c2, bs2, g2c12 = cos(p2), b * sin(p2), g2 * cos(p1 + p2)
            m12, m11 = d + b * c2, a + 2.0 * b * c2
            r1 = t1 + bs2 * (2.0 * w1 * w2 + w2 * w2) - g1 * cos(p1) - g2c12
            r2 = t2 - bs2 * w1 * w1 - g2c12
            det = m11 * d - m12 * m12
            k1, k2 = (d * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det  # (c1, c2 in _rk4_staged)
            x1, x2 = dq1 + h2 * k1, dq2 + h2 * k2

            p1, p2 = q1 + h2 * w1, q2 + h2 * w2  # k3 at (q + h/2 w, x)
            t1, t2 = tau1 - b1 * x1, tau2 - b2 * x2
            c2, bs2, g2c12 = cos(p2), b * sin(p2), g2 * cos(p1 + p2)
            m12, m11 = d + b * c2, a + 2.0 * b * c2
            r1 = t1 + bs2 * (2.0 * x1 * x2 + x2 * x2) - g1 * cos(p1) - g2c12
            r2 = t2 - bs2 * x1 * x1 - g2c12
            det = m11 * d - m12 * m12
            e1, e2 = (d * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det
            y1, y2 = dq1 + h * e1, dq2 + h * e2

            p1, p2 = q1 + h * x1, q2 + h * x2  # k4 at (q + h x, y)
            t1, t2 = tau1 - b1 * y1, tau2 - b2 * y2
            c2, bs2, g2c12 = cos(p2), b * sin(p2), g2 * cos(p1 + p2)
            m12, m11 = d + b * c2, a + 2.0 * b * c2
            r1 = t1 + bs2 * (2.0 * y1 * y2 + y2 * y2) - g1 * cos(p1) - g2c12
            r2 = t2 - bs2 * y1 * y1 - g2c12
            det = m11 * d - m12 * m12
            f1, f2 = (d * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det

            q1, q2, dq1, dq2 = (
                q1 + h6 * (dq1 + 2.0 * (w1 + x1) + y1),
                q2 + h6 * (dq2 + 2.0 * (w2 + x2) + y2),
                dq1 + h6 * (a1 + 2.0 * (k1 + e1) + f1),
                dq2 + h6 * (a2 + 2.0 * (k2 + e2) + f2),
            )
        return q1, q2, dq1, dq2

    def step(q1, q2, dq1, dq2, tau1, tau2):
        return run(1, q1, q2, dq1, dq2, tau1, tau2)

    step.run = run
    return step


def run_steps(step: Stepper) -> Callable[..., tuple]:
    """``run(n, q1, q2, dq1, dq2, tau1, tau2)``: ``n`` steps of ``step`` (its own fused
    loop where it has one, :func:`_rk4_fused`)."""
    run = getattr(step, "run", None)
    if run is not None:
        return run

    def repeat(n, q1, q2, dq1, dq2, tau1, tau2):
        s = (q1, q2, dq1, dq2)
        for _ in range(n):
            s = step(*s, tau1, tau2)
        return s

    return repeat


def _rk4_loaded(params: ArmParams, dt: float, loads: JointLoads, backend: Backend) -> Stepper:
    """RK4 with friction and stops, the joint torque evaluated at every stage's state. On
    floats it is fused into each stage by hand (a stop's spring-damper is called only when
    a joint is past it); on arrays it goes through
    :func:`~twor_sim.model.joint_loads.make_joint_torque`."""
    if backend is not SCALAR:
        return _rk4_loaded_arrays(params, dt, loads, backend)
    accel = make_accel(params, backend)
    h, h2, h6 = dt, 0.5 * dt, dt / 6.0
    b1, b2 = loads.damping
    f1, f2 = loads.coulomb_friction
    ivs = 1.0 / loads.friction_velocity
    lo1, hi1, lo2, hi2 = loads.position_limits
    stop = make_joint_torque(JointLoads(position_limits=loads.position_limits,
                                        limit_stiffness=loads.limit_stiffness,
                                        limit_damping=loads.limit_damping), backend)
    tanh = math.tanh

    def step(q1, q2, dq1, dq2, tau1, tau2):
        # As _rk4. Each stage: u = τ − b v − Fc tanh(v / v_s) (+ the stop's torque), then θ̈.
        u1 = tau1 - b1 * dq1 - f1 * tanh(dq1 * ivs)
        u2 = tau2 - b2 * dq2 - f2 * tanh(dq2 * ivs)
        if not (lo1 <= q1 <= hi1 and lo2 <= q2 <= hi2):
            s1, s2 = stop(q1, q2, dq1, dq2)
            u1, u2 = u1 + s1, u2 + s2
        a1, a2 = accel(q1, q2, dq1, dq2, u1, u2)

        w1, w2 = dq1 + h2 * a1, dq2 + h2 * a2
        r1, r2 = q1 + h2 * dq1, q2 + h2 * dq2
        u1 = tau1 - b1 * w1 - f1 * tanh(w1 * ivs)
        u2 = tau2 - b2 * w2 - f2 * tanh(w2 * ivs)
        if not (lo1 <= r1 <= hi1 and lo2 <= r2 <= hi2):
            s1, s2 = stop(r1, r2, w1, w2)
            u1, u2 = u1 + s1, u2 + s2
        c1, c2 = accel(r1, r2, w1, w2, u1, u2)

        x1, x2 = dq1 + h2 * c1, dq2 + h2 * c2
        r1, r2 = q1 + h2 * w1, q2 + h2 * w2
        u1 = tau1 - b1 * x1 - f1 * tanh(x1 * ivs)
        u2 = tau2 - b2 * x2 - f2 * tanh(x2 * ivs)
        if not (lo1 <= r1 <= hi1 and lo2 <= r2 <= hi2):
            s1, s2 = stop(r1, r2, x1, x2)
            u1, u2 = u1 + s1, u2 + s2
        e1, e2 = accel(r1, r2, x1, x2, u1, u2)

        y1, y2 = dq1 + h * e1, dq2 + h * e2
        r1, r2 = q1 + h * x1, q2 + h * x2
        u1 = tau1 - b1 * y1 - f1 * tanh(y1 * ivs)
        u2 = tau2 - b2 * y2 - f2 * tanh(y2 * ivs)
        if not (lo1 <= r1 <= hi1 and lo2 <= r2 <= hi2):
            s1, s2 = stop(r1, r2, y1, y2)
            u1, u2 = u1 + s1, u2 + s2
        g1, g2 = accel(r1, r2, y1, y2, u1, u2)
        return (
            q1 + h6 * (dq1 + 2.0 * (w1 + x1) + y1),
            q2 + h6 * (dq2 + 2.0 * (w2 + x2) + y2),
            dq1 + h6 * (a1 + 2.0 * (c1 + e1) + g1),
            dq2 + h6 * (a2 + 2.0 * (c2 + e2) + g2),
        )

    return step


def _rk4_loaded_arrays(params: ArmParams, dt: float, loads: JointLoads, backend: Backend) -> Stepper:
    accel = make_accel(params, backend)
    joint = make_joint_torque(loads, backend)
    h, h2, h6 = dt, 0.5 * dt, dt / 6.0

    def stage(q1, q2, v1, v2, tau1, tau2):
        j1, j2 = joint(q1, q2, v1, v2)
        return accel(q1, q2, v1, v2, tau1 + j1, tau2 + j2)

    def step(q1, q2, dq1, dq2, tau1, tau2):
        a1, a2 = stage(q1, q2, dq1, dq2, tau1, tau2)
        w1, w2 = dq1 + h2 * a1, dq2 + h2 * a2
        c1, c2 = stage(q1 + h2 * dq1, q2 + h2 * dq2, w1, w2, tau1, tau2)
        x1, x2 = dq1 + h2 * c1, dq2 + h2 * c2
        e1, e2 = stage(q1 + h2 * w1, q2 + h2 * w2, x1, x2, tau1, tau2)
        y1, y2 = dq1 + h * e1, dq2 + h * e2
        g1, g2 = stage(q1 + h * x1, q2 + h * x2, y1, y2, tau1, tau2)
        return (
            q1 + h6 * (dq1 + 2.0 * (w1 + x1) + y1),
            q2 + h6 * (dq2 + 2.0 * (w2 + x2) + y2),
            dq1 + h6 * (a1 + 2.0 * (c1 + e1) + g1),
            dq2 + h6 * (a2 + 2.0 * (c2 + e2) + g2),
        )

    return step


def _symplectic_euler(params: ArmParams, dt: float, damping: tuple[float, float],
                      backend: Backend, loads: JointLoads | None = None) -> Stepper:
    mass, force = make_canonical(params, backend)
    b1, b2 = damping
    amax = backend.amax
    joint = None if loads is None else make_joint_torque(loads, backend)  # (it carries the damping)

    def step(q1, q2, dq1, dq2, tau1, tau2):
        m11, m12, m22 = mass(q2)
        det = m11 * m22 - m12 * m12
        p1 = m11 * dq1 + m12 * dq2  # the momentum p = M(θ) θ̇ ...
        p2 = m12 * dq1 + m22 * dq2
        w1, w2 = dq1, dq2  # ... and the implicit stage's velocity w, from θ̇
        for _ in range(_FIXED_POINT_MAX_ITER):
            f1, f2 = force(q1, q2, w1, w2)
            if joint is None:
                p1_next = p1 + dt * (tau1 - b1 * w1 + f1)
                p2_next = p2 + dt * (tau2 - b2 * w2 + f2)
            else:  # friction and stops at (θ, w), as the damping
                j1, j2 = joint(q1, q2, w1, w2)
                p1_next = p1 + dt * (tau1 + j1 + f1)
                p2_next = p2 + dt * (tau2 + j2 + f2)
            n1 = (m22 * p1_next - m12 * p2_next) / det
            n2 = (m11 * p2_next - m12 * p1_next) / det
            done = amax(n1 - w1) + amax(n2 - w2) <= _FIXED_POINT_TOL * (1.0 + amax(n1) + amax(n2))
            w1, w2 = n1, n2
            if done:
                break
        q1_next, q2_next = q1 + dt * w1, q2 + dt * w2
        m11, m12, m22 = mass(q2_next)
        det = m11 * m22 - m12 * m12
        return (q1_next, q2_next, (m22 * p1_next - m12 * p2_next) / det,
                (m11 * p2_next - m12 * p1_next) / det)

    return step


#: The schemes by name (the simulator's ``integrator`` values): ``name -> factory``.
INTEGRATORS = {"rk4": _rk4, "symplectic_euler": _symplectic_euler}


def make_stepper(
    name: str,
    params: ArmParams,
    dt: float,
    damping: Sequence[float] = (0.0, 0.0),
    backend: Backend = SCALAR,
    joints: JointLoads | None = None,
) -> Stepper:
    """A one-step function of scheme ``name`` (see :data:`INTEGRATORS`) for step ``dt``
    (s, finite and > 0) with viscous ``damping`` b1, b2 (N·m·s/rad, finite and >= 0), or
    with ``joints`` (a :class:`~twor_sim.model.joint_loads.JointLoads`, which carries its own
    damping, friction and stops; ``damping`` must then be left at 0).
    Bad arguments raise :class:`~twor_sim.validation.InvalidValue` naming them.
    The ideal arm (no friction, no finite stop) takes the plain hot path whichever way
    it is given.

    >>> step = make_stepper("rk4", ArmParams(1.0, 1.0, 1.0, 1.0, g=0.0), 0.001)
    >>> step(0.0, 0.0, 1.0, 0.0, 0.0, 0.0)[0]  # free spin, no gravity: θ1 += ω dt
    0.001
    >>> make_stepper("euler", ArmParams(1.0, 1.0, 1.0, 1.0), 0.001)
    Traceback (most recent call last):
    ...
    twor_sim.validation.InvalidValue: integrator must be one of rk4, symplectic_euler (got 'euler')
    """
    one_of("integrator", name, INTEGRATORS)
    dt = real_number("dt", dt, minimum=0.0, strict=True)
    damping = real_pair("damping", damping, nonnegative=True)
    if joints is not None:
        if damping != (0.0, 0.0):
            raise InvalidValue("damping", "must be left at 0 when joints are given (they carry it)")
        damping = joints.damping
        if joints.has_friction or joints.has_limits:
            if name == "rk4":
                return _rk4_loaded(params, dt, joints, backend)
            return _symplectic_euler(params, dt, damping, backend, joints)
    return INTEGRATORS[name](params, dt, damping, backend)
