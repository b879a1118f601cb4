"""twor_sim.model.integrators: accuracy, energy behaviour, convergence order, batch path, validation.

References are independent of the code under test: a textbook RK4 written in
test/oracles.py over the sympy-derived forward dynamics, and a naive semi-implicit Euler
written here (the contrast that shows the energy-drift test can fail).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from oracles import rk4_reference, sympy_arm
from twor_sim.model.dynamics import ARRAY, ArmParams, energy, make_accel, mass_matrix
from twor_sim.model.integrators import INTEGRATORS, make_stepper

UNIT = ArmParams(1.0, 1.0, 1.0, 1.0, g=9.81)
OTHER = ArmParams(1.2, 0.8, 0.9, 1.1, g=9.81)
RELEASE = (0.3, -0.5, 0.0, 0.0)  # θ = (0.3, −0.5) at rest


def run(step, state, n, torque=(0.0, 0.0), every=1):
    """Trajectory of ``n`` steps (every ``every``-th state kept), shape (n // every + 1, 4)."""
    t1, t2 = torque
    s = tuple(state)
    out = [s]
    for k in range(1, n + 1):
        s = step(*s, t1, t2)
        if k % every == 0:
            out.append(s)
    return np.array(out)


def total_energy(traj, p):
    T, V = energy(traj[:, :2], traj[:, 2:], p)
    return T + V


def naive_semi_implicit_euler(p, dt):
    """v += a dt; q += v dt in (θ, θ̇) — *not* symplectic for this arm (M depends on θ)."""
    accel = make_accel(p)

    def step(q1, q2, v1, v2, t1, t2):
        a1, a2 = accel(q1, q2, v1, v2, t1, t2)
        v1, v2 = v1 + dt * a1, v2 + dt * a2
        return q1 + dt * v1, q2 + dt * v2, v1, v2

    return step


# ------------------------------------------------------------------------- energy


def test_rk4_conserves_energy_over_10_s():
    dt, n = 1e-3, 10_000
    traj = run(make_stepper("rk4", UNIT, dt), RELEASE, n)
    E = total_energy(traj, UNIT)
    assert np.max(np.abs(E - E[0])) <= 1e-9
    # Not vacuous: the arm really swings (a large exchange of T and V).
    T, _ = energy(traj[:, :2], traj[:, 2:], UNIT)
    assert T.max() > 5.0
    assert np.ptp(traj[:, 0]) > 1.0


def _drift_stats(E, dt_sample):
    dE = E - E[0]
    tenth = len(dE) // 10
    first, last = np.max(np.abs(dE[:tenth])), np.max(np.abs(dE[-tenth:]))
    slope = np.polyfit(np.arange(len(dE)) * dt_sample, dE, 1)[0]
    return first, last, slope, np.max(np.abs(dE))


def test_symplectic_euler_energy_bounded_without_trend_and_naive_euler_drifts():
    """100 s at dt = 1 ms, τ = 0: symplectic Euler's energy error is as large in the last
    tenth as in the first and its linear trend is nil; the naive semi-implicit Euler in
    (θ, θ̇), same dt, same start, drifts steadily (so this test can tell them apart)."""
    dt, n, every = 1e-3, 100_000, 10
    duration = n * dt
    E = total_energy(run(make_stepper("symplectic_euler", UNIT, dt), RELEASE, n, every=every), UNIT)
    first, last, slope, worst = _drift_stats(E, dt * every)
    assert 0.8 < last / first < 1.25
    assert abs(slope) * duration < 0.05 * worst  # trend over the run ≪ the oscillation
    assert worst < 0.1  # O(dt) error, small

    En = total_energy(run(naive_semi_implicit_euler(UNIT, dt), RELEASE, n, every=every), UNIT)
    n_first, n_last, n_slope, n_worst = _drift_stats(En, dt * every)
    assert n_slope > 0.02  # J/s: a clear, steady gain of energy
    assert n_last > 5.0 * n_first
    assert n_slope * duration > 50.0 * abs(slope) * duration + worst
    assert worst < 0.1 * n_worst


def test_symplectic_euler_energy_error_is_first_order_in_dt():
    amplitudes = []
    for dt in (2e-3, 1e-3, 5e-4):
        step = make_stepper("symplectic_euler", UNIT, dt)
        E = total_energy(run(step, RELEASE, round(5.0 / dt), every=5), UNIT)
        amplitudes.append(np.max(np.abs(E - E[0])))
    ratios = np.array(amplitudes[:-1]) / np.array(amplitudes[1:])
    assert np.all((1.7 < ratios) & (ratios < 2.3)), ratios


def _canonical_map_jacobian(step, p, x, h=1e-6):
    """Jacobian of one step as a map (θ, p) → (θ⁺, p⁺), p = M(θ)θ̇, by central differences."""

    def to_canon(s):
        q = np.array(s[:2])
        return np.concatenate([q, mass_matrix(q, p) @ np.array(s[2:])])

    def from_canon(z):
        q = z[:2]
        return np.concatenate([q, np.linalg.solve(mass_matrix(q, p), z[2:])])

    z0 = to_canon(x)
    J = np.empty((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        fp = to_canon(step(*from_canon(z0 + e), 0.0, 0.0))
        fm = to_canon(step(*from_canon(z0 - e), 0.0, 0.0))
        J[:, j] = (fp - fm) / (2 * h)
    return J


def test_symplectic_euler_map_is_symplectic_and_naive_euler_is_not():
    """Jᵀ Ω J = Ω for the one-step map in canonical coordinates (θ, p)."""
    dt = 0.01
    Omega = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.eye(2), np.zeros((2, 2))]])
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = (*rng.uniform(-2, 2, 2), *rng.uniform(-3, 3, 2))
        J = _canonical_map_jacobian(make_stepper("symplectic_euler", OTHER, dt), OTHER, x)
        assert np.abs(J.T @ Omega @ J - Omega).max() < 1e-7
        Jn = _canonical_map_jacobian(naive_semi_implicit_euler(OTHER, dt), OTHER, x)
        assert np.abs(Jn.T @ Omega @ Jn - Omega).max() > 1e-4


