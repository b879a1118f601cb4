"""The native vector env is N single envs, bit for bit: arm i of a vector env reset with
seed s is the single env reset with seed s + i, step after step under the same actions,
through the autoresets (Gymnasium's next-step mode), with the imperfections on and with
each arm's parameters its own; and both truncate at the registered or given
``max_episode_steps``."""

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from twor_sim.gym.envs import HoldEnv, ReachEnv  # noqa: E402
from twor_sim.gym.vector import HoldVectorEnv, ReachVectorEnv  # noqa: E402
from twor_sim.validation import InvalidValue  # noqa: E402

IMPERFECT = dict(coulomb_friction=(0.3, 0.2), damping=(0.1, 0.05), position_noise=(0.001, 0.002),
                 velocity_noise=(0.01, 0.01), encoder_resolution=(0.0005, 0.0), command_delay=2)


def assert_vector_is_singles(single, vector, arguments, n=5, steps=300, seed=11, arm_arguments=None,
                             scale=0.6):
    """``arguments`` may hold ``max_episode_steps`` (default: the registered one; the
    singles get it through Gymnasium's TimeLimit); actions: float32 uniform in ±``scale``
    (of effort_limits, around gravity compensation)."""
    arguments = dict(arguments)
    limit = arguments.pop("max_episode_steps", single.task_class.max_episode_steps)
    singles = [single(**{**arguments, **(arm_arguments[i] if arm_arguments else {})}) for i in range(n)]
    singles = [gym.wrappers.TimeLimit(e, limit) for e in singles]
    envs = vector(num_envs=n, arm_arguments=arm_arguments, max_episode_steps=limit, **arguments)
    first = [e.reset(seed=seed + i) for i, e in enumerate(singles)]
    obs, info = envs.reset(seed=seed)
    for i, (o, inf) in enumerate(first):
        assert np.array_equal(obs[i], o)
        assert np.array_equal(info["positions"][i], inf["positions"])
    rng = np.random.default_rng(0)
    ended = [False] * n
    episodes = 0
    for t in range(steps):
        actions = rng.uniform(-scale, scale, (n, 2)).astype(np.float32)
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
            for key in inf:
                assert np.array_equal(info[key][i], inf[key]), (where, key)
            assert set(inf) == {k for k in info if not k.startswith("_")}, where
    return episodes


def test_ideal_reach():
    assert_vector_is_singles(ReachEnv, ReachVectorEnv, {})


def test_reach_with_friction_noise_resolution_and_command_delay():
    assert assert_vector_is_singles(ReachEnv, ReachVectorEnv, dict(IMPERFECT, max_episode_steps=120)) > 0


def test_hold_with_imperfections_through_terminations():
    assert assert_vector_is_singles(HoldEnv, HoldVectorEnv, IMPERFECT, steps=400) > 0


def test_hold_through_truncations():
    arguments = dict(gravity=0.0, max_episode_steps=20, disturbance_period=10, disturbance_torque=0.5)
    assert assert_vector_is_singles(HoldEnv, HoldVectorEnv, arguments, steps=70, scale=0.001) > 0


def test_stops_uneven_samples_and_a_command_timeout_inside_the_sample():
    # publish_rate 300 Hz at 1000 Hz physics: samples of 3 and 4 steps; the command times out
    # after 2 steps of each.
    arguments = dict(IMPERFECT, position_limits=(-2.5, 2.0, -1.0, 1.0), publish_rate=300.0,
                     command_timeout=0.002, max_episode_steps=50)
    assert_vector_is_singles(ReachEnv, ReachVectorEnv, arguments)


def test_wait_for_command_with_delay():
    assert_vector_is_singles(ReachEnv, ReachVectorEnv, dict(wait_for_command=True, command_delay=3,
                                                            max_episode_steps=40), steps=100)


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


@pytest.mark.parametrize("env_id", ["twor_sim/Reach-v0", "twor_sim/Hold-v0"])
def test_max_episode_steps_is_registered_and_honoured_by_make_and_make_vec(env_id):
    registered = gym.spec(env_id).max_episode_steps
    assert registered == {"twor_sim/Reach-v0": 60, "twor_sim/Hold-v0": 100}[env_id]
    hold = env_id.endswith("Hold-v0")
    kw = dict(disturbance_torque=0.0) if hold else {}  # (a still arm: Hold does not fall)
    for steps in (None, 7):
        given = {} if steps is None else {"max_episode_steps": steps}
        want = registered if steps is None else steps
        envs = [gym.make_vec(env_id, num_envs=2, vectorization_mode=mode, **given, **kw)
                for mode in ("vector_entry_point", "sync")]
        for e in envs:
            e.reset(seed=0)
        ends = [[np.flatnonzero(e.step(np.zeros((2, 2), np.float32))[3]).tolist() for _ in range(want)]
                for e in envs]
        for e in ends:
            assert e[:-1] == [[]] * (want - 1) and e[-1] == [0, 1], (steps, e[-3:])
        single = gym.make(env_id, **given, **kw)
        single.reset(seed=0)
        truncated = [single.step(np.zeros(2, np.float32))[3] for _ in range(want)]
        assert truncated == [False] * (want - 1) + [True]


def test_the_native_vector_env_defaults_to_the_registered_length_and_refuses_a_bad_one():
    assert ReachVectorEnv(num_envs=1).max_episode_steps == 60
    assert HoldVectorEnv(num_envs=1).max_episode_steps == 100
    with pytest.raises(InvalidValue, match="max_episode_steps must be a whole number >= 1"):
        ReachVectorEnv(num_envs=1, max_episode_steps=0)
