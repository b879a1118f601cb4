"""twor_sim.model.dynamics against independent oracles, structural properties, and ArmParams.

Oracles (test/oracles.py): a sympy Euler–Lagrange derivation from T and V of the point
masses, and a Pinocchio model of the arm (CRBA, RNEA, ABA, nonLinearEffects,
computeGeneralizedGravity, energies). Neither reads the code's formulas.

Errors are compared relative to max(1, |oracle value|) per state: "1e-12" below means
twelve digits on values of any size.
"""

from __future__ import annotations

import math
import re
from dataclasses import FrozenInstanceError

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from oracles import PinocchioArm, each, sympy_arm
from twor_sim.model import dynamics as D
from twor_sim.model.dynamics import (
    ARRAY,
    SCALAR,
    ArmParams,
    coriolis,
    energy,
    forward_dynamics,
    gravity,
    inverse_dynamics,
    make_accel,
    make_gravity,
    make_manipulator,
    mass_matrix,
)

TOL = 1e-12  # agreement with the oracles, relative (see module docstring)
N_STATES = 40


def rel_err(actual, expected) -> float:
    """max over states of max|actual − expected| / max(1, max|expected|), leading axis = state."""
    a = np.asarray(actual, dtype=float)
    e = np.asarray(expected, dtype=float)
    assert a.shape == e.shape, (a.shape, e.shape)
    if a.ndim == 1 or a.shape == (2, 2):  # one state (batches here are never N = 2)
        a, e = a[None], e[None]
    a, e = a.reshape(len(a), -1), e.reshape(len(e), -1)
    return float(np.max(np.abs(a - e).max(axis=1) / np.maximum(1.0, np.abs(e).max(axis=1))))


def _param_sets():
    rng = np.random.default_rng(20240601)
    sets = [
        ArmParams(1.0, 1.0, 1.0, 1.0),
        ArmParams(1.0, 1.0, 1.0, 1.0, g=0.0),
        ArmParams(0.3, 4.0, 1.7, 0.25, g=-3.7),  # heavy tip, short second link, g flipped
    ]
    for _ in range(9):
        m1, m2 = rng.uniform(0.2, 5.0, 2)
        l1, l2 = rng.uniform(0.2, 2.0, 2)
        sets.append(ArmParams(m1, m2, l1, l2, g=rng.uniform(-20.0, 20.0)))
    return sets


PARAM_SETS = _param_sets()
PARAM_IDS = [f"p{i}" for i in range(len(PARAM_SETS))]


