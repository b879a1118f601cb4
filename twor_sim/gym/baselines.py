"""Hand-made policies of the envs, on the envs' own observations and actions (the baselines a
learner is compared with; bench/learn.py, examples/learn_reach.py): proportional-derivative
laws on top of the gravity compensation that the action already rides on.

* Reach: τ = Jᵀ(θ̂) kp (target − tip) − kd θ̇ + G(θ̂), a Jacobian-transpose PD;
* Hold: τ = kp (θ* − θ̂) − kd θ̇ + G(θ̂), a joint PD;

with the gains of the example (kp = 150 N·m per m or per rad, kd = 20 N·m·s/rad): the
action is (τ − G) / effort_limits, clipped to [−1, 1].
"""

from __future__ import annotations

import numpy as np

from .tasks import VELOCITY_SCALE

__all__ = ["pd_policy"]


def pd_policy(env, kp: float = 150.0, kd: float = 20.0):
    """The hand PD + G policy of ``env`` (a twor_sim env, single or vector: its task, arm
    lengths and effort limits): a callable observation (…, size) → action (…, 2), float32."""
    e = env.unwrapped
    task = e.task
    config = e.config if hasattr(e, "config") else e.configs[0]
    l1, l2 = config.params.l1, config.params.l2
    lim = np.asarray(config.effort_limits)
    hold = task.size == 10

    def policy(obs):
        obs = np.asarray(obs)
        v = obs[..., 4:6] / VELOCITY_SCALE
        if hold:
            tau = -kp * obs[..., 8:10] - kd * v
        else:
            c1, s1, c12, s12 = (obs[..., i] for i in range(4))
            ex, ey = -obs[..., 8], -obs[..., 9]  # target − tip
            # Jᵀ e: J's columns (−l1 s1 − l2 s12, l1 c1 + l2 c12) and (−l2 s12, l2 c12)
            j2 = l2 * (-s12 * ex + c12 * ey)
            j1 = l1 * (-s1 * ex + c1 * ey) + j2
            tau = kp * np.stack([j1, j2], axis=-1) - kd * v
        return np.clip(tau / lim, -1.0, 1.0).astype(np.float32)

    return policy