# ------------------------------------------------------------- accuracy and order


def test_rk4_step_is_the_textbook_rk4_over_independent_dynamics():
    """Same dt, same scheme, independent dynamics: agreement to round-off."""
    dt, n = 1e-3, 1000
    tau, b = (1.5, -0.7), (0.2, 0.05)
    x0 = (0.3, -0.5, 1.0, -2.0)
    ref = rk4_reference(sympy_arm().accel(OTHER), x0, dt, n, tau, b)
    got = run(make_stepper("rk4", OTHER, dt, b), x0, n, tau)
    assert np.abs(got - ref).max() < 1e-11


def test_symplectic_euler_step_matches_an_independent_implementation():
    """One step of the documented scheme, solved here with the sympy oracle's M, ∂M/∂θ, G:
    p⁺ = p + dt (τ − b v⁺ + ½ v⁺ᵀ ∂M/∂θ v⁺ − G(θ)),  v⁺ = M(θ)⁻¹p⁺,  θ⁺ = θ + dt v⁺."""
    sym = sympy_arm()
    p, dt, b = OTHER, 0.01, np.array([0.3, 0.1])
    rng = np.random.default_rng(8)
    for _ in range(10):
        q = rng.uniform(-3, 3, 2)
        v = rng.uniform(-4, 4, 2)
        tau = rng.uniform(-5, 5, 2)
        M = sym.mass_matrix(q, p)
        dM = [sym.mass_matrix_dot(q, e, p) for e in np.eye(2)]  # ∂M/∂θ_k
        G = sym.gravity(q, p)
        mom = M @ v
        w = v.copy()
        for _ in range(200):
            force = np.array([0.5 * w @ dM[k] @ w for k in range(2)]) - G
            w_new = np.linalg.solve(M, mom + dt * (tau - b * w + force))
            if np.abs(w_new - w).max() < 1e-16:
                break
            w = w_new
        P = M @ w_new
        q_new = q + dt * w_new
        v_new = np.linalg.solve(sym.mass_matrix(q_new, p), P)
        got = make_stepper("symplectic_euler", p, dt, tuple(b))(*q, *v, *tau)
        np.testing.assert_allclose(got, [*q_new, *v_new], rtol=1e-13, atol=1e-13)


