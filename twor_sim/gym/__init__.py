"""Gymnasium environments on twor_sim's own sample loop (``pip install twor_sim[gym]``).

``import twor_sim.gym`` registers, with :func:`gymnasium.register`:

* ``twor_sim/Reach-v0`` (:class:`~twor_sim.gym.envs.ReachEnv`): bring the end effector to a
  target against gravity;
* ``twor_sim/Hold-v0`` (:class:`~twor_sim.gym.envs.HoldEnv`): hold a pose under disturbances;

each with a native vector env (:mod:`twor_sim.gym.vector`) as its ``vector_entry_point``:

    import gymnasium as gym, twor_sim.gym
    env = gym.make("twor_sim/Reach-v0", coulomb_friction=[0.2, 0.1])
    envs = gym.make_vec("twor_sim/Reach-v0", num_envs=1024, vectorization_mode="vector_entry_point")

``max_episode_steps`` (registered: Reach 60, Hold 100: 3 s and 5 s at the envs' 20 Hz)
truncates the single env (Gymnasium's TimeLimit) and the native vector env alike. With
Stable-Baselines3 installed, :class:`twor_sim.gym.SB3VecEnv` is the native vector env as an
SB3 ``VecEnv``. One env step is one sample of ``simulator_node`` (1/publish_rate s; 20 Hz
unless given), bit for bit; arm i of the vector env reset with seed s is the single env
reset with seed s + i. docs/gym.md.
"""

from __future__ import annotations

import gymnasium

from .envs import HoldEnv, ReachEnv
from .tasks import Hold, Reach
from .vector import HoldVectorEnv, ReachVectorEnv

__all__ = ["ReachEnv", "HoldEnv", "ReachVectorEnv", "HoldVectorEnv", "ENV_IDS", "SB3VecEnv"]

ENV_IDS = ("twor_sim/Reach-v0", "twor_sim/Hold-v0")

for _id, _name, _task in zip(ENV_IDS, ("Reach", "Hold"), (Reach, Hold)):
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point=f"twor_sim.gym.envs:{_name}Env",
                           vector_entry_point=f"twor_sim.gym.vector:{_name}VectorEnv",
                           max_episode_steps=_task.max_episode_steps)


def __getattr__(name: str):
    # The Stable-Baselines3 adapter, imported on first use: SB3 (and torch) stay optional.
    if name == "SB3VecEnv":
        from .sb3 import SB3VecEnv

        return SB3VecEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
