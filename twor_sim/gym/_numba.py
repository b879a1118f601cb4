"""The batch RK4: the core's own step compiled by numba (optional: ``pip install
twor_sim[gym]`` pins it; without it the vector env steps each arm through the same Python).

No physics here: :func:`~twor_sim.model.integrators.rk4`, the :func:`~twor_sim.model.dynamics.accel`
it calls and the :func:`~twor_sim.model.joint_loads.friction_and_stops` that calls are compiled
as written (each one's globals pointing at the others' compiled versions), in one loop over
the arms reading each arm's constants from a table. No fast-math, and numba calls the C
library's cos, sin and tanh as CPython does, so each arm gets the simulator's floats;
:func:`kernel` checks that on a probe, and gives None when numba is missing or it fails.
"""

from __future__ import annotations

import math
import types
from functools import cache

import numpy as np

__all__ = ["kernel", "compiled", "mismatch", "table", "NCONST"]

NK, NJ = 8, 9  # dynamics.constants, then JointLoads.constants
NCONST = NK + NJ


def _with(f, **names):
    """``f`` with some of its globals replaced (the compiled functions it calls)."""
    return types.FunctionType(f.__code__, {**f.__globals__, **names}, f.__name__, f.__defaults__,
                              f.__closure__)


def _build():
    import numba

    from ..model import dynamics, integrators, joint_loads

    jit = numba.njit(nogil=True, error_model="numpy")
    stop = jit(joint_loads.stop)
    loads = jit(_with(joint_loads.friction_and_stops, stop=stop))
    accel = jit(_with(dynamics.accel, friction_and_stops=loads))
    rk4 = jit(_with(integrators.rk4, accel=accel))

    @jit
    def run(n, q1s, q2s, v1s, v2s, tau1s, tau2s, consts, h, out):
        for i in range(q1s.shape[0]):
            c = consts[i]
            k = (c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7] != 0.0)
            j = (c[8], c[9], c[10], c[11], c[12], c[13], c[14], c[15], c[16])
            out[0, i], out[1, i], out[2, i], out[3, i] = rk4(k, j, h, n, q1s[i], q2s[i], v1s[i], v2s[i],
                                                             tau1s[i], tau2s[i])

    return run


def table(configs) -> np.ndarray:
    """The kernel's constants (N, NCONST) of the arms of ``configs`` (SimConfigs)."""
    from ..model.dynamics import constants

    rows, seen = [], {}
    for c in configs:
        if id(c) not in seen:
            seen[id(c)] = (*constants(c.params, c.joints), *c.joints.constants())
        rows.append(seen[id(c)])
    return np.array(rows, dtype=float).reshape(len(configs), NCONST)


def mismatch(run) -> str | None:
    """Where ``run`` does not give the core's scalar steppers' floats (ideal, loaded, in
    and past the stops, all speeds; sign of zero included), None when it does."""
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
    consts = table([C(joints[i % len(joints)]) for i in range(m)])
    s = rng.uniform(-3.0, 3.0, (4, m)) * np.array([[1.0], [1.0], [5.0], [5.0]])
    tau = rng.uniform(-40.0, 40.0, (2, m))
    h, n = 0.001, 10
    out = np.empty((4, m))
    run(n, s[0], s[1], s[2], s[3], tau[0], tau[1], consts, h, out)
    steppers = [run_steps(make_stepper("rk4", params, h, joints=j)) for j in joints]
    for i in range(m):
        want = steppers[i % len(joints)](n, *s[:, i].tolist(), *tau[:, i].tolist())
        got = out[:, i].tolist()
        if got != list(want) or [math.copysign(1, g) for g in got] != [math.copysign(1, w) for w in want]:
            return f"arm {i} ({joints[i % len(joints)]}): {got} against the scalar stepper's {list(want)}"
    return None


@cache
def compiled():
    """``run(n, q1, q2, v1, v2, tau1, tau2, consts, h, out)`` (arrays (M,), consts (M,
    NCONST), out (4, M)): n RK4 steps of M arms; None when numba is missing or cannot
    compile it here."""
    try:
        return _build()
    except Exception:  # numba missing, or unable to compile here (a version it does not support)
        return None


@cache
def kernel():
    """:func:`compiled` when it gives the scalar steppers' floats on the probe, else None."""
    run = compiled()
    return run if run is not None and mismatch(run) is None else None