@pytest.fixture(scope="module")
def order_reference():
    """A fine textbook-RK4 solution over the sympy dynamics: 1 s, with torque and spin."""
    x0, tau = (0.3, -0.5, 1.0, -2.0), (1.5, -0.7)
    n = 3200
    ref = rk4_reference(sympy_arm().accel(OTHER), x0, 1.0 / n, n, tau)[-1]
    return x0, tau, ref


def _order(name, ns, order_reference):
    x0, tau, ref = order_reference
    errs = []
    for n in ns:
        step = make_stepper(name, OTHER, 1.0 / n)
        s = x0
        for _ in range(n):
            s = step(*s, *tau)
        errs.append(np.abs(np.array(s) - ref).max())
    errs = np.array(errs)
    pairwise = np.log2(errs[:-1] / errs[1:])
    fit = np.polyfit(np.log(1.0 / np.array(ns)), np.log(errs), 1)[0]
    return errs, pairwise, fit


def test_rk4_converges_with_order_4(order_reference):
    errs, pairwise, fit = _order("rk4", [25, 50, 100, 200], order_reference)
    assert np.all((3.7 < pairwise) & (pairwise < 4.3)), (errs, pairwise)
    assert 3.8 < fit < 4.2
    assert errs[-1] < 1e-6


def test_symplectic_euler_converges_with_order_1(order_reference):
    errs, pairwise, fit = _order("symplectic_euler", [100, 200, 400, 800, 1600], order_reference)
    assert np.all((0.9 < pairwise) & (pairwise < 1.1)), (errs, pairwise)
    assert 0.9 < fit < 1.1


# ------------------------------------------------------------- damping and work


@pytest.mark.parametrize("name,rel_tol", [("rk4", 1e-9), ("symplectic_euler", 1e-3)])
def test_damping_dissipates_energy_monotonically_at_rate_b_dq2(name, rel_tol):
    dt, n, b = 1e-3, 10_000, (0.3, 0.2)
    traj = run(make_stepper(name, OTHER, dt, b), RELEASE, n)
    E = total_energy(traj, OTHER)
    assert np.all(np.diff(E) <= 1e-12)  # never gains energy
    assert E[0] - E[-1] > 1.0  # and really loses it
    # E(0) − E(T) = ∫ Σ b_i θ̇_i² dt  (Simpson's rule on the trajectory; n even)
    P = b[0] * traj[:, 2] ** 2 + b[1] * traj[:, 3] ** 2
    w = np.ones(n + 1)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    dissipated = dt / 3.0 * np.sum(w * P)
    assert abs((E[0] - E[-1]) - dissipated) <= rel_tol * dissipated
    if name == "rk4":
        # ... and locally, over every pair of steps (Simpson): E_k − E_{k+2} = ∫ P.
        local = dt / 3.0 * (P[:-2] + 4.0 * P[1:-1] + P[2:])
        assert np.abs((E[:-2] - E[2:]) - local).max() < 1e-10 * P.max()


@pytest.mark.parametrize("name,rel_tol", [("rk4", 1e-10), ("symplectic_euler", 3e-3)])
def test_constant_torque_work_energy(name, rel_tol):
    """ΔE = ∫ τ·θ̇ dt = τ·Δθ for constant τ (no damping)."""
    tau = (3.0, -1.0)
    traj = run(make_stepper(name, OTHER, 1e-3), RELEASE, 5000, tau)
    E = total_energy(traj, OTHER)
    work = tau[0] * (traj[-1, 0] - traj[0, 0]) + tau[1] * (traj[-1, 1] - traj[0, 1])
    assert abs(work) > 5.0
    assert abs((E[-1] - E[0]) - work) <= rel_tol * abs(work)


