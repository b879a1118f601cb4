"""Hand-made policies of the envs, on the envs' own observations and actions (the baselines a
learner is compared with; bench/learn.py, examples/learn_reach.py): proportional-derivative
laws on top of the gravity compensation that the action already rides on (its damping added back).

* Reach: τ = Jᵀ(θ̂) kp (target − tip) − kd θ̇ + G(θ̂), a Jacobian-transpose PD;
* Hold: τ = kp (θ* − θ̂) − kd θ̇ + G(θ̂), a joint PD;

with each task's gains (:data:`GAINS`, the best of a grid at the registered 20 Hz): the
action is (τ − G + base_damping · θ̂̇) / (action_scale · effort_limits), clipped to [−1, 1].
"""

from __future__ import annotations

import numpy as np

from .tasks import VELOCITY_SCALE, Controller

__all__ = ["pd_policy", "GAINS"]

#: (kp, kd) of each task (N·m per m or per rad, N·m·s/rad): the best mean return of a grid
#: (Reach: kp 50 … 900, kd 2 … 30; Hold: kp 50 … 700, kd 2 … 20) over seeds 0–19 at the
#: registered publish_rate (20 Hz). Hold's kd is bounded by the arm's lightest mode (M(θ)'s
#: smaller eigenvalue, 0.17 kg·m² stretched out): near kd · 50 ms / 0.17 kg·m² = 2 the held
#: command overshoots.
GAINS = {"reach": (250.0, 20.0), "hold": (220.0, 7.0)}


def pd_policy(env, kp: float | None = None, kd: float | None = None):
    """The hand PD + G policy of ``env`` (a twor_sim env, single or vector: its task, arm
    lengths and effort limits), gains :data:`GAINS` of its task unless given: a callable
    observation (…, size) → action (…, 2), float32."""
    e = env.unwrapped
    task = e.task
    config = e.config if hasattr(e, "config") else e.configs[0]
    l1, l2 = config.params.l1, config.params.l2
    lim = np.asarray(config.effort_limits)
    hold = task.size == 10
    kp, kd = (g if x is None else x for g, x in zip(GAINS["hold" if hold else "reach"], (kp, kd)))
    base = Controller(config.params, lim, task)

    def policy(obs):
        obs = np.asarray(obs)
        v = obs[..., 4:6] / VELOCITY_SCALE
        if hold:  # the joint PD toward θ*, less the base's own PD if any (a = 0 at its gains)
            e = (-obs[..., 8], -obs[..., 9], v[..., 0], v[..., 1])
            a = np.stack(base.pd_action(kp, kd, *e), axis=-1)
            less = np.stack(base.pd_action(*task.base_pd, *e), axis=-1) if task.base_pd else 0.0
            return (a - less).astype(np.float32)
        c1, s1, c12, s12 = (obs[..., i] for i in range(4))
        ex, ey = -obs[..., 8], -obs[..., 9]  # target − tip
        # Jᵀ e: J's columns (−l1 s1 − l2 s12, l1 c1 + l2 c12) and (−l2 s12, l2 c12)
        j2 = l2 * (-s12 * ex + c12 * ey)
        j1 = l1 * (-s1 * ex + c1 * ey) + j2
        tau = kp * np.stack([j1, j2], axis=-1) - kd * v
        return np.clip((tau + base.damping * v) / np.asarray(base.span), -1.0, 1.0).astype(np.float32)

    return policy
