"""Gymnasium environments on twor_sim's own sample loop (``pip install twor_sim[gym]``).

``import twor_sim.gym`` registers, with :func:`gymnasium.register`:

* ``twor_sim/Reach-v0`` (:class:`~twor_sim.gym.envs.ReachEnv`): bring the end effector to a
  target against gravity;
* ``twor_sim/Hold-v0`` (:class:`~twor_sim.gym.envs.HoldEnv`): hold a pose under disturbances;

each with a native vector env (:mod:`twor_sim.gym.vector`) as its ``vector_entry_point``:

    import gymnasium as gym, twor_sim.gym
    env = gym.make("twor_sim/Reach-v0", coulomb_friction=[0.2, 0.1])
    envs = gym.make_vec("twor_sim/Reach-v0", num_envs=1024, vectorization_mode="vector_entry_point")

One env step is one sample of ``simulator_node`` (1/publish_rate s), bit for bit; arm i of
the vector env reset with seed s is the single env reset with seed s + i. docs/gym.md.
"""

from __future__ import annotations

import gymnasium

from .envs import HoldEnv, ReachEnv
from .vector import HoldVectorEnv, ReachVectorEnv

__all__ = ["ReachEnv", "HoldEnv", "ReachVectorEnv", "HoldVectorEnv", "ENV_IDS"]

ENV_IDS = ("twor_sim/Reach-v0", "twor_sim/Hold-v0")

for _id, _name in zip(ENV_IDS, ("Reach", "Hold")):
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point=f"twor_sim.gym.envs:{_name}Env",
                           vector_entry_point=f"twor_sim.gym.vector:{_name}VectorEnv")
