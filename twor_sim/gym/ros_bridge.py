"""From an env to ROS: a policy (any callable observation → torques) as a controller node
answering ``simulator_node``'s samples, and the simulator parameters that reproduce an
env's episode. In lockstep the ROS run is the env's rollout, bit for bit: the same sample
loop (:class:`~twor_sim.sim.sample_loop.SampleLoop`), the same configuration and noise
seed, the same observations (the task's features computed from a ``joint_states`` sample by
the env's own code: :meth:`~twor_sim.gym.tasks.Reach.observe`), the same commands (the
action through the env's :class:`~twor_sim.gym.tasks.Controller`: gravity compensation at
the sample's angles plus the action times ``effort_limits``, clamped).

    env = gym.make("twor_sim/Reach-v0", coulomb_friction=[0.2, 0.1]).unwrapped
    obs, _ = env.reset(seed=3)
    with simulated_arm(**simulator_parameters(env)) as arm:
        arm.add_node(PolicyNode(policy, env, context=arm.context))
        arm.run(2.0)

Needs rclpy (this module only: ``twor_sim.gym`` itself does not import it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import fields

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ..sim.config import SimConfig
from ..stamps import stamp_to_ns

__all__ = ["PolicyNode", "simulator_parameters"]


def simulator_parameters(env) -> dict:
    """The ``simulator`` node's parameters for the episode ``env`` (a single twor_sim env,
    after its reset) is in: the arm, every SimConfig field (start state, noise seed
    included) and publish_rate, by the node's names (for :func:`twor_sim.testing.simulated_arm`
    or a launch file)."""
    config, timing = env.unwrapped.config, env.unwrapped.timing
    p = config.params
    out = {"masses": [p.m1, p.m2], "lengths": [p.l1, p.l2], "gravity": p.g,
           "publish_rate": timing.publish_rate}
    for f in fields(SimConfig):
        if f.name != "params":
            value = getattr(config, f.name)
            out[f.name] = list(value) if isinstance(value, tuple) else value
    return out


class PolicyNode(Node):
    """Answers every ``joint_states`` sample with the command of ``policy(observation)`` on
    ``effort_commands``: the observation is the env's, computed from the sample (its
    measured position, velocity and effort) and the episode's target; the command is the
    env's for that action (:meth:`TworSimEnv.command <twor_sim.gym.envs.TworSimEnv.command>`:
    G(θ̂) + a · effort_limits, clamped), plus the episode's disturbance for
    ``twor_sim/Hold-v0`` (sample k's, k counted from the stamp of the first sample heard,
    which must be the episode's first). ``env``: the single env after its reset (its task,
    target, disturbances, limits and publish rate); ``kwargs`` go to
    :class:`rclpy.node.Node`."""

    def __init__(self, policy: Callable, env, node_name: str = "policy", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        e = env.unwrapped
        self._policy = policy
        self._task, self._controller = e.task, e.controller
        p = e.config.params
        self._lengths = (p.l1, p.l2)
        self._target = tuple(float(x) for x in e.target)
        self._limits = e.config.effort_limits
        self._disturbance = e.disturbance
        self._period = getattr(e.task, "disturbance_period", 1)
        self._rate = e.timing.publish_rate
        self._first_ns: int | None = None  # the stamp of sample 0
        self._pub = self.create_publisher(Float64MultiArray, "effort_commands", 10)
        self.create_subscription(JointState, "joint_states", self._on_sample, 10)

    def _on_sample(self, msg: JointState) -> None:
        p, v, e = msg.position, msg.velocity, msg.effort
        t1, t2 = self._target
        obs = self._task.observe(p[0], p[1], v[0], v[1], e[0], e[1], t1, t2, self._lengths, self._limits)
        a1, a2 = np.asarray(self._policy(obs)).tolist()
        tau1, tau2, _, _ = self._controller.torque(float(a1), float(a2), p[0], p[1], v[0], v[1], t1, t2)
        tau = [tau1, tau2]
        if self._disturbance is not None:
            stamp = stamp_to_ns(msg.header.stamp)
            if self._first_ns is None:
                self._first_ns = stamp
            k = round((stamp - self._first_ns) * 1e-9 * self._rate)
            d1, d2 = self._disturbance[k // self._period].tolist()
            tau = [tau[0] + d1, tau[1] + d2]
        self._pub.publish(Float64MultiArray(data=tau))
