"""The batch RK4 compiled by numba (optional: ``pip install twor_sim[gym]`` pins it; without
it, or when it does not pass its probe, the array kernel of :mod:`twor_sim.gym._batch` runs).

One loop over the arms, each arm's steps written as the scalar steppers of
:mod:`twor_sim.model.integrators` write them: ``_rk4_fused`` for an ideal arm, ``_rk4_loaded``
(friction, stops, the stop's spring-damper only past a stop) for a loaded one, chosen per
arm as :func:`~twor_sim.model.integrators.make_stepper` chooses. The same operations in the
same order, math's cos, sin and tanh (numba calls the C library, as CPython does; LLVM
joins the sin and cos of one argument into the C library's ``sincos``, which gives the
same two floats), no fast-math (no fused multiply-add, no reassociation): so each arm's
floats are the simulator's. :func:`kernel` checks that on a probe (random states, ideal and loaded, in and
past the stops, against the core's scalar steppers) the first time it is asked for, and
gives None when numba is missing or the probe fails.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

__all__ = ["kernel", "NCONST"]

# per-arm constants, the columns of the kernel's table
COLUMNS = ("a", "b", "d", "g1", "g2", "b1", "b2", "f1", "f2", "ivs", "lo1", "hi1", "lo2", "hi2", "ks",
           "kd", "loaded")
NCONST = len(COLUMNS)


def _build():
    import numba

    jit = numba.njit(nogil=True, cache=True, error_model="numpy")
    # the stop's joint torque as _rk4_loaded's ``stop`` (make_joint_torque of loads with
    # only the stops: its damping and friction 0, friction_velocity the default)
    from ..model.joint_loads import JointLoads

    z = JointLoads()
    nb0, nf0, ivs0 = -z.damping[0], z.coulomb_friction[0], 1.0 / z.friction_velocity

    @jit
    def stop(q, v, lo, hi, k, d):
        if q > hi:
            x = k * (q - hi) + d * v
            return -(x if x > 0.0 else 0.0)  # -max(0.0, x)
        if q < lo:
            x = k * (lo - q) - d * v
            return x if x > 0.0 else 0.0
        return 0.0

    @jit
    def stage(p1, p2, v1, v2, tau1, tau2, c, loaded):
        a, b, d, g1, g2 = c[0], c[1], c[2], c[3], c[4]
        b1, b2 = c[5], c[6]
        if loaded:
            f1, f2, ivs = c[7], c[8], c[9]
            lo1, hi1, lo2, hi2, k, kd = c[10], c[11], c[12], c[13], c[14], c[15]
            u1 = tau1 - b1 * v1 - f1 * math.tanh(v1 * ivs)
            u2 = tau2 - b2 * v2 - f2 * math.tanh(v2 * ivs)
            if not (lo1 <= p1 <= hi1 and lo2 <= p2 <= hi2):
                s1 = nb0 * v1 - nf0 * math.tanh(v1 * ivs0) + stop(p1, v1, lo1, hi1, k, kd)
                s2 = nb0 * v2 - nf0 * math.tanh(v2 * ivs0) + stop(p2, v2, lo2, hi2, k, kd)
                u1, u2 = u1 + s1, u2 + s2
        else:
            u1, u2 = tau1 - b1 * v1, tau2 - b2 * v2
        c2 = math.cos(p2)
        bs2 = b * math.sin(p2)
        g2c12 = g2 * math.cos(p1 + p2)
        m12 = d + b * c2
        m11 = a + 2.0 * b * c2
        r1 = u1 + bs2 * (2.0 * v1 * v2 + v2 * v2) - g1 * math.cos(p1) - g2c12
        r2 = u2 - bs2 * v1 * v1 - g2c12
        det = m11 * d - m12 * m12
        return (d * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det

    @jit
    def run(n, q1s, q2s, v1s, v2s, tau1s, tau2s, consts, h, out):
        h2, h6 = 0.5 * h, h / 6.0
        for i in range(q1s.shape[0]):
            q1, q2, dq1, dq2 = q1s[i], q2s[i], v1s[i], v2s[i]
            tau1, tau2 = tau1s[i], tau2s[i]
            c = consts[i]
            loaded = c[16] != 0.0
            for _ in range(n):
                a1, a2 = stage(q1, q2, dq1, dq2, tau1, tau2, c, loaded)
                w1, w2 = dq1 + h2 * a1, dq2 + h2 * a2
                k1, k2 = stage(q1 + h2 * dq1, q2 + h2 * dq2, w1, w2, tau1, tau2, c, loaded)
                x1, x2 = dq1 + h2 * k1, dq2 + h2 * k2
                e1, e2 = stage(q1 + h2 * w1, q2 + h2 * w2, x1, x2, tau1, tau2, c, loaded)
                y1, y2 = dq1 + h * e1, dq2 + h * e2
                f1, f2 = stage(q1 + h * x1, q2 + h * x2, y1, y2, tau1, tau2, c, loaded)
                q1, q2, dq1, dq2 = (
                    q1 + h6 * (dq1 + 2.0 * (w1 + x1) + y1),
                    q2 + h6 * (dq2 + 2.0 * (w2 + x2) + y2),
                    dq1 + h6 * (a1 + 2.0 * (k1 + e1) + f1),
                    dq2 + h6 * (a2 + 2.0 * (k2 + e2) + f2),
                )
            out[0, i], out[1, i], out[2, i], out[3, i] = q1, q2, dq1, dq2

    return run


def table(configs) -> np.ndarray:
    """The kernel's constants (N, NCONST) of the arms of ``configs`` (SimConfigs)."""
    from ..model.dynamics import coefficients

    rows, seen = [], {}
    for c in configs:
        if id(c) not in seen:
            j = c.joints
            lo1, hi1, lo2, hi2 = j.position_limits
            seen[id(c)] = (*coefficients(c.params), *j.damping, *j.coulomb_friction,
                           1.0 / j.friction_velocity, lo1, hi1, lo2, hi2, j.limit_stiffness, j.limit_damping,
                           1.0 if (j.has_friction or j.has_limits) else 0.0)
        rows.append(seen[id(c)])
    return np.array(rows, dtype=float).reshape(len(configs), NCONST)


