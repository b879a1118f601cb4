"""The native vector env is N single envs, bit for bit: arm i of a vector env reset with
seed s is the single env reset with seed s + i, step after step under the same actions,
through the autoresets (Gymnasium's next-step mode), with the imperfections on and with
each arm's parameters its own."""

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from twor_sim.gym.envs import HoldEnv, ReachEnv  # noqa: E402
from twor_sim.gym.vector import HoldVectorEnv, ReachVectorEnv  # noqa: E402
from twor_sim.validation import InvalidValue  # noqa: E402

IMPERFECT = dict(coulomb_friction=(0.3, 0.2), damping=(0.1, 0.05), position_noise=(0.001, 0.002),
                 velocity_noise=(0.01, 0.01), encoder_resolution=(0.0005, 0.0), command_delay=2)


def assert_vector_is_singles(single, vector, arguments, n=5, steps=300, seed=11, arm_arguments=None,
                             scale=60.0):
    singles = [single(**{**arguments, **(arm_arguments[i] if arm_arguments else {})}) for i in range(n)]
    envs = vector(num_envs=n, arm_arguments=arm_arguments, **arguments)
    first = [e.reset(seed=seed + i) for i, e in enumerate(singles)]
    obs, info = envs.reset(seed=seed)
    for i, (o, inf) in enumerate(first):
        assert np.array_equal(obs[i], o)
        assert np.array_equal(info["positions"][i], inf["positions"])
    rng = np.random.default_rng(0)
    ended = [False] * n
    episodes = 0
    for t in range(steps):
        actions = rng.uniform(-scale, scale, (n, 2))
        obs, reward, terminated, truncated, info = envs.step(actions)
        for i, env in enumerate(singles):
            if ended[i]:  # next-step autoreset: this step resets the arm
                o, inf = env.reset()
                r, te, tr = 0.0, False, False
                episodes += 1
            else:
                o, r, te, tr, inf = env.step(actions[i])
            ended[i] = te or tr
            where = f"arm {i}, step {t}"
            assert np.array_equal(obs[i], o), where
            assert reward[i] == r and terminated[i] == te and truncated[i] == tr, where
            assert np.array_equal(info["positions"][i], inf["positions"]), where
            assert np.array_equal(info["velocities"][i], inf["velocities"]), where
            assert info["time"][i] == inf["time"], where
    return episodes


def test_ideal_reach():
    assert_vector_is_singles(ReachEnv, ReachVectorEnv, {})


def test_reach_with_friction_noise_resolution_and_command_delay():
    assert assert_vector_is_singles(ReachEnv, ReachVectorEnv, dict(IMPERFECT, episode_steps=120)) > 0


def test_hold_with_imperfections_through_terminations():
    assert assert_vector_is_singles(HoldEnv, HoldVectorEnv, IMPERFECT, steps=400) > 0


def test_hold_through_truncations():
    arguments = dict(gravity=0.0, episode_steps=20, disturbance_period=10, disturbance_torque=0.5)
    assert assert_vector_is_singles(HoldEnv, HoldVectorEnv, arguments, steps=70, scale=0.1) > 0


def test_stops_uneven_samples_and_a_command_timeout_inside_the_sample():
    # publish_rate 300 Hz at 1000 Hz physics: samples of 3 and 4 steps; the command times out
    # after 2 steps of each.
    arguments = dict(IMPERFECT, position_limits=(-2.5, 2.0, -1.0, 1.0), publish_rate=300.0,
                     command_timeout=0.002, episode_steps=50)
    assert_vector_is_singles(ReachEnv, ReachVectorEnv, arguments)


def test_wait_for_command_with_delay():
    assert_vector_is_singles(ReachEnv, ReachVectorEnv, dict(wait_for_command=True, command_delay=3,
                                                            episode_steps=40), steps=100)


def test_each_arm_its_own_parameters():
    arms = [dict(masses=(1.0 + 0.1 * i, 0.8), lengths=(1.0, 0.5 + 0.1 * i), command_delay=i % 3,
                 coulomb_friction=(0.1 * i, 0.0), position_noise=(0.001 * i, 0.0)) for i in range(5)]
    assert_vector_is_singles(HoldEnv, HoldVectorEnv, {}, arm_arguments=arms, steps=300)


def test_threads_give_the_same_floats():
    arms = [dict(masses=(1.0 + 0.1 * i, 0.8), coulomb_friction=(0.1 * i, 0.0)) for i in range(7)]
    assert_vector_is_singles(HoldEnv, lambda **kw: HoldVectorEnv(threads=3, **kw), IMPERFECT,
                             n=7, arm_arguments=arms, steps=200)


def test_what_must_be_shared_is_refused_per_arm():
    with pytest.raises(ValueError, match="physics_rate must be the same"):
        ReachVectorEnv(num_envs=2, arm_arguments=[{}, dict(physics_rate=2000.0)])
    with pytest.raises(ValueError, match="rk4 only"):
        ReachVectorEnv(num_envs=2, integrator="symplectic_euler")


def test_a_bad_arm_argument_is_refused_with_the_simulators_sentence():
    with pytest.raises(InvalidValue, match="coulomb_friction must be >= 0"):
        ReachVectorEnv(num_envs=2, arm_arguments=[{}, dict(coulomb_friction=(-1.0, 0.0))])


def test_reset_mask_resets_only_those_arms():
    envs = ReachVectorEnv(num_envs=3)
    obs0, _ = envs.reset(seed=0)
    obs1, *_ = envs.step(np.ones((3, 2)))
    obs2, _ = envs.reset(options={"reset_mask": np.array([False, True, False])})
    assert np.array_equal(obs2[[0, 2]], obs1[[0, 2]]) and not np.array_equal(obs2[1], obs1[1])


def test_a_seed_list_gives_each_arm_its_seed():
    a, _ = ReachVectorEnv(num_envs=2).reset(seed=[4, 9])
    b, _ = ReachEnv().reset(seed=9)
    assert np.array_equal(a[1], b)