def test_rk4_piecewise_torque_and_damping_energy_balance():
    """ΔE = Σ_k τ_k·(θ_{k+1} − θ_k) − ∫ Σ b θ̇² dt with τ held over each step."""
    dt, n, b = 1e-3, 4000, (0.1, 0.05)
    rng = np.random.default_rng(4)
    taus = rng.uniform(-4.0, 4.0, (n // 100, 2)).repeat(100, axis=0)  # new torque every 0.1 s
    step = make_stepper("rk4", OTHER, dt, b)
    s, traj = RELEASE, [RELEASE]
    for k in range(n):
        s = step(*s, *taus[k])
        traj.append(s)
    traj = np.array(traj)
    E = total_energy(traj, OTHER)
    work = np.sum(taus * np.diff(traj[:, :2], axis=0))
    P = b[0] * traj[:, 2] ** 2 + b[1] * traj[:, 3] ** 2
    w = np.ones(n + 1)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    dissipated = dt / 3.0 * np.sum(w * P)
    scale = abs(work) + dissipated
    assert abs((E[-1] - E[0]) - (work - dissipated)) < 1e-8 * scale


# --------------------------------------------------------------------- batch path


@pytest.mark.parametrize("name", sorted(INTEGRATORS))
def test_batch_path_equals_scalar_path_arm_by_arm(name):
    n_arms, n_steps, b = 40, 300, (0.2, 0.1)
    rng = np.random.default_rng(6)
    x0 = np.column_stack([rng.uniform(-3, 3, (n_arms, 2)), rng.uniform(-3, 3, (n_arms, 2))])
    tau = rng.uniform(-10, 10, (n_arms, 2))
    batch = make_stepper(name, OTHER, 2e-3, b, backend=ARRAY)
    s = tuple(x0.T.copy())
    for _ in range(n_steps):
        s = batch(*s, tau[:, 0], tau[:, 1])
    got = np.column_stack(s)
    assert got.shape == (n_arms, 4)
    scalar = make_stepper(name, OTHER, 2e-3, b)
    for i in range(n_arms):
        r = tuple(float(v) for v in x0[i])
        for _ in range(n_steps):
            r = scalar(*r, float(tau[i, 0]), float(tau[i, 1]))
        np.testing.assert_allclose(got[i], r, rtol=1e-12, atol=1e-12)
    # Sanity: the arms did move (the comparison is not between two copies of x0).
    assert np.abs(got - x0).min() > 1e-6


def textbook_rk4(params, dt, damping):
    """RK4 by its Butcher tableau over make_accel, damping −b θ̇ in each stage (the oracle
    of the scheme's code: k1..k4, then x + h/6 (k1 + 2 (k2 + k3) + k4))."""
    accel = make_accel(params)
    b1, b2 = damping

    def f(q1, q2, v1, v2, t1, t2):
        return (v1, v2, *accel(q1, q2, v1, v2, t1 - b1 * v1, t2 - b2 * v2))

    def step(q1, q2, v1, v2, t1, t2):
        x = (q1, q2, v1, v2)
        k1 = f(*x, t1, t2)
        k2 = f(*(xi + 0.5 * dt * ki for xi, ki in zip(x, k1)), t1, t2)
        k3 = f(*(xi + 0.5 * dt * ki for xi, ki in zip(x, k2)), t1, t2)
        k4 = f(*(xi + dt * ki for xi, ki in zip(x, k3)), t1, t2)
        return tuple(xi + dt / 6.0 * (a + 2.0 * (b + c) + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4))

    return step


def test_the_rk4_stepper_gives_the_textbook_rk4s_floats_bit_for_bit():
    """The simulator's hot path (rk4 over accel, n steps in one call) against RK4 written
    from its tableau over make_accel: the same floats exactly, from random states, torques
    and damping, for one step and for runs of n; and run_steps() of a stepper without a
    loop of its own repeats it."""
    from twor_sim.model.integrators import run_steps

    rng = np.random.default_rng(21)
    for params in (UNIT, OTHER, ArmParams(0.3, 2.0, 0.5, 1.7, g=3.7)):
        for _ in range(200):
            dt = float(rng.choice([1e-3, 2e-3, 1e-4]))
            b = tuple(float(x) for x in rng.uniform(0.0, 1.0, 2)) if rng.random() < 0.5 else (0.0, 0.0)
            staged, fused = textbook_rk4(params, dt, b), make_stepper("rk4", params, dt, b)
            x = tuple(float(v) for v in rng.uniform(-4.0, 4.0, 4))
            tau = tuple(float(v) for v in rng.uniform(-20.0, 20.0, 2))
            n = int(rng.integers(1, 25))
            want = x
            for _ in range(n):
                want = staged(*want, *tau)
            assert fused.run(n, *x, *tau) == want
            assert run_steps(fused)(n, *x, *tau) == want
            assert fused(*x, *tau) == staged(*x, *tau)
            assert run_steps(staged)(n, *x, *tau) == want  # (the generic repeat)
    assert fused.run(0, *x, *tau) == x


@pytest.mark.parametrize("name", sorted(INTEGRATORS))
def test_batch_path_broadcasts_scalar_torque(name):
    rng = np.random.default_rng(9)
    x0 = rng.uniform(-1, 1, (5, 4))
    batch = make_stepper(name, UNIT, 1e-3, backend=ARRAY)
    scalar = make_stepper(name, UNIT, 1e-3)
    got = np.column_stack(batch(*x0.T, 0.5, -0.25))
    for i in range(5):
        np.testing.assert_allclose(got[i], scalar(*x0[i], 0.5, -0.25), rtol=1e-13, atol=1e-14)


# --------------------------------------------------------------------- validation


def test_integrator_names():
    assert {"rk4", "symplectic_euler"} <= set(INTEGRATORS)
    for name in INTEGRATORS:
        out = make_stepper(name, UNIT, 1e-3)(*RELEASE, 0.0, 0.0)
        assert len(out) == 4 and all(isinstance(v, float) and math.isfinite(v) for v in out)


@pytest.mark.parametrize("name", ["euler", "RK4", "", "symplectic", "rk4 "])
def test_unknown_integrator_raises(name):
    with pytest.raises(ValueError, match="integrator"):
        make_stepper(name, UNIT, 1e-3)


@pytest.mark.parametrize("dt", [0.0, -0.0, -1e-3, math.nan, math.inf, -math.inf])
def test_bad_dt_raises(dt):
    for name in INTEGRATORS:
        with pytest.raises(ValueError, match="dt"):
            make_stepper(name, UNIT, dt)


@pytest.mark.parametrize("damping", [(-0.1, 0.0), (0.0, -1e-9), (math.nan, 0.0), (0.0, math.inf),
                                     (0.0,), (0.0, 0.0, 0.0), ()])
def test_bad_damping_raises(damping):
    for name in INTEGRATORS:
        with pytest.raises(ValueError, match="damping"):
            make_stepper(name, UNIT, 1e-3, damping)


def test_zero_damping_and_zero_gravity_free_spin_is_exact():
    """No gravity, no torque, straight arm spinning: θ1 advances by ω t, θ2 stays 0."""
    p = ArmParams(1.0, 2.0, 0.5, 0.7, g=0.0)
    for name in INTEGRATORS:
        traj = run(make_stepper(name, p, 1e-3), (0.0, 0.0, 2.0, 0.0), 1000)
        assert abs(traj[-1, 0] - 2.0) < 1e-10
        assert np.abs(traj[:, 1]).max() < 1e-12
        assert np.abs(traj[:, 2] - 2.0).max() < 1e-10
