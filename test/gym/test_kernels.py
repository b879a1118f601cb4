"""Both RK4 paths of the vector env give the simulator's floats: each arm on floats through
the core's stepper ("numpy"), and the same step compiled by numba when numba is installed;
each one through N single envs, bit for bit, and through one batch sample of many random
arms against each arm's scalar steps."""

import functools
import importlib.util
import os

import pytest

pytest.importorskip("gymnasium")

import numpy as np  # noqa: E402
from test_vector import IMPERFECT, assert_vector_is_singles  # noqa: E402

from batch_probe import assert_batch_sample_is_scalar_steps  # noqa: E402
from twor_sim.gym import _numba  # noqa: E402
from twor_sim.gym.envs import HoldEnv, ReachEnv  # noqa: E402
from twor_sim.gym.vector import HoldVectorEnv, ReachVectorEnv  # noqa: E402

# numba installed: the numba path must then run and be exact (a kernel whose floats differ
# from the scalar steppers' is a failure here, not a skip; users fall back to numpy)
HAVE_NUMBA = importlib.util.find_spec("numba") is not None
PATHS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(not HAVE_NUMBA, reason="no numba"))]


@pytest.fixture(params=PATHS)
def kernel(request):
    return request.param


def test_reach_with_imperfections(kernel):
    vector = functools.partial(ReachVectorEnv, kernel=kernel)
    assert assert_vector_is_singles(ReachEnv, vector, dict(IMPERFECT, max_episode_steps=120), n=7) > 0


def test_reach_in_the_stops_with_per_arm_parameters(kernel):
    vector = functools.partial(ReachVectorEnv, kernel=kernel)
    arms = [dict(masses=(1.0 + 0.1 * i, 0.8), coulomb_friction=(0.1 * (i % 3), 0.0)) for i in range(5)]
    stops = dict(position_limits=(-2.5, 0.0, -0.6, 0.6), max_episode_steps=100)
    assert_vector_is_singles(ReachEnv, vector, stops, steps=250, arm_arguments=arms)


def test_hold_with_imperfections_and_per_arm_parameters(kernel):
    vector = functools.partial(HoldVectorEnv, kernel=kernel)
    arms = [dict(masses=(1.0 + 0.1 * i, 0.8), command_delay=i % 3) for i in range(6)]
    assert_vector_is_singles(HoldEnv, vector, IMPERFECT, n=6, steps=250, arm_arguments=arms)


def test_samples_of_different_lengths(kernel):
    vector = functools.partial(ReachVectorEnv, kernel=kernel)
    assert_vector_is_singles(ReachEnv, vector, dict(publish_rate=300.0, command_timeout=0.002), steps=150)


def test_the_kernel_is_reported(kernel):
    envs = ReachVectorEnv(num_envs=2, kernel=kernel)
    assert envs.kernel == kernel


@pytest.mark.parametrize("arguments", [
    {},
    dict(damping=(0.2, 0.1), coulomb_friction=(0.5, 0.3), friction_velocity=0.02),
    dict(position_limits=(-1.0, 1.0, -0.5, 0.5), limit_stiffness=2000.0, limit_damping=10.0),
], ids=["ideal", "friction", "stops"])
def test_a_batch_sample_equals_each_arms_scalar_steps(kernel, arguments):
    assert_batch_sample_is_scalar_steps(arguments, 5_000, seed=8, every=3, kernel=kernel, threads=2)


def test_numba_is_installed_under_ci():
    """requirements-test.txt pins numba: a CI run without it would skip the numba path."""
    if os.environ.get("CI") == "true":
        assert HAVE_NUMBA, "CI=true but numba is not installed (requirements-test.txt pins it)"


@pytest.mark.skipif(not HAVE_NUMBA, reason="no numba")
def test_the_numba_kernel_compiles_and_gives_the_scalar_steppers_floats():
    """With numba installed the kernel compiles and passes its probe; kernel() None (the
    users' fallback to numpy) would otherwise read as "no numba" in every test above."""
    run = _numba.compiled()
    assert run is not None, "numba is installed but the kernel did not compile"
    assert _numba.mismatch(run) is None
    assert _numba.kernel() is run


def test_a_kernel_that_differs_is_refused_and_named(monkeypatch):
    """The probe catches a kernel one ulp off, says where, and kernel() then falls back."""
    if not HAVE_NUMBA:
        pytest.skip("no numba")
    run = _numba.compiled()

    def off(n, q1, q2, v1, v2, tau1, tau2, consts, h, out):
        run(n, q1, q2, v1, v2, tau1, tau2, consts, h, out)
        out[2, 7] = float(np.nextafter(out[2, 7], np.inf))

    assert "arm 7" in _numba.mismatch(off)
    monkeypatch.setattr(_numba, "compiled", lambda: off)
    _numba.kernel.cache_clear()
    try:
        assert _numba.kernel() is None
        with pytest.raises(ValueError, match="floats are not the scalar stepper"):
            ReachVectorEnv(num_envs=2, kernel="numba")
    finally:
        _numba.kernel.cache_clear()


def test_an_unknown_or_missing_kernel_is_refused():
    with pytest.raises(ValueError, match="kernel must be one of"):
        ReachVectorEnv(num_envs=2, kernel="fortran")
    if not HAVE_NUMBA:
        with pytest.raises(ValueError, match="numba is not installed"):
            ReachVectorEnv(num_envs=2, kernel="numba")
