"""Coulomb friction and joint stops as terms of the ODE (twor_sim.model.joint_loads and the
integrators' loaded paths), against references written here.

The reference: a textbook RK4 written in this file over the hand-transcribed closed form of
test/oracles.py (M, C, G of Modern Robotics §8.1), with the joint terms written here from
their definition (docs/interface.md): −b θ̇ − Fc tanh(θ̇/v_s) and the one-sided
spring-damper of each stop. For symplectic Euler, one step of the documented scheme solved
here with the sympy oracle's M, ∂M/∂θ and G.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from oracles import closed_form_accel, params_tuple, sympy_arm
from twor_sim.model.dynamics import ARRAY, ArmParams, energy
from twor_sim.model.integrators import make_stepper
from twor_sim.model.joint_loads import JointLoads, friction_torque, limit_energy, limit_torque
from twor_sim.validation import InvalidValue

INF = math.inf
UNIT = ArmParams(1.0, 1.0, 1.0, 1.0)
OTHER = ArmParams(1.2, 0.8, 0.9, 1.1)
DT = 1e-3


def joint_terms(loads: JointLoads):
    """τ_joint(θ, θ̇) per joint, from the definition, one joint at a time."""
    k, d, vs = loads.limit_stiffness, loads.limit_damping, loads.friction_velocity

    def one(i, q, v):
        lo, hi = loads.position_limits[2 * i], loads.position_limits[2 * i + 1]
        t = -loads.damping[i] * v - loads.coulomb_friction[i] * math.tanh(v / vs)
        if q > hi:
            t -= max(0.0, k * (q - hi) + d * v)
        elif q < lo:
            t += max(0.0, k * (lo - q) - d * v)
        return t

    return lambda q1, q2, v1, v2: (one(0, q1, v1), one(1, q2, v2))


def reference_rk4(params, loads, state, dt, n, torque=(0.0, 0.0)):
    """Classic RK4 on x = (θ, θ̇), ẋ = (θ̇, M⁻¹(τ + τ_joint(x) − Cθ̇ − G)); (n + 1, 4)."""
    accel = closed_form_accel(*params_tuple(params))
    joint = joint_terms(loads)

    def f(x):
        j1, j2 = joint(*x)
        a1, a2 = accel(x[0], x[1], x[2], x[3], torque[0] + j1, torque[1] + j2)
        return np.array([x[2], x[3], a1, a2])

    x = np.array(state, dtype=float)
    out = [x]
    for _ in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        out.append(x)
    return np.array(out)


def run(step, state, n, torque=(0.0, 0.0)):
    s = tuple(state)
    out = [s]
    for _ in range(n):
        s = step(*s, *torque)
        out.append(s)
    return np.array(out)


FRICTION = JointLoads(coulomb_friction=(0.5, 0.3), friction_velocity=0.05, damping=(0.1, 0.05))
STOP = JointLoads(position_limits=(-2.0, 1.0, -1.0, 0.2), limit_stiffness=5000.0, limit_damping=20.0)
BOTH = JointLoads(coulomb_friction=(0.4, 0.2), position_limits=(-2.0, 1.0, -1.0, 0.2),
                  limit_stiffness=5000.0, limit_damping=20.0)


# -------------------------------------------------------------- against the reference RK4


@pytest.mark.parametrize("loads, state, torque", [
    (FRICTION, (0.3, -0.5, 2.0, -3.0), (0.0, 0.0)),  # free motion with friction, spinning down
    (STOP, (0.0, 0.0, 0.0, 0.0), (0.0, 0.0)),  # a fall from horizontal onto the stop of joint 1 at -2
    (BOTH, (0.5, 0.0, 0.0, 0.0), (40.0, 20.0)),  # pressed against the upper stops of both joints
], ids=["friction", "fall_onto_stop", "pressed_against_stops"])
def test_rk4_with_friction_and_stops_is_the_textbook_rk4_of_the_same_ode(loads, state, torque):
    n = 3000
    got = run(make_stepper("rk4", OTHER, DT, joints=loads), state, n, torque)
    ref = reference_rk4(OTHER, loads, state, DT, n, torque)
    assert np.abs(got - ref).max() <= 1e-9


def test_the_fall_does_reach_the_stop_and_the_pressed_arm_rests_in_it():
    """(So that the cases above exercise the stops.) The pressed arm ends at rest where the
    stop's spring balances the excess torque: k (θ − hi) = τ − G(θ) on joint 2, and joint 1
    from the first equation (computed here with the closed form's G)."""
    fall = run(make_stepper("rk4", OTHER, DT, joints=STOP), (0.0, 0.0, 0.0, 0.0), 3000)
    assert fall[:, 0].min() < -2.0  # into the stop
    assert fall[:, 0].min() > -2.1  # and not through it
    loads = JointLoads(position_limits=(-2.0, 1.0, -1.0, 0.2), limit_stiffness=5000.0, limit_damping=200.0)
    end = run(make_stepper("rk4", OTHER, DT, joints=loads), (0.9, 0.1, 0.0, 0.0), 5000, (40.0, 20.0))[-1]
    assert abs(end[2]) < 1e-6 and abs(end[3]) < 1e-6
    m1, m2, l1, l2, g = params_tuple(OTHER)
    g2 = m2 * g * l2 * math.cos(end[0] + end[1])
    g1 = (m1 + m2) * l1 * g * math.cos(end[0]) + g2
    assert 5000.0 * (end[0] - 1.0) == pytest.approx(40.0 - g1, abs=1e-6)
    assert 5000.0 * (end[1] - 0.2) == pytest.approx(20.0 - g2, abs=1e-6)


@pytest.mark.parametrize("loads", [FRICTION, STOP, BOTH], ids=["friction", "stop", "both"])
def test_symplectic_euler_step_with_joint_terms_matches_an_independent_implementation(loads):
    """p⁺ = p + dt (τ + τ_joint(θ, w) + ½ wᵀ ∂M/∂θ w − G(θ)),  w = M(θ)⁻¹p⁺,
    θ⁺ = θ + dt w, θ̇⁺ = M(θ⁺)⁻¹p⁺: solved here by fixed-point iteration."""
    sym, joint = sympy_arm(), joint_terms(loads)
    p, dt = OTHER, 1e-3
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = rng.uniform(-2.5, 1.5, 2)
        v = rng.uniform(-2, 2, 2)
        tau = rng.uniform(-5, 5, 2)
        M = sym.mass_matrix(q, p)
        dM = [sym.mass_matrix_dot(q, e, p) for e in np.eye(2)]
        G = sym.gravity(q, p)
        mom = M @ v
        w = v.copy()
        for _ in range(300):
            force = np.array([0.5 * w @ dM[k] @ w for k in range(2)]) - G + np.array(joint(*q, *w))
            w_new = np.linalg.solve(M, mom + dt * (tau + force))
            done = np.abs(w_new - w).max() < 1e-15
            w = w_new
            if done:
                break
        q_new = q + dt * w
        v_new = np.linalg.solve(sym.mass_matrix(q_new, p), M @ w)  # p⁺ = M(θ) w
        got = make_stepper("symplectic_euler", p, dt, joints=loads)(*q, *v, *tau)
        np.testing.assert_allclose(got, [*q_new, *v_new], rtol=1e-11, atol=1e-11)


# ---------------------------------------------------------------------------- energy


def total(traj, params, loads=None):
    T, V = energy(traj[:, :2], traj[:, 2:], params)
    return T + V + (0.0 if loads is None else limit_energy(traj[:, :2], loads))


@pytest.mark.parametrize("name", ["rk4", "symplectic_euler"])
def test_friction_without_input_never_increases_the_energy(name):
    loads = JointLoads(coulomb_friction=(0.3, 0.3), friction_velocity=0.01)
    traj = run(make_stepper(name, UNIT, DT, joints=loads), (0.3, -0.5, 0.0, 0.0), 5000)
    E = total(traj, UNIT)
    rise = np.diff(E).max()
    assert rise <= (1e-10 if name == "rk4" else 1e-4)  # the integrator's error (symplectic: 1st order)
    assert E[-1] < E[0] - 1.0  # and it does lose energy


def test_a_bounce_off_an_undamped_stop_conserves_energy_and_a_damped_one_loses_it():
    """T + V + ½ k penetration² is conserved through bounces with limit_damping 0 (RK4's
    error: the stop's force has a kink at the boundary, so ~1e-6 J, not 1e-10)."""
    start = (0.0, 0.0, 0.0, 0.0)  # horizontal, falls onto joint 1's stop at −1.2 and bounces
    elastic = JointLoads(position_limits=(-1.2, INF, -INF, INF), limit_stiffness=2000.0, limit_damping=0.0)
    traj = run(make_stepper("rk4", UNIT, 1e-4, joints=elastic), start, 20000)
    assert (traj[:, 0] < -1.2).any()
    E = total(traj, UNIT, elastic)
    assert np.abs(E - E[0]).max() <= 1e-5
    damped = JointLoads(position_limits=(-1.2, INF, -INF, INF), limit_stiffness=2000.0, limit_damping=20.0)
    traj = run(make_stepper("rk4", UNIT, 1e-4, joints=damped), start, 20000)
    E = total(traj, UNIT, damped)
    assert E[-1] < E[0] - 1.0


# --------------------------------------------------------------------- batch, front, refusals


@pytest.mark.parametrize("name", ["rk4", "symplectic_euler"])
def test_batch_path_with_friction_and_stops_equals_the_scalar_path_arm_by_arm(name):
    rng = np.random.default_rng(5)
    n = 6
    s = rng.uniform(-1.5, 0.8, (4, n))
    tau = rng.uniform(-20, 20, (2, n))
    scalar = make_stepper(name, OTHER, DT, joints=BOTH)
    batch = make_stepper(name, OTHER, DT, joints=BOTH, backend=ARRAY)
    xs, xb = [tuple(col) for col in s.T], tuple(s)
    for _ in range(200):
        xb = batch(*xb, *tau)
        xs = [scalar(*x, *t) for x, t in zip(xs, tau.T)]
    np.testing.assert_allclose(np.array(xb).T, np.array(xs), rtol=0, atol=1e-12)
    outside = [not BOTH.inside(q1, q2) for q1, q2 in zip(xb[0], xb[1])]
    assert any(outside) and not all(outside)  # some arms at a stop, some not


def test_the_ideal_arm_given_as_joints_takes_the_plain_path_bit_for_bit():
    ideal = make_stepper("rk4", UNIT, DT, (0.2, 0.1))
    same = make_stepper("rk4", UNIT, DT, joints=JointLoads(damping=(0.2, 0.1)))
    s = (0.3, -0.5, 1.0, 0.0)
    assert run(ideal, s, 100).tolist() == run(same, s, 100).tolist()


def test_numpy_front_of_the_joint_terms():
    loads = JointLoads(coulomb_friction=(0.5, 0.2), friction_velocity=0.1,
                       position_limits=(-1.0, 1.0, -0.5, 0.5), limit_stiffness=100.0, limit_damping=10.0)
    q = np.array([[1.1, -0.6], [0.0, 0.0], [1.1, 0.0]])
    dq = np.array([[0.5, 0.2], [0.05, -0.05], [-2.0, 0.0]])
    np.testing.assert_allclose(friction_torque(dq, loads),
                               -np.array([0.5, 0.2]) * np.tanh(dq / 0.1), rtol=1e-15)
    # 0.1 past hi1 moving out: −(10 + 5); 0.1 below lo2 moving out (θ̇ > 0 is back in): +(10 − 2);
    # moving back in fast enough, the stop does not pull: max(0, 10 − 20) = 0.
    np.testing.assert_allclose(limit_torque(q, dq, loads), [[-15.0, 8.0], [0.0, 0.0], [0.0, 0.0]],
                               atol=1e-12)
    assert limit_energy(q[0], loads) == pytest.approx(0.5 * 100.0 * (0.01 + 0.01))


@pytest.mark.parametrize("field, kwargs", [
    ("position_limits", {"position_limits": (1.0, 1.0, -INF, INF)}),
    ("position_limits", {"position_limits": (0.0, 1.0, 0.5, -0.5)}),
    ("position_limits", {"position_limits": (0.0, 1.0, 0.5)}),
    ("position_limits", {"position_limits": (0.0, math.nan, 0.0, 1.0)}),
    ("coulomb_friction", {"coulomb_friction": (-0.1, 0.0)}),
    ("friction_velocity", {"friction_velocity": 0.0}),
    ("limit_stiffness", {"limit_stiffness": 0.0}),
    ("limit_damping", {"limit_damping": -1.0}),
    ("damping", {"damping": (0.0, -1.0)}),
])
def test_bad_joint_parameters_are_refused_naming_them(field, kwargs):
    with pytest.raises(InvalidValue) as e:
        JointLoads(**kwargs)
    assert e.value.field == field
    assert str(e.value).startswith(field)


def test_damping_is_given_once():
    with pytest.raises(InvalidValue, match="damping"):
        make_stepper("rk4", UNIT, DT, (0.1, 0.0), joints=FRICTION)


def test_fastest_rate_bounds_the_exact_linearisation_with_friction_and_stops():
    """The eigenvalues of the Jacobian of ẋ = (θ̇, M⁻¹(τ_joint − h)) at rest, 1e-4 rad inside a
    stop on both joints (finite differences of the reference ODE here), stay within
    fastest_rate's bound, which grows with the stops' k, d and the friction's slope Fc / v_s."""
    from twor_sim.model.stability import fastest_rate

    rng = np.random.default_rng(4)
    for _ in range(20):
        p = ArmParams(*10.0 ** rng.uniform(-1, 0.5, 2), *10.0 ** rng.uniform(-1, 0.3, 2))
        loads = JointLoads(damping=tuple(rng.uniform(0, 2, 2)), coulomb_friction=tuple(rng.uniform(0, 1, 2)),
                           friction_velocity=float(rng.uniform(0.01, 0.1)),
                           position_limits=(-1.0, 0.5, -1.0, 0.5),
                           limit_stiffness=float(10 ** rng.uniform(2, 4)),
                           limit_damping=float(rng.uniform(0, 50)))
        accel, joint = closed_form_accel(*params_tuple(p)), joint_terms(loads)

        def f(x, accel=accel, joint=joint):
            j1, j2 = joint(*x)
            return np.array([x[2], x[3], *accel(*x, j1, j2)])

        x0, h = np.array([0.5001, 0.5001, 0.0, 0.0]), 1e-7
        J = np.column_stack([(f(x0 + h * e) - f(x0 - h * e)) / (2 * h) for e in np.eye(4)])
        fastest = float(np.max(np.abs(np.linalg.eigvals(J))))
        bound = fastest_rate(p, joints=loads)
        assert fastest <= bound
        assert bound > fastest_rate(p, loads.damping)
