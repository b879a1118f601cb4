"""N arms' samples in one call: the simulator's RK4, commands, delay and sensors on arrays,
giving each arm exactly the floats a :class:`~twor_sim.sim.simulation.Simulator` and
:class:`~twor_sim.sim.sensors.Sensors` of its own configuration give.

The RK4 is the core's own (:func:`twor_sim.model.integrators.rk4`): compiled by numba for
all arms in one call (:mod:`twor_sim.gym._numba`), or without numba each arm through it on
floats. Each arm's parameters may differ; physics_rate, publish_rate, command_timeout and
wait_for_command are shared. With ``threads`` > 1 contiguous slices of the arms run in that
many threads at once (the compiled loop lets go of the GIL): the same floats.

The noise: arm i's numbers come from ``numpy.random.default_rng(seed_i)`` drawn in blocks
(``standard_normal((B, 4))`` gives the same numbers as B calls of ``standard_normal(4)``,
the Sensors' draw per sample), so N generators cost one call per arm every B samples.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from fractions import Fraction

import numpy as np

from ..model.integrators import make_stepper, run_steps
from ..sim.command_input import clamped, timeout_steps
from ..sim.config import MAX_SPEED, SimConfig, keepable
from ..sim.pacing import ns_of_steps, sample_step
from ..sim.sensors import reading
from ..sim.simulation import StateDiverged
from ..sim.time_modes import Timing
from . import _numba

__all__ = ["BatchArms", "KERNELS", "pairs"]

KERNELS = ("auto", "numba", "numpy")  # auto: numba when installed and exact; numpy: each arm on floats

_BLOCK = 256  # noise samples drawn per generator call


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
        if kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {', '.join(KERNELS)} (got {kernel!r})")
        self._nb = None if kernel == "numpy" else _numba.kernel()
        if kernel == "numba" and self._nb is None:
            raise ValueError("kernel 'numba': numba is not installed (pip install twor_sim[gym]), or its "
                             "floats are not the scalar stepper's on this machine")
        self.kernel = "numba" if self._nb is not None else "numpy"
        self._table = _numba.table(configs) if self._nb is not None else None
        self._scalar = None  # without numba: each arm's own stepper (the simulator's) on floats
        if self._nb is None:
            runs = {}
            for c in configs:
                if id(c) not in runs:
                    runs[id(c)] = run_steps(make_stepper(c.integrator, c.params, c.dt, joints=c.joints))
            self._scalar = [runs[id(c)] for c in configs]
        col = _column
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
            self._timeout_steps = timeout_steps(c0.command_timeout, c0.physics_rate)
        # Time: samples since each arm's reset, and the schedule's steps
        ratio = Fraction(c0.physics_rate) / Fraction(timing.publish_rate)
        self._p, self._q = ratio.numerator, ratio.denominator
        ns = Fraction(1_000_000_000) / Fraction(c0.physics_rate)
        self._ns_num, self._ns_den = ns.numerator, ns.denominator
        self.samples = np.zeros(n, dtype=np.int64)
        self.h = c0.dt
        self.q1, self.q2, self.v1, self.v2 = (np.zeros(n) for _ in range(4))
        self.effort = np.zeros((n, 2))
        # threads: the RK4 of contiguous slices of the arms at once (numba lets go of the GIL)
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
        return ns_of_steps(self._steps_of(self.samples), self._ns_num, self._ns_den)

    def _steps_of(self, k):
        return sample_step(k, self._p, self._q)  # the step that ends sample k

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

        x1, y1 = reading(q1, v1, per(self.sp1), per(self.sv1), self.r1[sl], nz[:, 0], nz[:, 2], np.rint)
        x2, y2 = reading(q2, v2, per(self.sp2), per(self.sv2), self.r2[sl], nz[:, 1], nz[:, 3], np.rint)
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
        h[:, 0, 0] = clamped(commands[:, 0], self.el1, np.minimum, np.maximum)
        h[:, 0, 1] = clamped(commands[:, 1], self.el2, np.minimum, np.maximum)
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
                s = self._run(on, tuple(x[sl] for x in state), tau1[sl], tau2[sl], sl)
                return self._run(n_max - on, s, 0.0, 0.0, sl) if on < n_max else s

            if self._pool is None:
                state = phases(slice(None))
            else:
                parts = list(self._pool.map(phases, self._slices))
                state = tuple(np.concatenate([p[i] for p in parts]) for i in range(4))
        else:  # samples of different lengths (publish_rate does not divide physics_rate)
            for s in range(n_max):
                z = s >= t if t is not None else False
                new = self._run(1, state, np.where(z, 0.0, tau1), np.where(z, 0.0, tau2))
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
            bad = ~keepable(q1, q2, v1, v2, np.isfinite)
        if bad.any():
            arms = np.flatnonzero(bad)
            raise StateDiverged(f"the state of arm(s) {arms[:10].tolist()} diverged (more than "
                                f"{MAX_SPEED:g} rad/s or not finite) in the sample after t = "
                                f"{self.time_ns()[arms[0]] * 1e-9:.6f} s")
        self.q1, self.q2, self.v1, self.v2 = q1, q2, v1, v2
        self.effort[:, 0], self.effort[:, 1] = e1, e2
        self.samples = k + 1

    def _run(self, n, state, tau1, tau2, sl=slice(None)):
        """``n`` RK4 steps of the arms ``sl`` of ``state`` (their rows) under torques held
        constant (arrays or floats): numba's loop over the arms, or each arm on floats."""
        if n == 0:
            return state
        m = len(state[0])
        if self._nb is not None:
            out = np.empty((4, m))
            t1 = np.full(m, tau1) if isinstance(tau1, float) else np.ascontiguousarray(tau1)
            t2 = np.full(m, tau2) if isinstance(tau2, float) else np.ascontiguousarray(tau2)
            self._nb(n, *(np.ascontiguousarray(x) for x in state), t1, t2, self._table[sl], self.h, out)
            return tuple(out)
        runs = self._scalar[sl]
        lists = [x.tolist() for x in state]
        t1 = tau1.tolist() if not isinstance(tau1, float) else [tau1] * m
        t2 = tau2.tolist() if not isinstance(tau2, float) else [tau2] * m
        new = [run(n, a, b, c, d, e, f) for run, a, b, c, d, e, f in zip(runs, *lists, t1, t2)]
        return tuple(np.array(x, dtype=float) for x in zip(*new))
