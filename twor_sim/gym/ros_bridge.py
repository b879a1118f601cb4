"""From an env to ROS: a policy (any callable observation → torques) as a controller node
answering ``simulator_node``'s samples, and the simulator parameters that reproduce an
env's episode. In lockstep the ROS run is the env's rollout, bit for bit: the same sample
loop (:class:`~twor_sim.sim.sample_loop.SampleLoop`), the same configuration and noise
seed, the same observations (a ``joint_states`` sample is observation 0–5), the same
commands (the policy's action clamped to ``effort_limits``).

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
    """Answers every ``joint_states`` sample with ``policy(observation)`` on
    ``effort_commands``: the observation is the env's (position, velocity, effort of the
    sample, then the episode's target), the command the action clamped to ±effort_limits,
    plus the episode's disturbance for ``twor_sim/Hold-v0`` (sample k's, k counted from
    the stamp of the first sample heard, which must be the episode's first). ``env``: the
    single env after its reset (its target, disturbances, limits and publish rate);
    ``kwargs`` go to :class:`rclpy.node.Node`."""

    def __init__(self, policy: Callable, env, node_name: str = "policy", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        e = env.unwrapped
        self._policy = policy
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
        obs = np.array([p[0], p[1], v[0], v[1], e[0], e[1], *self._target], dtype=np.float64)
        a1, a2 = self._policy(obs)
        l1, l2 = self._limits
        tau = [min(max(float(a1), -l1), l1), min(max(float(a2), -l2), l2)]
        if self._disturbance is not None:
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if self._first_ns is None:
                self._first_ns = stamp
            k = round((stamp - self._first_ns) * 1e-9 * self._rate)
            d1, d2 = self._disturbance[min(k // self._period, len(self._disturbance) - 1)].tolist()
            tau = [tau[0] + d1, tau[1] + d2]
        self._pub.publish(Float64MultiArray(data=tau))
