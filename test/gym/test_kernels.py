"""Every RK4 kernel of the vector env gives the simulator's floats: the numpy array kernel
(forced below the arm count where it would step each arm on floats), the per-arm float path,
and numba's compiled loop when numba is installed; each one through N single envs, bit for
bit, and through one batch sample of many random arms against each arm's scalar steps."""

import functools

import pytest

pytest.importorskip("gymnasium")

from test_vector import IMPERFECT, assert_vector_is_singles  # noqa: E402

from batch_probe import assert_batch_sample_is_scalar_steps  # noqa: E402
from twor_sim.gym import _batch, _numba  # noqa: E402
from twor_sim.gym.envs import HoldEnv, ReachEnv  # noqa: E402
from twor_sim.gym.vector import HoldVectorEnv, ReachVectorEnv  # noqa: E402

HAVE_NUMBA = _numba.kernel() is not None
# (kernel, stepping few arms on floats allowed?)
PATHS = [("numpy", False), ("numpy", True),
         pytest.param(("numba", True), marks=pytest.mark.skipif(not HAVE_NUMBA, reason="no numba"))]
IDS = ["numpy-arrays", "numpy-floats", "numba"]


@pytest.fixture(params=PATHS, ids=IDS)
def kernel(request, monkeypatch):
    name, floats = request.param
    if not floats:
        monkeypatch.setattr(_batch, "_SCALAR_MAX", 0)
        monkeypatch.setattr(_batch, "_CHUNK", 3)  # several blocks, a short last one
    return name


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


def test_an_unknown_or_missing_kernel_is_refused():
    with pytest.raises(ValueError, match="kernel must be one of"):
        ReachVectorEnv(num_envs=2, kernel="fortran")
    if not HAVE_NUMBA:
        with pytest.raises(ValueError, match="numba is not installed"):
            ReachVectorEnv(num_envs=2, kernel="numba")