def _probe(run) -> bool:
    """Does ``run`` give the core's scalar steppers' floats (ideal, loaded, in and past
    the stops, all speeds)?"""
    from ..model.arm_params import ArmParams
    from ..model.integrators import make_stepper, run_steps
    from ..model.joint_loads import JointLoads

    rng = np.random.default_rng(20261224)
    params = ArmParams(1.3, 0.7, 0.9, 0.6)
    joints = [JointLoads(), JointLoads(damping=(0.1, 0.05)),
              JointLoads(damping=(0.1, 0.05), coulomb_friction=(0.3, 0.2)),
              JointLoads(position_limits=(-1.0, 1.0, -2.0, 2.0)),
              JointLoads(coulomb_friction=(0.3, 0.2), position_limits=(-2.5, 0.5, -1.5, 1.5))]

    class C:  # what table() reads of a SimConfig
        def __init__(self, j):
            self.params, self.joints = params, j

    m = 200
    cfg = [C(joints[i % len(joints)]) for i in range(m)]
    consts = table(cfg)
    s = rng.uniform(-3.0, 3.0, (4, m)) * np.array([[1.0], [1.0], [5.0], [5.0]])
    tau = rng.uniform(-40.0, 40.0, (2, m))
    h, n = 0.001, 10
    out = np.empty((4, m))
    run(n, s[0], s[1], s[2], s[3], tau[0], tau[1], consts, h, out)
    steppers = [run_steps(make_stepper("rk4", params, h, joints=j)) for j in joints]
    for i in range(m):
        want = steppers[i % len(joints)](n, *s[:, i].tolist(), *tau[:, i].tolist())
        if out[:, i].tolist() != list(want) or np.signbit(out[:, i]).tolist() != [math.copysign(1, w) < 0
                                                                                  for w in want]:
            return False
    return True


@cache
def kernel():
    """``run(n, q1, q2, v1, v2, tau1, tau2, consts, h, out)`` (arrays (M,), consts (M,
    NCONST), out (4, M)): n RK4 steps of M arms; None without numba or when its floats
    are not the scalar steppers' on the probe."""
    try:
        run = _build()
        return run if _probe(run) else None
    except Exception:  # numba missing, or unable to compile here (a version it does not support)
        return None
