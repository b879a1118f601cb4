"""The stability bounds of the model: over every pose they bound, from above, what an exact
linearisation finds (eigenvalues of M⁻¹ ∂G/∂θ, the condition number of M by numpy), and the
checks built on them refuse exactly past their limits, naming the parameter to change."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from twor_sim.model.dynamics import ArmParams, gravity, mass_matrix
from twor_sim.model.stability import (
    MAX_CONDITION,
    STIFFNESS_LIMIT,
    check_conditioning,
    check_step,
    condition_bound,
    fastest_rate,
)
from twor_sim.validation import InvalidValue


def test_the_bounds_hold_against_the_exact_linearisation():
    """fastest_rate bounds the exact fastest small oscillation (eigenvalues of M⁻¹ ∂G/∂θ,
    over a grid of poses) from above, and condition_bound the exact condition number."""
    rng = np.random.default_rng(11)
    for _ in range(40):
        m1, m2 = 10.0 ** rng.uniform(-3, 1, 2)
        l1, l2 = 10.0 ** rng.uniform(-2, 1, 2)
        p = ArmParams(m1, m2, l1, l2, g=float(rng.uniform(-20, 20)))
        omega = cond = 0.0
        for q1, q2 in itertools.product(np.linspace(-math.pi, math.pi, 9), repeat=2):
            q = np.array([q1, q2])
            h = 1e-6
            K = np.column_stack([(gravity(q + h * e, p) - gravity(q - h * e, p)) / (2 * h)
                                 for e in np.eye(2)])
            M = mass_matrix(q, p)
            omega = max(omega, float(np.max(np.abs(np.linalg.eigvals(np.linalg.solve(M, K))))) ** 0.5)
            cond = max(cond, float(np.linalg.cond(M)))
        assert omega <= fastest_rate(p) * (1 + 1e-6)
        assert cond <= condition_bound(p) * (1 + 1e-9)
    assert MAX_CONDITION >= 1e10


def test_check_step_refuses_exactly_past_the_stiffness_limit():
    """A rate at the bound passes; one a hair below is refused, naming physics_rate and the
    smallest acceptable rate; damping raises the bound by max(b) / μ."""
    p = ArmParams(0.5, 2.0, 0.3, 0.7, g=9.81)
    for damping in ((0.0, 0.0), (0.4, 0.1)):
        rate = fastest_rate(p, damping) / STIFFNESS_LIMIT
        check_step(p, damping, rate * (1 + 1e-12))
        with pytest.raises(InvalidValue) as e:
            check_step(p, damping, rate * (1 - 1e-9))
        assert e.value.field == "physics_rate" and f"at least {rate:.6g}" in e.value.problem
    assert fastest_rate(p, (0.4, 0.1)) > fastest_rate(p, (0.0, 0.0))


def test_check_conditioning_names_the_pair_further_apart():
    """Masses 1e12 apart with equal lengths: masses; lengths 1e5 apart with equal masses:
    lengths; a well-proportioned arm passes."""
    check_conditioning(ArmParams(1.0, 1.0, 1.0, 1.0))
    for params, field in ((ArmParams(1e-6, 1e6, 1.0, 1.0), "masses"),
                          (ArmParams(1.0, 1.0, 1e-5, 1.0), "lengths")):
        assert condition_bound(params) > MAX_CONDITION
        with pytest.raises(InvalidValue) as e:
            check_conditioning(params)
        assert e.value.field == field and "numerically singular" in e.value.problem
