"""Independent oracles for the 2R arm's dynamics, used by the core tests.

Neither oracle reads a formula from :mod:`twor_sim.model.dynamics`; both start from the physics
as Modern Robotics ch. 8 states it (point masses at the link ends, gravity along −y of
the base frame):

* :class:`SympyArm` — a symbolic Euler–Lagrange derivation. Only the *positions* of the
  two masses are written by hand; velocities come from the chain rule, T and V from the
  positions, and τ = d/dt(∂L/∂θ̇) − ∂L/∂θ is formed by sympy. M, Cθ̇, G, the Christoffel
  matrix C(θ, θ̇) and Ṁ are then read off that τ, and the forward dynamics is sympy's
  own LU solve of M θ̈ = τ − h. Everything is lambdified once (lazily, cached).
* :class:`PinocchioArm` — the arm built as a ``pinocchio.Model`` in code: two revolute-Z
  joints, massless links, a point mass (``pinocchio.Inertia`` with mass m, lever at the
  link end, zero rotational inertia) on each, gravity (0, −g, 0). CRBA, RNEA, ABA,
  nonLinearEffects and computeGeneralizedGravity are Pinocchio's recursive algorithms.

Plus :func:`rk4_reference`, a textbook RK4 loop over any acceleration function, for
reference trajectories, and :func:`boundary_polynomial`, the interpolating polynomial of
given boundary conditions (trajectory segments), found by a linear solve.

The oracles take one state at a time (shape (2,)); :func:`each` maps them over a batch.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np

__all__ = ["SympyArm", "PinocchioArm", "sympy_arm", "each", "rk4_reference", "params_tuple",
           "boundary_polynomial"]


def params_tuple(p) -> tuple[float, float, float, float, float]:
    """(m1, m2, l1, l2, g) of an ArmParams-like object."""
    return (p.m1, p.m2, p.l1, p.l2, p.g)


def each(fn: Callable, *arrays) -> np.ndarray:
    """Apply a single-state oracle ``fn`` row by row to batches of shape (N, 2)."""
    arrays = [np.asarray(a, dtype=float) for a in arrays]
    if arrays[0].ndim == 1:
        return np.asarray(fn(*arrays))
    return np.stack([np.asarray(fn(*row)) for row in zip(*arrays)])


# ------------------------------------------------------------------------------ sympy


class SympyArm:
    """Euler–Lagrange derivation of the 2R arm from T and V (see module docstring)."""

    def __init__(self) -> None:
        import sympy as sp

        self.sp = sp
        q1, q2, dq1, dq2, ddq1, ddq2, t1, t2 = sp.symbols("q1 q2 dq1 dq2 ddq1 ddq2 t1 t2", real=True)
        m1, m2, l1, l2 = sp.symbols("m1 m2 l1 l2", positive=True)
        g = sp.Symbol("g", real=True)
        q = sp.Matrix([q1, q2])
        dq = sp.Matrix([dq1, dq2])
        ddq = sp.Matrix([ddq1, ddq2])
        self.q, self.dq, self.ddq = q, dq, ddq
        params = (m1, m2, l1, l2, g)

        # The only hand-written physics: where the point masses are.
        r1 = sp.Matrix([l1 * sp.cos(q1), l1 * sp.sin(q1)])
        r2 = r1 + sp.Matrix([l2 * sp.cos(q1 + q2), l2 * sp.sin(q1 + q2)])
        v1 = r1.jacobian(q) * dq  # chain rule: d/dt r(θ(t)) = ∂r/∂θ θ̇
        v2 = r2.jacobian(q) * dq
        T = sp.Rational(1, 2) * (m1 * v1.dot(v1) + m2 * v2.dot(v2))
        V = g * (m1 * r1[1] + m2 * r2[1])  # gravity along −y; V = 0 at base height
        L = T - V

        def ddt(expr):
            """Total time derivative of expr(θ, θ̇) along a trajectory."""
            return sum(sp.diff(expr, q[j]) * dq[j] + sp.diff(expr, dq[j]) * ddq[j] for j in range(2))

        tau = sp.Matrix([sp.expand(ddt(sp.diff(L, dq[i])) - sp.diff(L, q[i])) for i in range(2)])
        M = sp.simplify(tau.jacobian(ddq))
        zero_dq = {dq1: 0, dq2: 0, ddq1: 0, ddq2: 0}
        G = sp.simplify(tau.subs(zero_dq))
        h = sp.simplify(tau.subs({ddq1: 0, ddq2: 0}))
        Cdq = sp.simplify(h - G)
        # Christoffel symbols of the first kind: C_ij = Σ_k ½(∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i) θ̇_k
        C = sp.Matrix(2, 2, lambda i, j: sp.simplify(sum(
            sp.Rational(1, 2) * (sp.diff(M[i, j], q[k]) + sp.diff(M[i, k], q[j]) - sp.diff(M[j, k], q[i]))
            * dq[k]
            for k in range(2))))
        Mdot = sp.simplify(sum((sp.diff(M, q[k]) * dq[k] for k in range(2)), sp.zeros(2, 2)))
        tvec = sp.Matrix([t1, t2])
        ddq_fd = M.LUsolve(tvec - h)

        self.sym = dict(T=T, V=V, tau=tau, M=M, G=G, h=h, Cdq=Cdq, C=C, Mdot=Mdot, ddq=ddq_fd,
                        params=params, t=tvec)
        state = (q1, q2, dq1, dq2)
        lam = functools.partial(sp.lambdify, modules="math", cse=True)
        # Lambdified to plain lists (math module): matrices as nested lists, vectors flat.
        self._M = lam((q1, q2, *params), M.tolist())
        self._G = lam((q1, q2, *params), list(G))
        self._Cdq = lam((*state, *params), list(Cdq))
        self._tau = lam((*state, ddq1, ddq2, *params), list(tau))
        self._T = lam((*state, *params), T)
        self._V = lam((q1, q2, *params), V)
        self._C = lam((*state, *params), C.tolist())
        self._Mdot = lam((*state, *params), Mdot.tolist())
        self._ddq = lam((*state, t1, t2, *params), list(ddq_fd))

    # Single states: q, dq, ... of shape (2,), p an ArmParams.
    def mass_matrix(self, q, p) -> np.ndarray:
        return np.array(self._M(*q, *params_tuple(p)), dtype=float)

    def gravity(self, q, p) -> np.ndarray:
        return np.array(self._G(*q, *params_tuple(p)), dtype=float)

    def coriolis(self, q, dq, p) -> np.ndarray:
        return np.array(self._Cdq(*q, *dq, *params_tuple(p)), dtype=float)

    def inverse_dynamics(self, q, dq, ddq, p) -> np.ndarray:
        return np.array(self._tau(*q, *dq, *ddq, *params_tuple(p)), dtype=float)

    def forward_dynamics(self, q, dq, tau, p) -> np.ndarray:
        return np.array(self._ddq(*q, *dq, *tau, *params_tuple(p)), dtype=float)

    def energy(self, q, dq, p) -> tuple[float, float]:
        return float(self._T(*q, *dq, *params_tuple(p))), float(self._V(*q, *params_tuple(p)))

    def christoffel_matrix(self, q, dq, p) -> np.ndarray:
        """C(θ, θ̇) built from Christoffel symbols of M, shape (2, 2)."""
        return np.array(self._C(*q, *dq, *params_tuple(p)), dtype=float)

    def mass_matrix_dot(self, q, dq, p) -> np.ndarray:
        """Ṁ = Σ_k ∂M/∂θ_k θ̇_k, shape (2, 2)."""
        return np.array(self._Mdot(*q, *dq, *params_tuple(p)), dtype=float)

    def accel(self, p) -> Callable:
        """``accel(q1, q2, dq1, dq2, t1, t2) -> (ddq1, ddq2)`` on floats, parameters bound."""
        f, pt = self._ddq, params_tuple(p)

        def accel(q1, q2, dq1, dq2, t1, t2):
            a1, a2 = f(q1, q2, dq1, dq2, t1, t2, *pt)
            return a1, a2

        return accel


@functools.lru_cache(maxsize=1)
def sympy_arm() -> SympyArm:
    """The (cached) symbolic oracle; deriving it takes about a second."""
    return SympyArm()


# -------------------------------------------------------------------------- pinocchio


class PinocchioArm:
    """The 2R arm as a Pinocchio model (two revolute-Z joints, point masses)."""

    def __init__(self, p) -> None:
        import pinocchio as pin

        from bench.models import pinocchio_arm  # the one Pinocchio model of the arm (bench uses it too)

        self.pin = pin
        # Point masses: mass m at the link end, zero rotational inertia about the centre
        # of mass (Pinocchio accepts it; the joint-space inertia stays m L² > 0).
        self.model, self.data = pinocchio_arm(p)

    @staticmethod
    def _v(x) -> np.ndarray:
        return np.ascontiguousarray(x, dtype=float)

    def mass_matrix(self, q) -> np.ndarray:
        M = np.array(self.pin.crba(self.model, self.data, self._v(q)))
        return np.triu(M) + np.triu(M, 1).T  # CRBA guarantees the upper triangle

    def inverse_dynamics(self, q, dq, ddq) -> np.ndarray:
        return np.array(self.pin.rnea(self.model, self.data, self._v(q), self._v(dq), self._v(ddq)))

    def forward_dynamics(self, q, dq, tau) -> np.ndarray:
        return np.array(self.pin.aba(self.model, self.data, self._v(q), self._v(dq), self._v(tau)))

    def nonlinear_effects(self, q, dq) -> np.ndarray:
        return np.array(self.pin.nonLinearEffects(self.model, self.data, self._v(q), self._v(dq)))

    def gravity(self, q) -> np.ndarray:
        return np.array(self.pin.computeGeneralizedGravity(self.model, self.data, self._v(q)))

    def coriolis(self, q, dq) -> np.ndarray:
        return self.nonlinear_effects(q, dq) - self.gravity(q)

    def energy(self, q, dq) -> tuple[float, float]:
        T = self.pin.computeKineticEnergy(self.model, self.data, self._v(q), self._v(dq))
        V = self.pin.computePotentialEnergy(self.model, self.data, self._v(q))
        return float(T), float(V)

    def mass_positions(self, q) -> tuple[np.ndarray, np.ndarray]:
        """The (x, y) of the two point masses (elbow, tip) by Pinocchio's forward
        kinematics: each body's centre of mass placed by its joint's world pose."""
        self.pin.forwardKinematics(self.model, self.data, self._v(q))
        return tuple(np.array(self.data.oMi[j].act(self.model.inertias[j].lever))[:2] for j in (1, 2))

    def accel(self) -> Callable:
        """``accel(q1, q2, dq1, dq2, t1, t2) -> (ddq1, ddq2)`` through ABA."""
        aba, model, data = self.pin.aba, self.model, self.data

        def accel(q1, q2, dq1, dq2, t1, t2):
            a = aba(model, data, np.array([q1, q2]), np.array([dq1, dq2]), np.array([t1, t2]))
            return float(a[0]), float(a[1])

        return accel


# ------------------------------------------------------------------ reference stepping


def expected_effort(p, q, dq=(0.0, 0.0), kp=(0.0, 0.0), kd=(0.0, 0.0), target=None,
                    ff=(0.0, 0.0)) -> np.ndarray:
    """The controller's law τ = G(θ) + Kp(θ* − θ) − Kd θ̇ + τ_ff, with G from Pinocchio and
    no position term without a target."""
    tau = PinocchioArm(p).gravity(q) - np.multiply(kd, dq) + ff
    if target is not None:
        tau = tau + np.multiply(kp, np.subtract(target, q))
    return tau


def closed_form_accel(m1, m2, l1, l2, g) -> Callable:
    """θ̈ = M(θ)⁻¹ (τ − C(θ, θ̇)θ̇ − G(θ)) transcribed by hand from
    Modern Robotics §8.1, on floats: a third reference beside the sympy derivation and
    Pinocchio, numerically close to the closed form (for long chaotic runs compared at 1e-9,
    where the sympy solve's different rounding is amplified past the tolerance)."""

    def accel(q1, q2, v1, v2, t1, t2):
        c2, s2 = math.cos(q2), math.sin(q2)
        m11 = m1 * l1 * l1 + m2 * (l1 * l1 + 2.0 * l1 * l2 * c2 + l2 * l2)
        m12 = m2 * (l1 * l2 * c2 + l2 * l2)
        m22 = m2 * l2 * l2
        c12 = math.cos(q1 + q2)
        h1 = (-m2 * l1 * l2 * s2 * (2.0 * v1 * v2 + v2 * v2) + (m1 + m2) * l1 * g * math.cos(q1)
              + m2 * g * l2 * c12)
        h2 = m2 * l1 * l2 * s2 * v1 * v1 + m2 * g * l2 * c12
        r1, r2 = t1 - h1, t2 - h2
        det = m11 * m22 - m12 * m12
        return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det

    return accel


def rk4_reference(accel: Callable, state, dt: float, n: int, torque: Callable | tuple = (0.0, 0.0),
                  damping=(0.0, 0.0)) -> np.ndarray:
    """Textbook classic RK4 on x = (θ1, θ2, θ̇1, θ̇2), ẋ = f(x) = (θ̇, accel(θ, θ̇, τ − bθ̇)):

        k1 = f(x), k2 = f(x + dt/2 k1), k3 = f(x + dt/2 k2), k4 = f(x + dt k3)
        x⁺ = x + dt/6 (k1 + 2 k2 + 2 k3 + k4)

    ``torque`` is a constant pair or a function of the step index k (held over the step).
    Written out on floats (for speed) from the formula above. Returns the trajectory,
    shape (n + 1, 4).
    """
    b1, b2 = float(damping[0]), float(damping[1])

    def f(x, t1, t2):
        a1, a2 = accel(x[0], x[1], x[2], x[3], t1 - b1 * x[2], t2 - b2 * x[3])
        return (x[2], x[3], a1, a2)

    def axpy(x, h, k):
        return tuple(xi + h * ki for xi, ki in zip(x, k))

    x = tuple(float(v) for v in state)
    out = [x]
    for k in range(n):
        t1, t2 = torque(k) if callable(torque) else torque
        k1 = f(x, t1, t2)
        k2 = f(axpy(x, 0.5 * dt, k1), t1, t2)
        k3 = f(axpy(x, 0.5 * dt, k2), t1, t2)
        k4 = f(axpy(x, dt, k3), t1, t2)
        x = tuple(xi + (dt / 6.0) * (a + 2.0 * b + 2.0 * c + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4))
        out.append(x)
    return np.array(out)


# ------------------------------------------------------------------ trajectory segments


def boundary_polynomial(t0: float, t1: float, start, end) -> Callable:
    """The polynomial of lowest degree through the boundary conditions ``start`` = (p, v, a)
    at time t0 and ``end`` at t1 (s); entries None are no condition (positions only: a
    line; + velocities: a cubic; + accelerations: a quintic). Its coefficients are found by
    solving the conditions as a linear system, not from a closed-form formula. Returns
    f(t) -> (p, v, a)."""
    conds = [(t0, k, x) for k, x in enumerate(start) if x is not None]
    conds += [(t1, k, x) for k, x in enumerate(end) if x is not None]
    n = len(conds)

    def row(t, k):  # k-th derivative of [1, t, t², ...] at t
        return [math.factorial(j) / math.factorial(j - k) * t ** (j - k) if j >= k else 0.0 for j in range(n)]

    c = np.linalg.solve(np.array([row(t, k) for t, k, _ in conds]), np.array([x for _, _, x in conds]))

    def f(t):
        return tuple(float(np.dot(row(t, k), c)) for k in range(3))

    return f