def random_states(seed: int, n: int = N_STATES):
    """(q, dq, ddq, tau), each (n, 2): angles over several turns, brisk velocities."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-3 * math.pi, 3 * math.pi, (n, 2))
    dq = rng.uniform(-5.0, 5.0, (n, 2))
    ddq = rng.uniform(-10.0, 10.0, (n, 2))
    tau = rng.uniform(-50.0, 50.0, (n, 2))
    q[0] = (0.0, 0.0)  # a few exact special configurations
    q[1] = (math.pi / 2, 0.0)
    q[2] = (-math.pi / 2, math.pi)
    return q, dq, ddq, tau


@pytest.fixture(scope="module")
def sym():
    return sympy_arm()


# ------------------------------------------------------------------- sympy oracle


def test_sympy_oracle_is_self_consistent(sym):
    """The oracle's C(θ, θ̇) from Christoffel symbols reproduces its own Cθ̇ from τ, and
    its Ṁ − 2C is skew-symmetric, symbolically (guards the oracle itself)."""
    sp = sym.sp
    s = sym.sym
    assert sp.simplify(s["C"] * sym.dq - s["Cdq"]) == sp.zeros(2, 1)
    N = s["Mdot"] - 2 * s["C"]
    assert sp.simplify(N + N.T) == sp.zeros(2, 2)
    assert sp.simplify(s["M"] - s["M"].T) == sp.zeros(2, 2)


@pytest.mark.parametrize("p", PARAM_SETS, ids=PARAM_IDS)
def test_batch_matches_sympy_euler_lagrange(p, sym):
    q, dq, ddq, tau = random_states(PARAM_SETS.index(p))
    assert rel_err(mass_matrix(q, p), each(lambda a: sym.mass_matrix(a, p), q)) < TOL
    assert rel_err(coriolis(q, dq, p), each(lambda a, b: sym.coriolis(a, b, p), q, dq)) < TOL
    assert rel_err(gravity(q, p), each(lambda a: sym.gravity(a, p), q)) < TOL
    assert rel_err(inverse_dynamics(q, dq, ddq, p),
                   each(lambda a, b, c: sym.inverse_dynamics(a, b, c, p), q, dq, ddq)) < TOL
    assert rel_err(forward_dynamics(q, dq, tau, p),
                   each(lambda a, b, c: sym.forward_dynamics(a, b, c, p), q, dq, tau)) < TOL
    T, V = energy(q, dq, p)
    assert T.shape == V.shape == (len(q),)
    assert rel_err(np.stack([T, V], -1), each(lambda a, b: sym.energy(a, b, p), q, dq)) < TOL


# --------------------------------------------------------------- pinocchio oracle


@pytest.mark.parametrize("p", PARAM_SETS, ids=PARAM_IDS)
def test_batch_matches_pinocchio(p):
    arm = PinocchioArm(p)
    q, dq, ddq, tau = random_states(100 + PARAM_SETS.index(p))
    assert rel_err(mass_matrix(q, p), each(arm.mass_matrix, q)) < TOL  # CRBA
    assert rel_err(inverse_dynamics(q, dq, ddq, p), each(arm.inverse_dynamics, q, dq, ddq)) < TOL  # RNEA
    assert rel_err(forward_dynamics(q, dq, tau, p), each(arm.forward_dynamics, q, dq, tau)) < TOL  # ABA
    assert rel_err(coriolis(q, dq, p) + gravity(q, p), each(arm.nonlinear_effects, q, dq)) < TOL
    assert rel_err(gravity(q, p), each(arm.gravity, q)) < TOL
    assert rel_err(coriolis(q, dq, p), each(arm.coriolis, q, dq)) < TOL
    T, V = energy(q, dq, p)
    assert rel_err(np.stack([T, V], -1), each(arm.energy, q, dq)) < TOL


@settings(derandomize=True, database=None, max_examples=60, deadline=None)
@given(
    m=st.tuples(st.floats(0.05, 20.0), st.floats(0.05, 20.0)),
    lengths=st.tuples(st.floats(0.05, 5.0), st.floats(0.05, 5.0)),
    g=st.floats(-30.0, 30.0),
    x=st.lists(st.floats(-10.0, 10.0), min_size=8, max_size=8),
)
def test_property_matches_pinocchio_for_any_parameters(m, lengths, g, x):
    """Any physical parameters (hypothesis, deterministic): RNEA, ABA and CRBA agree."""
    p = ArmParams(m[0], m[1], lengths[0], lengths[1], g)
    arm = PinocchioArm(p)
    q, dq, ddq, tau = (np.array(x[i:i + 2]) for i in (0, 2, 4, 6))
    tau = tau * 10.0
    M = mass_matrix(q, p)
    assert rel_err(M, arm.mass_matrix(q)) < TOL
    assert rel_err(inverse_dynamics(q, dq, ddq, p), arm.inverse_dynamics(q, dq, ddq)) < TOL
    # ABA's and ours are both backward-stable solves with M: compare relative to the
    # conditioning, which hypothesis may push far (e.g. m1 ≪ m2, θ2 ≈ 0).
    expected = arm.forward_dynamics(q, dq, tau)
    assert rel_err(forward_dynamics(q, dq, tau, p), expected) < TOL * np.linalg.cond(M)


# ---------------------------------------------------------- single state vs batch


@pytest.mark.parametrize("p", PARAM_SETS[:4], ids=PARAM_IDS[:4])
def test_single_states_shapes_and_values(p, sym):
    arm = PinocchioArm(p)
    q, dq, ddq, tau = random_states(7, n=6)
    for i in range(len(q)):
        qi, dqi, ddqi, ti = q[i], dq[i], ddq[i], tau[i]
        M = mass_matrix(qi, p)
        assert M.shape == (2, 2)
        assert rel_err(M, sym.mass_matrix(qi, p)) < TOL
        for got, want in [
            (coriolis(qi, dqi, p), sym.coriolis(qi, dqi, p)),
            (gravity(qi, p), arm.gravity(qi)),
            (forward_dynamics(qi, dqi, ti, p), arm.forward_dynamics(qi, dqi, ti)),
            (inverse_dynamics(qi, dqi, ddqi, p), arm.inverse_dynamics(qi, dqi, ddqi)),
        ]:
            assert got.shape == (2,)
            assert rel_err(got, want) < TOL
        T, V = energy(qi, dqi, p)
        assert type(T) is float and type(V) is float
        assert rel_err([T, V], arm.energy(qi, dqi)) < TOL
    # Plain lists and tuples are accepted as single states.
    assert mass_matrix([0.1, 0.2], p).shape == (2, 2)
    assert gravity((0.1, 0.2), p).shape == (2,)


def test_batch_equals_loop_of_singles():
    p = PARAM_SETS[4]
    q, dq, ddq, tau = random_states(11)

    def loop(fn, *args):
        return np.stack([fn(*(a[i] for a in args), p) for i in range(len(args[0]))])

    def same(batch, singles):
        # Round-off only (numpy may take SIMD paths for long arrays).
        np.testing.assert_allclose(batch, singles, rtol=4e-16 * 8, atol=1e-15)

    same(mass_matrix(q, p), loop(mass_matrix, q))
    same(coriolis(q, dq, p), loop(coriolis, q, dq))
    same(gravity(q, p), loop(gravity, q))
    same(forward_dynamics(q, dq, tau, p), loop(forward_dynamics, q, dq, tau))
    same(inverse_dynamics(q, dq, ddq, p), loop(inverse_dynamics, q, dq, ddq))
    T, V = energy(q, dq, p)
    singles = np.array([energy(q[i], dq[i], p) for i in range(len(q))])
    same(np.stack([T, V], -1), singles)
    # A batch of one keeps its batch shape.
    assert mass_matrix(q[:1], p).shape == (1, 2, 2)
    assert forward_dynamics(q[:1], dq[:1], tau[:1], p).shape == (1, 2)
    assert energy(q[:1], dq[:1], p)[0].shape == (1,)


@pytest.mark.parametrize("bad", [[1.0], [1.0, 2.0, 3.0], np.zeros((3, 3)), np.zeros((2, 3))])
def test_wrong_shapes_raise(bad):
    p = PARAM_SETS[0]
    ok = np.zeros(2)
    with pytest.raises(ValueError, match="shape"):
        mass_matrix(bad, p)
    with pytest.raises(ValueError, match="shape"):
        forward_dynamics(ok, bad, ok, p)
    with pytest.raises(ValueError, match="shape"):
        inverse_dynamics(ok, ok, bad, p)
    with pytest.raises(ValueError, match="shape"):
        energy(ok, bad, p)


# ------------------------------------------------------------ make_accel hot path


@pytest.mark.parametrize("p", PARAM_SETS, ids=PARAM_IDS)
def test_make_accel_scalar_matches_oracles(p, sym):
    accel = make_accel(p)  # SCALAR is the default
    assert make_accel(p, SCALAR) is not accel  # a fresh closure each time, same maths
    arm = PinocchioArm(p)
    q, dq, _, tau = random_states(13, n=25)
    for i in range(len(q)):
        args = (*(float(v) for v in q[i]), *(float(v) for v in dq[i]), *(float(v) for v in tau[i]))
        a = accel(*args)
        assert isinstance(a, tuple) and len(a) == 2 and all(type(x) is float for x in a)
        assert rel_err(a, sym.forward_dynamics(q[i], dq[i], tau[i], p)) < TOL
        assert rel_err(a, arm.forward_dynamics(q[i], dq[i], tau[i])) < TOL


@pytest.mark.parametrize("p", PARAM_SETS[:6], ids=PARAM_IDS[:6])
def test_make_accel_array_matches_oracles_and_public_front(p, sym):
    accel = make_accel(p, ARRAY)
    q, dq, _, tau = random_states(17)
    a1, a2 = accel(q[:, 0], q[:, 1], dq[:, 0], dq[:, 1], tau[:, 0], tau[:, 1])
    assert a1.shape == a2.shape == (len(q),)
    got = np.stack([a1, a2], -1)
    assert rel_err(got, each(lambda a, b, c: sym.forward_dynamics(a, b, c, p), q, dq, tau)) < TOL
    assert rel_err(got, forward_dynamics(q, dq, tau, p)) < 1e-14
    # Scalar torques broadcast over a batch of states.
    b1, b2 = accel(q[:, 0], q[:, 1], dq[:, 0], dq[:, 1], 1.5, -0.5)
    want = forward_dynamics(q, dq, np.broadcast_to([1.5, -0.5], q.shape), p)
    assert rel_err(np.stack([b1, b2], -1), want) < 1e-14


@pytest.mark.parametrize("p", PARAM_SETS, ids=PARAM_IDS)
def test_make_gravity_and_make_manipulator_match_oracles_and_public_front(p, sym):
    """The controllers' float paths: G, and (M, h = Cθ̇ + G) with M a + h the inverse
    dynamics (Pinocchio's RNEA with that acceleration); G bit for bit the front's."""
    grav, terms = make_gravity(p), make_manipulator(p)
    arm = PinocchioArm(p)
    q, dq, ddq, _ = random_states(29, n=25)
    for i in range(len(q)):
        q1, q2, v1, v2, a1, a2 = (float(x) for x in (*q[i], *dq[i], *ddq[i]))
        g = grav(q1, q2)
        assert all(type(x) is float for x in g) and g == tuple(gravity(q[i], p))
        (m11, m12, m22), (h1, h2) = terms(q1, q2, v1, v2)
        np.testing.assert_array_equal([[m11, m12], [m12, m22]], mass_matrix(q[i], p))
        assert rel_err((h1, h2), coriolis(q[i], dq[i], p) + gravity(q[i], p)) < 1e-15
        tau = (m11 * a1 + m12 * a2 + h1, m12 * a1 + m22 * a2 + h2)
        assert rel_err(tau, arm.inverse_dynamics(q[i], dq[i], ddq[i])) < TOL
        assert rel_err(tau, sym.inverse_dynamics(q[i], dq[i], ddq[i], p)) < TOL


def test_every_public_name_is_listed():
    """What other modules use from dynamics is public and in __all__ (no private imports)."""
    for name in ("make_accel", "make_gravity", "make_manipulator", "make_canonical", "ArmParams"):
        assert name in D.__all__ and hasattr(D, name)


# -------------------------------------------------------------------- properties


@pytest.mark.parametrize("p", PARAM_SETS, ids=PARAM_IDS)
def test_mass_matrix_symmetric_positive_definite_with_known_determinant(p):
    q = random_states(19, n=200)[0]
    q[3] = (0.3, 0.0)  # θ2 = 0 and π: the extremes of det M
    q[4] = (0.3, math.pi)
    M = mass_matrix(q, p)
    assert np.array_equal(M, np.swapaxes(M, -1, -2))
    assert np.all(np.linalg.eigvalsh(M) > 0.0)
    det = np.linalg.det(M)
    expected = p.l1**2 * p.l2**2 * p.m2 * (p.m1 + p.m2 * np.sin(q[:, 1]) ** 2)
    np.testing.assert_allclose(det, expected, rtol=1e-11)
    assert np.all(expected > 0.0)


def _dM_dq(q, p, h=1e-6):
    """∂M/∂θ_k of the code's mass_matrix by central differences, shape (2, 2, 2)[k]."""
    out = []
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        out.append((mass_matrix(q + e, p) - mass_matrix(q - e, p)) / (2 * h))
    return np.array(out)


@pytest.mark.parametrize("p", PARAM_SETS[:6], ids=PARAM_IDS[:6])
def test_christoffel_coriolis_and_skew_symmetry_from_code_mass_matrix(p, sym):
    """Build C(θ, θ̇) in the test from Christoffel symbols of the *code's* M (central
    differences), then: C θ̇ equals coriolis(), and Ṁ − 2C is skew-symmetric
    (zᵀ(Ṁ − 2C)z = 0 for every z)."""
    q, dq, _, _ = random_states(23, n=20)
    rng = np.random.default_rng(5)
    for i in range(len(q)):
        dM = _dM_dq(q[i], p)
        C = np.zeros((2, 2))
        for a in range(2):
            for b in range(2):
                C[a, b] = sum(0.5 * (dM[k][a, b] + dM[b][a, k] - dM[a][b, k]) * dq[i, k] for k in range(2))
        Mdot = sum(dM[k] * dq[i, k] for k in range(2))
        # ... and Ṁ independently, by differencing M along the motion direction.
        h = 1e-6
        Mdot_path = (mass_matrix(q[i] + h * dq[i], p) - mass_matrix(q[i] - h * dq[i], p)) / (2 * h)
        scale = max(1.0, np.abs(Mdot).max())
        assert np.abs(Mdot - Mdot_path).max() < 1e-7 * scale
        assert rel_err(C @ dq[i], coriolis(q[i], dq[i], p)) < 1e-7
        N = Mdot - 2.0 * C
        assert np.abs(N + N.T).max() < 1e-7 * scale
        z = rng.normal(size=2)
        assert abs(z @ N @ z) < 1e-7 * scale * (z @ z)
        # The symbolic oracle's exact C and Ṁ agree with those built from the code.
        assert np.abs(C - sym.christoffel_matrix(q[i], dq[i], p)).max() < 1e-7 * scale
        assert np.abs(Mdot - sym.mass_matrix_dot(q[i], dq[i], p)).max() < 1e-7 * scale
        assert rel_err(sym.christoffel_matrix(q[i], dq[i], p) @ dq[i], coriolis(q[i], dq[i], p)) < TOL


@pytest.mark.parametrize("p", PARAM_SETS, ids=PARAM_IDS)
def test_inverse_and_forward_dynamics_are_inverses(p):
    q, dq, ddq, tau = random_states(29, n=100)
    M = mass_matrix(q, p)
    cond = np.linalg.cond(M)[:, None]
    h = coriolis(q, dq, p) + gravity(q, p)
    scale_t = np.maximum(1.0, np.abs(tau).max(1, keepdims=True) + np.abs(h).max(1, keepdims=True))
    back = inverse_dynamics(q, dq, forward_dynamics(q, dq, tau, p), p)
    assert np.all(np.abs(back - tau) <= 1e-14 * cond * scale_t)
    fwd = forward_dynamics(q, dq, inverse_dynamics(q, dq, ddq, p), p)
    assert np.all(np.abs(fwd - ddq) <= 1e-14 * cond * np.maximum(1.0, np.abs(ddq).max(1, keepdims=True)) * 10)
    # Gravity compensation: τ = G(θ) holds the arm still.
    still = forward_dynamics(q, np.zeros_like(dq), gravity(q, p), p)
    assert np.abs(still).max() < 1e-12 * max(1.0, abs(p.g)) * cond.max()


@settings(derandomize=True, database=None, max_examples=100, deadline=None)
@given(
    m=st.tuples(st.floats(0.01, 100.0), st.floats(0.01, 100.0)),
    lengths=st.tuples(st.floats(0.01, 10.0), st.floats(0.01, 10.0)),
    g=st.floats(-50.0, 50.0),
    x=st.lists(st.floats(-20.0, 20.0), min_size=6, max_size=6),
)
def test_property_round_trip_and_spd(m, lengths, g, x):
    p = ArmParams(m[0], m[1], lengths[0], lengths[1], g)
    q, dq, tau = np.array(x[0:2]), np.array(x[2:4]), np.array(x[4:6])
    M = mass_matrix(q, p)
    assert M[0, 1] == M[1, 0]
    assert np.linalg.det(M) > 0.0 and M[0, 0] > 0.0  # Sylvester: positive definite
    det = p.l1**2 * p.l2**2 * p.m2 * (p.m1 + p.m2 * math.sin(q[1]) ** 2)
    assert math.isclose(M[0, 0] * M[1, 1] - M[0, 1] ** 2, det, rel_tol=1e-9 * np.linalg.cond(M))
    h = np.abs(coriolis(q, dq, p) + gravity(q, p)).max()
    back = inverse_dynamics(q, dq, forward_dynamics(q, dq, tau, p), p)
    assert np.abs(back - tau).max() <= 1e-13 * np.linalg.cond(M) * max(1.0, np.abs(tau).max() + h)


@pytest.mark.parametrize("p", PARAM_SETS[:6], ids=PARAM_IDS[:6])
def test_energy_consistency(p):
    """T = ½ θ̇ᵀMθ̇ and G = ∂V/∂θ (central differences of energy())."""
    q, dq, _, _ = random_states(31, n=30)
    T, V = energy(q, dq, p)
    np.testing.assert_allclose(T, 0.5 * np.einsum("ni,nij,nj->n", dq, mass_matrix(q, p), dq),
                               rtol=1e-13, atol=1e-13)
    assert np.all(T >= 0.0)
    h = 1e-6
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        dV = (energy(q + e, dq, p)[1] - energy(q - e, dq, p)[1]) / (2 * h)
        np.testing.assert_allclose(dV, gravity(q, p)[:, k], atol=1e-7 * max(1.0, abs(p.g)) * 10)


def test_worked_examples_by_hand():
    """Configurations whose answers follow from the geometry, not from the formulas."""
    p = ArmParams(2.0, 3.0, 0.5, 0.25, g=10.0)
    # Arm straight out along +x: both masses at y = 0, V = 0; M11 = Σ m r² about the base.
    T, V = energy([0.0, 0.0], [1.0, 0.0], p)
    I_base = 2.0 * 0.5**2 + 3.0 * 0.75**2
    assert math.isclose(V, 0.0, abs_tol=1e-15)
    assert math.isclose(T, 0.5 * I_base, rel_tol=1e-15)
    assert math.isclose(mass_matrix([0.0, 0.0], p)[0, 0], I_base, rel_tol=1e-15)
    # Arm straight up: V = g Σ m y; gravity torque zero (lever arm zero).
    T, V = energy([math.pi / 2, 0.0], [0.0, 0.0], p)
    assert math.isclose(V, 10.0 * (2.0 * 0.5 + 3.0 * 0.75), rel_tol=1e-15)
    assert np.abs(gravity([math.pi / 2, 0.0], p)).max() < 1e-13
    # Horizontal arm: gravity torques are weight × horizontal lever arm.
    np.testing.assert_allclose(gravity([0.0, 0.0], p), [10.0 * (2.0 * 0.5 + 3.0 * 0.75), 10.0 * 3.0 * 0.25],
                               rtol=1e-15)
    # Released at rest from horizontal: the arm starts to fall (θ̈1 < 0), finitely.
    a = forward_dynamics([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], p)
    assert a[0] < 0.0 and np.all(np.isfinite(a))
    # Free spin without gravity at θ̇ = (ω, 0), straight arm: the centripetal pull is
    # along the link, so no elbow torque is needed and inverse dynamics gives zero.
    p0 = ArmParams(2.0, 3.0, 0.5, 0.25, g=0.0)
    assert np.abs(inverse_dynamics([0.7, 0.0], [4.0, 0.0], [0.0, 0.0], p0)).max() < 1e-13


# ---------------------------------------------------------------------- ArmParams

FIELDS = ("m1", "m2", "l1", "l2", "g")
GOOD = dict(m1=1.0, m2=2.0, l1=0.5, l2=0.75, g=9.81)
BAD_ANY = [math.nan, math.inf, -math.inf, "1.0", None, True, False, [1.0], 1j, np.bool_(True)]
BAD_POSITIVE = [0, 0.0, -0.0, -1.0, -1e-300]


@pytest.mark.parametrize(
    "field,value",
    [(f, v) for f in FIELDS for v in BAD_ANY] + [(f, v) for f in FIELDS[:4] for v in BAD_POSITIVE],
)
def test_armparams_rejects_bad_values_naming_the_field(field, value):
    kwargs = dict(GOOD, **{field: value})
    with pytest.raises(ValueError) as err:
        ArmParams(**kwargs)
    assert re.search(rf"\b{field}\b", str(err.value)), str(err.value)


def test_armparams_accepts_and_normalises_good_values():
    p = ArmParams(1, np.float32(2.0), np.int64(3), 0.5, g=0)
    assert (p.m1, p.m2, p.l1, p.l2, p.g) == (1.0, 2.0, 3.0, 0.5, 0.0)
    assert all(type(getattr(p, f)) is float for f in FIELDS)
    assert ArmParams(1.0, 1.0, 1.0, 1.0).g == 9.81
    assert ArmParams(1.0, 1.0, 1.0, 1.0, g=-9.81).g == -9.81  # any sign of g
    assert ArmParams(1, 1, 1, 1) == ArmParams(1.0, 1.0, 1.0, 1.0)
    assert hash(ArmParams(1, 1, 1, 1)) == hash(ArmParams(1.0, 1.0, 1.0, 1.0))


def test_armparams_is_frozen():
    p = ArmParams(1.0, 1.0, 1.0, 1.0)
    for f in FIELDS:
        with pytest.raises(FrozenInstanceError):
            setattr(p, f, 2.0)
    assert p == ArmParams(1.0, 1.0, 1.0, 1.0)


def test_public_api():
    for name in ("ArmParams", "mass_matrix", "coriolis", "gravity", "forward_dynamics",
                 "inverse_dynamics", "energy"):
        assert name in D.__all__ and callable(getattr(D, name))
