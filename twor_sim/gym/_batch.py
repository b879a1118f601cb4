"""N arms' samples in one call: the simulator's RK4, commands, delay and sensors on arrays,
giving each arm exactly the floats a :class:`~twor_sim.sim.simulation.Simulator` and
:class:`~twor_sim.sim.sensors.Sensors` of its own configuration give.

The stages are :func:`twor_sim.model.integrators._rk4_fused` (ideal joints) and
``_rk4_loaded`` (friction, stops) written on arrays with the same operations in the same
order, and with :mod:`twor_sim.gym._exact`'s cos, sin and tanh, so that each element is
the scalar step's float. (The core's own array stepper, ``_rk4_loaded_arrays``, sums the
joint torque in another order, and numpy's tanh differs from ``math.tanh`` in the last bit:
both fine for a batch of its own, not for bit-identity with the node.) Each arm's
parameters may differ (arrays of shape (N,)); physics_rate, publish_rate, command_timeout
and wait_for_command are shared. With ``threads`` > 1 the RK4 of contiguous slices of the
arms runs in that many threads at once (numpy's loops let go of the GIL): the same floats.

The noise: arm i's numbers come from ``numpy.random.default_rng(seed_i)`` drawn in blocks
(``standard_normal((B, 4))`` gives the same numbers as B calls of ``standard_normal(4)``,
the Sensors' draw per sample), so N generators cost one call per arm every B samples.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from fractions import Fraction

import numpy as np

from ..model.dynamics import coefficients
from ..model.integrators import make_stepper, run_steps
from ..sim.config import MAX_SPEED, SimConfig
from ..sim.simulation import StateDiverged
from ..sim.time_modes import Timing
from . import _numba
from ._exact import exact

__all__ = ["BatchArms", "KERNELS", "pairs"]

KERNELS = ("auto", "numba", "numpy")  # auto: numba when installed and exact, else numpy

_BLOCK = 256  # noise samples drawn per generator call
_CHUNK = 8192  # arms per block of the array kernel (its work arrays stay in cache)
_SCALAR_MAX = 48  # up to this many arms, each arm is stepped on floats (numpy's per-call cost dominates)


def _column(values):
    """One constant per arm: a float when all are equal (cheaper), else an array (N,)."""
    first = values[0]
    if all(v == first and math.copysign(1.0, v) == math.copysign(1.0, first) for v in values):
        return float(first)
    return np.array(values, dtype=float)


def pairs(x, y):
    """(N, 2) of two arrays (N,)."""
    out = np.empty((len(x), 2))
    out[:, 0], out[:, 1] = x, y
    return out


def _into(f):
    """``f`` taking ``out=`` (a ufunc is itself; another function writes into ``out``)."""
    if isinstance(f, np.ufunc):
        return f

    def g(x, out):
        out[...] = f(x)
        return out

    return g


class BatchArms:
    """The arms of ``configs`` (one SimConfig each; their initial states are ignored: see
    :meth:`reset_arms`) sampled on ``timing``'s schedule. Raises ValueError when what must
    be shared (physics_rate, publish_rate, integrator rk4, command_timeout,
    wait_for_command) differs, or for an integrator other than rk4."""

    def __init__(self, configs: list[SimConfig], timing: Timing, threads: int = 1,
                 kernel: str = "auto") -> None:
        c0 = configs[0]
        for name in ("physics_rate", "integrator", "command_timeout", "wait_for_command"):
            if any(getattr(c, name) != getattr(c0, name) for c in configs):
                raise ValueError(f"{name} must be the same for every arm of a vector env")
        if c0.integrator != "rk4":
            raise ValueError(f"the vector env integrates with rk4 only (got integrator {c0.integrator!r})")
        self.n = n = len(configs)
        self._cos, self._sin, self._tanh = _into(exact("cos")), _into(exact("sin")), exact("tanh")
        if kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {', '.join(KERNELS)} (got {kernel!r})")
        self._nb = None if kernel == "numpy" else _numba.kernel()
        if kernel == "numba" and self._nb is None:
            raise ValueError("kernel 'numba': numba is not installed (pip install twor_sim[gym]), or its "
                             "floats are not the scalar stepper's on this machine")
        self.kernel = "numba" if self._nb is not None else "numpy"
        self._table = _numba.table(configs) if self._nb is not None else None
        self._scalar = None  # few arms: each arm's own fused stepper (the simulator's) on floats
        if self._nb is None and n <= _SCALAR_MAX:
            runs = {}
            for c in configs:
                if id(c) not in runs:
                    runs[id(c)] = run_steps(make_stepper(c.integrator, c.params, c.dt, joints=c.joints))
            self._scalar = [runs[id(c)] for c in configs]
        k = [coefficients(c.params) for c in configs]
        col = _column
        self.a, self.b, self.d = col([x.a for x in k]), col([x.b for x in k]), col([x.d for x in k])
        self.g1, self.g2 = col([x.g1 for x in k]), col([x.g2 for x in k])
        j = [c.joints for c in configs]
        self.b1, self.b2 = col([x.damping[0] for x in j]), col([x.damping[1] for x in j])
        self.friction = any(x.has_friction for x in j)
        self.f1, self.f2 = col([x.coulomb_friction[0] for x in j]), col([x.coulomb_friction[1] for x in j])
        self.ivs = col([1.0 / x.friction_velocity for x in j])
        self.limits = any(x.has_limits for x in j)
        self.lo1, self.hi1, self.lo2, self.hi2 = (col([x.position_limits[i] for x in j]) for i in range(4))
        self.ks, self.kd = col([x.limit_stiffness for x in j]), col([x.limit_damping for x in j])
        self.el1 = col([c.effort_limits[0] for c in configs])
        self.el2 = col([c.effort_limits[1] for c in configs])
        self.lengths = (col([c.params.l1 for c in configs]), col([c.params.l2 for c in configs]))
        # Sensors
        s = [c.sensors for c in configs]
        self.sp1, self.sp2 = col([x.position_noise[0] for x in s]), col([x.position_noise[1] for x in s])
        self.sv1, self.sv2 = col([x.velocity_noise[0] for x in s]), col([x.velocity_noise[1] for x in s])
        self.r1, self.r2 = (np.array([x.encoder_resolution[i] for x in s]) for i in range(2))
        self.active = np.array([x.active for x in s])
        self.any_active = bool(self.active.any())
        self._rngs: list = [None] * n
        self._noise = np.zeros((n, _BLOCK, 4)) if self.any_active else None
        self._cursor = np.zeros(n, dtype=np.int64)
        # Commands
        self.delay = np.array([c.command_delay for c in configs], dtype=np.int64)
        self._history = np.zeros((n, int(self.delay.max()) + 1, 2))
        self.wait = c0.wait_for_command
        self._timeout_steps = None
        if c0.command_timeout > 0.0:
            self._timeout_steps = max(1, math.ceil(c0.command_timeout * c0.physics_rate - 1e-9))
        # Time: samples since each arm's reset, and the schedule's steps
        ratio = Fraction(c0.physics_rate) / Fraction(timing.publish_rate)
        self._p, self._q = ratio.numerator, ratio.denominator
        ns = Fraction(1_000_000_000) / Fraction(c0.physics_rate)
        self._ns_num, self._ns_den = ns.numerator, ns.denominator
        self.samples = np.zeros(n, dtype=np.int64)
        self.h = c0.dt
        self._constants_of: dict = {}
        self.q1, self.q2, self.v1, self.v2 = (np.zeros(n) for _ in range(4))
        self.effort = np.zeros((n, 2))
        # threads: the RK4 of contiguous slices of the arms at once (numpy lets go of the GIL)
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise ValueError(f"threads must be a whole number >= 1 (got {threads!r})")
        threads = min(threads, n) if self._scalar is None else 1
        self._pool = ThreadPoolExecutor(threads, thread_name_prefix="twor_sim_gym") if threads > 1 else None
        bounds = np.linspace(0, n, threads + 1).astype(int).tolist()
        self._slices = [slice(lo, hi) for lo, hi in zip(bounds[:-1], bounds[1:])]

    def close(self) -> None:
        """Stop the threads (if any)."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    _CONSTANTS = ("a", "b", "d", "g1", "g2", "b1", "b2", "f1", "f2", "ivs", "lo1", "hi1", "lo2", "hi2",
                  "ks", "kd")

    def _constants(self, sl) -> dict:
        """The kernel's constants of arms ``sl`` (a float where all arms share one)."""
        key = (sl.start, sl.stop, sl.step)
        cached = self._constants_of.get(key)
        if cached is not None:
            return cached
        out = self._constants_of[key] = {}
        for name in self._CONSTANTS:
            v = getattr(self, name)
            out[name] = v if np.ndim(v) == 0 else v[sl]
        return out

    # ----------------------------------------------------------------------- resets
    def reset_arms(self, index, positions, velocities, noise_seeds) -> None:
        """Arms ``index`` (an int array) back to t = 0 at the given start states (sequences
        of pairs), no command, their noise restarted from ``noise_seeds``."""
        positions, velocities = np.asarray(positions, dtype=float), np.asarray(velocities, dtype=float)
        self.q1[index], self.q2[index] = positions[:, 0], positions[:, 1]
        self.v1[index], self.v2[index] = (0.0, 0.0) if self.wait else (velocities[:, 0], velocities[:, 1])
        self.samples[index] = 0
        self._history[index] = 0.0
        self.effort[index] = 0.0
        if self.any_active:
            for i, seed in zip(np.asarray(index).tolist(), noise_seeds):
                if self.active[i]:
                    self._rngs[i] = np.random.default_rng(seed)
                    self._noise[i] = self._rngs[i].standard_normal((_BLOCK, 4))
            self._cursor[index] = 0

    # ---------------------------------------------------------------------- samples
    def time_ns(self) -> np.ndarray:
        """Each arm's simulated time (int ns since its reset), as Simulator.time_ns."""
        steps = self._steps_of(self.samples)
        if self._ns_den == 1:
            return steps * self._ns_num
        q, r = np.divmod(steps * self._ns_num, self._ns_den)
        return q + ((2 * r > self._ns_den) | ((2 * r == self._ns_den) & (q % 2 == 1)))

    def _steps_of(self, k):
        if self._q == 1:
            return k * self._p
        return -((-k * self._p) // self._q)  # ceil(k · physics_rate / publish_rate)

    def measure(self, index=None):
        """(measured positions (N, 2), measured velocities (N, 2)) of the current state, a
        new draw of every active arm's noise (or of arms ``index`` only)."""
        sl = slice(None) if index is None else index
        q1, q2, v1, v2 = self.q1[sl], self.q2[sl], self.v1[sl], self.v2[sl]
        if not self.any_active:
            return pairs(q1, q2), pairs(v1, v2)
        rows = np.arange(self.n)[sl]
        active = self.active[sl]
        cursor = self._cursor[sl]
        nz = self._noise[rows, cursor]  # (m, 4); an inactive arm's row stays 0 and is not used
        self._cursor[rows[active]] += 1
        for i in rows[active & (cursor + 1 == _BLOCK)].tolist():  # a block used up: the next one
            self._noise[i] = self._rngs[i].standard_normal((_BLOCK, 4))
            self._cursor[i] = 0
        def per(c):
            return c if np.ndim(c) == 0 else c[sl]

        x1, x2 = q1 + per(self.sp1) * nz[:, 0], q2 + per(self.sp2) * nz[:, 1]
        r1, r2 = self.r1[sl], self.r2[sl]
        with np.errstate(divide="ignore", invalid="ignore"):
            x1 = np.where(r1 > 0.0, r1 * np.rint(x1 / r1), x1)
            x2 = np.where(r2 > 0.0, r2 * np.rint(x2 / r2), x2)
        y1, y2 = v1 + per(self.sv1) * nz[:, 2], v2 + per(self.sv2) * nz[:, 3]
        pos = np.where(active[:, None], pairs(x1, x2), pairs(q1, q2))
        vel = np.where(active[:, None], pairs(y1, y2), pairs(v1, v2))
        return pos, vel

    def step_sample(self, commands: np.ndarray) -> None:
        """Take a command for every arm ((N, 2) N·m, finite), clamp it to effort_limits, and
        run every arm to its next sample boundary; :attr:`effort` is the torque applied in
        each arm's last step. Raises StateDiverged when an arm's state is not finite or
        faster than MAX_SPEED (the states are then not to be used)."""
        h = self._history
        if h.shape[1] > 1:
            h[:, 1:] = h[:, :-1].copy()
        h[:, 0, 0] = np.minimum(np.maximum(commands[:, 0], -self.el1), self.el1)
        h[:, 0, 1] = np.minimum(np.maximum(commands[:, 1], -self.el2), self.el2)
        k = self.samples
        if h.shape[1] > 1:
            tau = h[np.arange(self.n), self.delay]  # the command due now (0 before the first)
            tau1, tau2 = tau[:, 0], tau[:, 1]
        else:
            tau1, tau2 = h[:, 0, 0], h[:, 0, 1]
        held = (k < self.delay) if self.wait else None
        if self._q == 1:  # every sample the same number of steps
            steps, n_max, uniform = self._p, self._p, True
        else:
            steps = self._steps_of(k + 1) - self._steps_of(k)
            n_max = int(steps.max())
            uniform = int(steps.min()) == n_max
        t = self._timeout_steps
        on = n_max if t is None else min(n_max, t)
        state = (self.q1, self.q2, self.v1, self.v2)
        if uniform:
            def phases(sl):
                c = self._constants(sl)
                s = self._run(on, tuple(x[sl] for x in state), tau1[sl], tau2[sl], c, sl)
                return self._run(n_max - on, s, 0.0, 0.0, c, sl) if on < n_max else s

            if self._pool is None:
                state = phases(slice(None))
            else:
                parts = list(self._pool.map(phases, self._slices))
                state = tuple(np.concatenate([p[i] for p in parts]) for i in range(4))
        else:  # samples of different lengths (publish_rate does not divide physics_rate)
            for s in range(n_max):
                z = s >= t if t is not None else False
                new = self._run(1, state, np.where(z, 0.0, tau1), np.where(z, 0.0, tau2),
                                self._constants(slice(None)))
                go = s < steps
                state = tuple(np.where(go, x, y) for x, y in zip(new, state))
        q1, q2, v1, v2 = state
        e1, e2 = tau1, tau2
        if t is not None and n_max > t:  # timed out within the sample: its last steps had 0
            e1, e2 = np.where(steps > t, 0.0, tau1), np.where(steps > t, 0.0, tau2)
        if held is not None and held.any():  # brakes on: nothing steps, velocities 0, no torque
            q1, q2 = np.where(held, self.q1, q1), np.where(held, self.q2, q2)
            v1, v2 = np.where(held, 0.0, v1), np.where(held, 0.0, v2)
            e1, e2 = np.where(held, 0.0, e1), np.where(held, 0.0, e2)
        with np.errstate(invalid="ignore"):
            bad = ~((np.abs(v1) <= MAX_SPEED) & (np.abs(v2) <= MAX_SPEED) & np.isfinite(q1 + q2))
        if bad.any():
            arms = np.flatnonzero(bad)
            raise StateDiverged(f"the state of arm(s) {arms[:10].tolist()} diverged (more than "
                                f"{MAX_SPEED:g} rad/s or not finite) in the sample after t = "
                                f"{self.time_ns()[arms[0]] * 1e-9:.6f} s")
        self.q1, self.q2, self.v1, self.v2 = q1, q2, v1, v2
        self.effort[:, 0], self.effort[:, 1] = e1, e2
        self.samples = k + 1

    def _run(self, n, state, tau1, tau2, c: dict, sl=slice(None)):
        """``n`` RK4 steps of the arms ``sl`` of ``state`` (their rows) under torques held
        constant (arrays or floats), ``c`` their constants (:meth:`_constants`). Few arms:
        each arm on floats by the core's own stepper (the simulator's, so its floats); many:
        the arrays in blocks of :data:`_CHUNK` arms, every stage's operations in place."""
        if n == 0:
            return state
        if self._nb is not None:
            m = len(state[0])
            out = np.empty((4, m))
            t1 = np.full(m, tau1) if isinstance(tau1, float) else np.ascontiguousarray(tau1)
            t2 = np.full(m, tau2) if isinstance(tau2, float) else np.ascontiguousarray(tau2)
            self._nb(n, *(np.ascontiguousarray(x) for x in state), t1, t2, self._table[sl], self.h, out)
            return tuple(out)
        if self._scalar is not None:
            return self._run_scalar(n, state, tau1, tau2, sl)
        m = len(state[0])
        out = tuple(np.empty(m) for _ in range(4))
        for lo in range(0, m, _CHUNK):
            part = slice(lo, min(m, lo + _CHUNK))
            cc = {k: (v if isinstance(v, float) else v[part]) for k, v in c.items()}
            t1 = tau1 if isinstance(tau1, float) else tau1[part]
            t2 = tau2 if isinstance(tau2, float) else tau2[part]
            self._run_chunk(n, tuple(x[part] for x in state), t1, t2, cc, tuple(o[part] for o in out))
        return out

    def _run_scalar(self, n, state, tau1, tau2, sl):
        rows = range(self.n)[sl]
        runs = self._scalar
        lists = [x.tolist() for x in state]
        t1 = tau1.tolist() if not isinstance(tau1, float) else [tau1] * len(rows)
        t2 = tau2.tolist() if not isinstance(tau2, float) else [tau2] * len(rows)
        new = [runs[i](n, a, b, c, d, e, f) for i, a, b, c, d, e, f in zip(rows, *lists, t1, t2)]
        return tuple(np.array(x, dtype=float) for x in zip(*new))

    def _run_chunk(self, n, state, tau1, tau2, c: dict, out):
        """:meth:`_run` on one block of arms (``state`` its rows, ``c`` its constants), the
        result in ``out``: the operations of ``_rk4_fused`` / ``_rk4_loaded`` in their order,
        each into a work array of the block (no temporaries: the block stays in cache)."""
        cos, sin, tanh = self._cos, self._sin, self._tanh
        a, b, d, g1, g2 = c["a"], c["b"], c["d"], c["g1"], c["g2"]
        b1, b2, f1, f2, ivs = c["b1"], c["b2"], c["f1"], c["f2"], c["ivs"]
        two_b = 2.0 * b  # (2.0 * b * c2 is (2.0 * b) * c2)
        h = self.h
        h2, h6 = 0.5 * h, h / 6.0
        friction, limits = self.friction, self.limits
        m = len(state[0])
        E = np.empty
        mul, add, sub, div = np.multiply, np.add, np.subtract, np.divide
        u1, u2, c2, bs2, g12, m11, m12, r1, r2, det, t, z = (E(m) for _ in range(12))
        p1, p2 = E(m), E(m)

        def madd(x, k, y, o):  # o = x + k y
            mul(k, y, out=o)
            add(x, o, out=o)

        def cross(p, q, r, s, o, w):  # o = p q − r s (w: a work array, may be r or s)
            mul(p, q, out=o)
            mul(r, s, out=w)
            sub(o, w, out=o)

        def accel(q1, q2, v1, v2, o1, o2):
            # u = τ − b v (− Fc tanh(v / v_s)) (+ the stops' torque), then θ̈ = M⁻¹(u − Cθ̇ − G)
            mul(b1, v1, out=t)
            sub(tau1, t, out=u1)
            mul(b2, v2, out=t)
            sub(tau2, t, out=u2)
            if friction:
                mul(v1, ivs, out=t)
                mul(f1, tanh(t), out=t)
                sub(u1, t, out=u1)
                mul(v2, ivs, out=t)
                mul(f2, tanh(t), out=t)
                sub(u2, t, out=u2)
            if limits:
                s1, s2 = self._stops(q1, q2, v1, v2, c)
                add(u1, s1, out=u1)
                add(u2, s2, out=u2)
            cos(q2, out=c2)
            sin(q2, out=bs2)
            mul(b, bs2, out=bs2)
            add(q1, q2, out=t)
            cos(t, out=g12)
            mul(g2, g12, out=g12)
            madd(d, b, c2, m12)
            madd(a, two_b, c2, m11)
            # r1 = u1 + bs2 (2 v1 v2 + v2²) − g1 cos q1 − g2 cos(q1 + q2)
            mul(2.0, v1, out=t)
            mul(t, v2, out=t)
            mul(v2, v2, out=z)
            add(t, z, out=t)
            madd(u1, bs2, t, r1)
            cos(q1, out=t)
            mul(g1, t, out=t)
            sub(r1, t, out=r1)
            sub(r1, g12, out=r1)
            # r2 = u2 − bs2 v1 v1 − g2 cos(q1 + q2)
            mul(bs2, v1, out=t)
            mul(t, v1, out=t)
            sub(u2, t, out=r2)
            sub(r2, g12, out=r2)
            # det = m11 d − m12²; θ̈ = ((d r1 − m12 r2) / det, (m11 r2 − m12 r1) / det)
            cross(m11, d, m12, m12, det, t)
            cross(d, r1, m12, r2, t, z)
            cross(m11, r2, m12, r1, z, r1)
            div(t, det, out=o1)
            div(z, det, out=o2)

        def combine(x0, s2, s3, s4, o):  # o = x0 + h6 (s1 + 2 (s2 + s3) + s4), s1 = the state's
            add(s2, s3, out=t)
            mul(2.0, t, out=t)
            add(s1_[0], t, out=t)
            add(t, s4, out=t)
            mul(h6, t, out=t)
            add(x0, t, out=o)

        q1, q2, dq1, dq2 = (np.array(x, dtype=float) for x in state)  # (copies: written in place)
        a1, a2, w1, w2, k1, k2, x1, x2, e1, e2, y1, y2, ff1, ff2 = (E(m) for _ in range(14))
        s1_ = [None]
        # RK4's stages 2-4: (hh, the stage's θ̇, its θ̈), at θ + hh θ̇, θ̇ + hh θ̈ of the one before
        stages = ((h2, (w1, w2), (k1, k2)), (h2, (x1, x2), (e1, e2)), (h, (y1, y2), (ff1, ff2)))
        with np.errstate(all="ignore"):
            for _ in range(n):
                accel(q1, q2, dq1, dq2, a1, a2)
                (v1, v2), (o1, o2) = (dq1, dq2), (a1, a2)  # the stage before's θ̇, θ̈
                for hh, (sv1, sv2), (so1, so2) in stages:
                    madd(dq1, hh, o1, sv1)
                    madd(dq2, hh, o2, sv2)
                    madd(q1, hh, v1, p1)
                    madd(q2, hh, v2, p2)
                    accel(p1, p2, sv1, sv2, so1, so2)
                    (v1, v2), (o1, o2) = (sv1, sv2), (so1, so2)
                s1_[0] = dq1
                combine(q1, w1, x1, y1, q1)
                s1_[0] = dq2
                combine(q2, w2, x2, y2, q2)
                s1_[0] = a1
                combine(dq1, k1, e1, ff1, dq1)
                s1_[0] = a2
                combine(dq2, k2, e2, ff2, dq2)
        for x, o in zip((q1, q2, dq1, dq2), out):
            o[...] = x

    def _stops(self, q1, q2, v1, v2, c: dict):
        """The stops' torque (0 inside), as the scalar stepper's (which adds it only when a
        joint is past a stop: the same floats, up to the sign of a zero)."""
        k, dd = c["ks"], c["kd"]

        def stop(q, v, lo, hi):
            upper = -np.maximum(0.0, k * (q - hi) + dd * v)
            lower = np.maximum(0.0, k * (lo - q) - dd * v)
            return np.where(q > hi, upper, np.where(q < lo, lower, 0.0))

        return stop(q1, v1, c["lo1"], c["hi1"]), stop(q2, v2, c["lo2"], c["hi2"])
