"""The native vector env as a Stable-Baselines3 ``VecEnv`` (needs ``stable_baselines3``;
``twor_sim.gym`` imports this module only when :class:`SB3VecEnv` is asked for).

    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor
    from twor_sim.gym import SB3VecEnv

    env = VecMonitor(SB3VecEnv("twor_sim/Reach-v0", n_envs=256, seed=0))
    PPO("MlpPolicy", env).learn(1_000_000)

SB3's contract, as its ``DummyVecEnv`` over ``make_vec_env`` keeps it: an arm whose episode
ends is reset in the same step; its infos carry ``terminal_observation`` (the last
observation of the episode) and ``TimeLimit.truncated`` (truncated and not terminated);
``reset()`` uses the seeds of :meth:`seed` once (arm i: seed + i, as ``make_vec_env``), then
each arm's generator goes on. Arm i then is, step for step and bit for bit, env i of
``make_vec_env(env_id, n_envs, seed=seed)`` (test/gym/test_sb3.py).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
except ImportError as e:
    raise ImportError("twor_sim.gym.SB3VecEnv needs Stable-Baselines3: pip install -e .[sb3] "
                      "(or: pip install stable-baselines3)") from e

__all__ = ["SB3VecEnv"]


class SB3VecEnv(VecEnv):
    """``n_envs`` arms of ``env_id`` (a twor_sim id, or a native
    :class:`~twor_sim.gym.vector.TworSimVectorEnv` given as ``env``), ``kwargs`` for
    ``gymnasium.make_vec`` (the env's arguments, ``max_episode_steps``, ``arm_arguments``,
    ``kernel``, ``threads``). ``seed``: as :meth:`seed` (None: fresh generators).
    ``info_keys``: which of the native env's info arrays each arm's info dict gets (default:
    all, as ``make_vec_env``'s infos; ``()``: none, the cheapest at thousands of arms)."""

    def __init__(self, env_id: str | None = None, n_envs: int = 1, seed: int | None = None,
                 env=None, info_keys=None, **kwargs) -> None:
        if env is None:
            if env_id is None:
                raise ValueError("give env_id (a twor_sim id) or env (a native vector env)")
            env = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", **kwargs)
        self.venv = env
        native = env.unwrapped
        super().__init__(native.num_envs, native.single_observation_space, native.single_action_space)
        self.metadata = {"render_modes": []}
        self.render_mode = None
        self._info_keys = None if info_keys is None else tuple(info_keys)
        self._actions = None
        if seed is not None:
            self.seed(seed)

    def _infos(self, info: dict) -> list[dict[str, Any]]:
        keys = [k for k in info if not k.startswith("_")] if self._info_keys is None else self._info_keys
        return [{k: info[k][i] for k in keys} for i in range(self.num_envs)]

    def reset(self):
        seeds = self._seeds
        seed = None if all(s is None for s in seeds) else [s for s in seeds]
        options = self._options[0] if self._options and self._options[0] else None
        obs, info = self.venv.reset(seed=seed, options=options)
        self.reset_infos = self._infos(info)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, reward, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        infos = self._infos(info)
        for i in range(self.num_envs):
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        if dones.any():
            obs = obs.copy()
            index = np.flatnonzero(dones)
            for i in index.tolist():
                infos[i]["terminal_observation"] = obs[i].copy()
            new, reset_info = self.venv.reset(options={"reset_mask": dones})
            obs[index] = new[index]
            rows = self._infos(reset_info)
            for i in index.tolist():
                self.reset_infos[i] = rows[i]
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    # The rest of SB3's VecEnv interface: the arms are one native env, so attributes and
    # methods are its (each index gets the same).
    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        value = getattr(self.venv.unwrapped, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv.unwrapped, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        result = getattr(self.venv.unwrapped, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        return [None for _ in range(self.num_envs)]
