"""The Stable-Baselines3 adapter (twor_sim.gym.SB3VecEnv) keeps SB3's VecEnv contract: step
for step and bit for bit it is ``make_vec_env`` (a DummyVecEnv of single envs): the same
observations, rewards and dones, an arm reset in the step its episode ends, with
``terminal_observation`` and ``TimeLimit.truncated`` in its infos; seeds as SB3's."""

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("stable_baselines3", reason="Stable-Baselines3 not installed (pip install -e .[sb3])")

from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.vec_env import VecEnv  # noqa: E402

import twor_sim.gym  # noqa: E402
from twor_sim.gym import SB3VecEnv  # noqa: E402

IMPERFECT = dict(coulomb_friction=(0.3, 0.2), damping=(0.1, 0.05), position_noise=(0.001, 0.002),
                 velocity_noise=(0.01, 0.01), command_delay=1)


def assert_adapter_is_make_vec_env(env_id, kwargs, n=4, steps=300, seed=3, scale=0.8, max_episode_steps=None):
    given = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
    ref = make_vec_env(env_id, n_envs=n, seed=seed, env_kwargs={**kwargs, **given})
    ours = SB3VecEnv(env_id, n_envs=n, seed=seed, **kwargs, **given)
    assert isinstance(ours, VecEnv) and ours.num_envs == n
    assert ours.observation_space == ref.observation_space and ours.action_space == ref.action_space
    assert np.array_equal(ours.reset(), ref.reset())
    rng = np.random.default_rng(0)
    ends = {"terminated": 0, "truncated": 0}
    for t in range(steps):
        actions = rng.uniform(-scale, scale, (n, 2)).astype(np.float32)
        o1, r1, d1, i1 = ours.step(actions)
        o2, r2, d2, i2 = ref.step(actions)
        assert np.array_equal(o1, o2), t
        assert r1.dtype == r2.dtype and np.array_equal(r1, r2), t
        assert np.array_equal(d1, d2), t
        for i in range(n):
            want = {k: v for k, v in i2[i].items() if k != "episode"}  # (Monitor's statistics)
            assert set(i1[i]) == set(want), (t, i)
            for k, v in want.items():
                assert np.array_equal(i1[i][k], v), (t, i, k)
            if d2[i]:
                ends["truncated" if want["TimeLimit.truncated"] else "terminated"] += 1
    return ends


def test_reach_through_truncations():
    ends = assert_adapter_is_make_vec_env("twor_sim/Reach-v0", IMPERFECT, max_episode_steps=40, steps=130)
    assert ends["truncated"] >= 4 * 3 and ends["terminated"] == 0


def test_hold_through_terminations_and_truncations():
    ends = assert_adapter_is_make_vec_env("twor_sim/Hold-v0", dict(IMPERFECT, disturbance_torque=15.0),
                                          scale=0.02,
                                          max_episode_steps=12, steps=250, n=6)  # (0.6 s at 20 Hz)
    assert ends["truncated"] > 0 and ends["terminated"] > 0


def test_seed_then_reset_then_fresh_generators():
    ours = SB3VecEnv("twor_sim/Reach-v0", n_envs=2)
    ours.seed(7)
    first = ours.reset()
    again = ours.reset()  # the seeds are used once: the generators go on
    ours.seed(7)
    assert np.array_equal(ours.reset(), first) and not np.array_equal(again, first)


def test_sb3_trains_on_it():
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import VecMonitor

    env = VecMonitor(SB3VecEnv("twor_sim/Hold-v0", n_envs=16, seed=0, max_episode_steps=20))
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=64, n_epochs=1, seed=0)
    model.set_logger(Logger(None, []))  # (else SB3 makes a /tmp/SB3-<date> folder per learn())
    model.learn(512)
    assert model.num_timesteps >= 512 and len(model.ep_info_buffer) > 0


def test_importing_twor_sim_gym_does_not_import_stable_baselines3():
    code = "import sys, twor_sim.gym; print('stable_baselines3' in sys.modules, 'torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]
    assert twor_sim.gym.SB3VecEnv is SB3VecEnv
