"""Fixed-step integrators over the closed-form dynamics.

A *stepper* advances the state (θ1, θ2, θ̇1, θ̇2) by one step of length ``dt`` under a
torque (τ1, τ2) held constant over the step (zero-order hold), the joints' own torque
(damping −b θ̇, Coulomb friction, stops: :mod:`~twor_sim.model.joint_loads`) added to it
at every stage:

    step(q1, q2, dq1, dq2, tau1, tau2) -> (q1, q2, dq1, dq2)

Each scheme is written once, on floats: :func:`rk4` takes its constants as arguments, so
the batch kernel (``twor_sim.gym._numba``) compiles this very function; :func:`make_stepper`
binds them for one arm, and on numpy arrays (``backend`` ARRAY) steps each element.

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

    Its energy error stays bounded with no trend. (The "semi-implicit Euler" in (θ, θ̇)
    is *not* symplectic for this arm, because M depends on θ, and drifts.)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import partial

import numpy as np

from ..validation import InvalidValue, one_of, real_number, real_pair
from .dynamics import SCALAR, ArmParams, Backend, accel, constants, make_canonical
from .joint_loads import JointLoads, friction_and_stops

__all__ = ["INTEGRATORS", "make_stepper", "run_steps", "rk4"]

Stepper = Callable[..., tuple]

#: Fixed-point tolerance of the implicit symplectic step, relative to |v| + 1.
_FIXED_POINT_TOL = 4e-16
#: Most fixed-point iterations of the implicit symplectic step.
_FIXED_POINT_MAX_ITER = 60


def rk4(k, j, h, n, q1, q2, dq1, dq2, tau1, tau2):
    """``n`` classic RK4 steps of length ``h`` in (θ, θ̇) over
    :func:`~twor_sim.model.dynamics.accel` (``k``, ``j``: its constants). Stages k1..k4 of θ̇ are dq,
    w, x, y; of θ̈ a, c, e, f."""
    h2, h6 = 0.5 * h, h / 6.0
    for _ in range(n):
        a1, a2 = accel(k, j, q1, q2, dq1, dq2, tau1, tau2)
        w1, w2 = dq1 + h2 * a1, dq2 + h2 * a2
        c1, c2 = accel(k, j, q1 + h2 * dq1, q2 + h2 * dq2, w1, w2, tau1, tau2)
        x1, x2 = dq1 + h2 * c1, dq2 + h2 * c2
        e1, e2 = accel(k, j, q1 + h2 * w1, q2 + h2 * w2, x1, x2, tau1, tau2)
        y1, y2 = dq1 + h * e1, dq2 + h * e2
        f1, f2 = accel(k, j, q1 + h * x1, q2 + h * x2, y1, y2, tau1, tau2)
        q1, q2, dq1, dq2 = (
            q1 + h6 * (dq1 + 2.0 * (w1 + x1) + y1),
            q2 + h6 * (dq2 + 2.0 * (w2 + x2) + y2),
            dq1 + h6 * (a1 + 2.0 * (c1 + e1) + f1),
            dq2 + h6 * (a2 + 2.0 * (c2 + e2) + f2),
        )
    return q1, q2, dq1, dq2


def _rk4(params: ArmParams, dt: float, joints: JointLoads) -> Stepper:
    """:func:`rk4` with the arm's constants bound; ``step.run(n, ...)`` runs ``n`` steps
    in one call (what the simulator calls)."""
    run = partial(rk4, constants(params, joints), joints.constants(), dt)

    def step(q1, q2, dq1, dq2, tau1, tau2):
        return run(1, q1, q2, dq1, dq2, tau1, tau2)

    step.run = run
    return step


def run_steps(step: Stepper) -> Callable[..., tuple]:
    """``run(n, q1, q2, dq1, dq2, tau1, tau2)``: ``n`` steps of ``step`` (its own loop
    where it has one, :func:`rk4`'s)."""
    run = getattr(step, "run", None)
    if run is not None:
        return run

    def repeat(n, q1, q2, dq1, dq2, tau1, tau2):
        s = (q1, q2, dq1, dq2)
        for _ in range(n):
            s = step(*s, tau1, tau2)
        return s

    return repeat


def _elementwise(step: Stepper) -> Stepper:
    """``step`` on numpy arrays (N,) (scalars broadcast): each arm through the floats."""

    def batch(*state_and_torque):
        columns = [x.tolist() for x in np.broadcast_arrays(*(np.asarray(v, dtype=float)
                                                             for v in state_and_torque))]
        rows = [step(*x) for x in zip(*columns)]
        return tuple(np.array(c, dtype=float) for c in zip(*rows))

    return batch


def _symplectic_euler(params: ArmParams, dt: float, joints: JointLoads) -> Stepper:
    mass, force = make_canonical(params, SCALAR)
    b1, b2 = joints.damping
    loaded, j = joints.has_friction or joints.has_limits, joints.constants()

    def step(q1, q2, dq1, dq2, tau1, tau2):
        m11, m12, m22 = mass(q2)
        det = m11 * m22 - m12 * m12
        p1 = m11 * dq1 + m12 * dq2  # the momentum p = M(θ) θ̇ ...
        p2 = m12 * dq1 + m22 * dq2
        w1, w2 = dq1, dq2  # ... and the implicit stage's velocity w, from θ̇
        for _ in range(_FIXED_POINT_MAX_ITER):
            f1, f2 = force(q1, q2, w1, w2)
            u1, u2 = tau1 - b1 * w1, tau2 - b2 * w2  # damping, friction, stops at (θ, w)
            if loaded:
                u1, u2 = friction_and_stops(j, q1, q2, w1, w2, u1, u2)
            p1_next = p1 + dt * (u1 + f1)
            p2_next = p2 + dt * (u2 + f2)
            n1 = (m22 * p1_next - m12 * p2_next) / det
            n2 = (m11 * p2_next - m12 * p1_next) / det
            done = abs(n1 - w1) + abs(n2 - w2) <= _FIXED_POINT_TOL * (1.0 + abs(n1) + abs(n2))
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
    if joints is None:
        joints = JointLoads(damping=damping)
    elif damping != (0.0, 0.0):
        raise InvalidValue("damping", "must be left at 0 when joints are given (they carry it)")
    step = INTEGRATORS[name](params, dt, joints)
    return step if backend is SCALAR else _elementwise(step)
