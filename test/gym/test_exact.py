"""The batch kernel's floats are the scalar kernel's: the vector env's cos and sin give
:mod:`math`'s float on every element, and one batch step of many random arms equals each arm's
scalar step (``model.integrators.rk4``: what the Simulator runs) bit for bit."""

import math

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from batch_probe import assert_batch_sample_is_scalar_steps  # noqa: E402
from twor_sim.gym._exact import exact  # noqa: E402

N = 20_000


@pytest.mark.parametrize("name", ["cos", "sin"])
def test_elementwise_functions_equal_math_over_random_arguments(name):
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.normal(0.0, s, N) for s in (1e-6, 0.3, 3.0, 30.0, 300.0)])
    want = np.array([getattr(math, name)(v) for v in x.tolist()])
    assert np.array_equal(exact(name)(x), want)


@pytest.mark.parametrize("arguments", [
    {},
    dict(damping=(0.2, 0.1), coulomb_friction=(0.5, 0.3), friction_velocity=0.02),
    dict(position_limits=(-1.0, 1.0, -0.5, 0.5), limit_stiffness=2000.0, limit_damping=10.0,
         coulomb_friction=(0.1, 0.1)),
], ids=["ideal", "friction", "stops"])
def test_a_batch_sample_equals_each_arms_scalar_steps(arguments):
    assert_batch_sample_is_scalar_steps(arguments, N, seed=5, every=7)
