"""A policy learned in the env meets ``simulator_node``: run as a controller node in
lockstep through the testing kit, it reproduces the env's rollout bit for bit (true and
measured states, applied torques), with the imperfections on: the node computes the env's
observation from each joint_states sample and the env's command from each action."""

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("rclpy")

from twor_sim.gym.envs import HoldEnv, ReachEnv  # noqa: E402
from twor_sim.gym.ros_bridge import PolicyNode, simulator_parameters  # noqa: E402

pytestmark = pytest.mark.ros

IMPERFECT = dict(coulomb_friction=(0.3, 0.2), damping=(0.1, 0.05), position_noise=(0.001, 0.002),
                 velocity_noise=(0.01, 0.01), encoder_resolution=(0.0005, 0.0), command_delay=2)
STEPS = 150


def linear_policy(seed, size):
    w = np.random.default_rng(seed).normal(0.0, 0.3, (2, size + 1))
    return lambda obs: np.clip(w @ np.append(obs, 1.0), -1.0, 1.0).astype(np.float32)


def assert_replays_bit_for_bit(twor_arm, env, policy):
    obs, info = env.reset(seed=4)
    positions, velocities = [info["positions"]], [info["velocities"]]
    measured = [np.concatenate([info["measured_positions"], info["measured_velocities"]])]
    efforts = [info["effort"]]
    arm = twor_arm(**simulator_parameters(env))
    arm.add_node(PolicyNode(policy, env, context=arm.context))
    for _ in range(STEPS):
        obs, _, _, _, info = env.step(policy(obs))
        positions.append(info["positions"])
        velocities.append(info["velocities"])
        measured.append(np.concatenate([info["measured_positions"], info["measured_velocities"]]))
        efforts.append(info["effort"])
    arm.run(STEPS / env.timing.publish_rate)
    rec = arm.trajectory
    assert len(rec) == STEPS + 1
    assert np.array_equal(rec.positions, np.array(positions))
    assert np.array_equal(rec.velocities, np.array(velocities))
    assert np.array_equal(np.hstack([rec.measured_positions, rec.measured_velocities]), np.array(measured))
    assert np.array_equal(rec.efforts, np.array(efforts))
    assert not np.array_equal(rec.positions, rec.measured_positions)  # the noise was on


@pytest.mark.parametrize("env_class", [ReachEnv, HoldEnv])
def test_a_fixed_linear_policy_in_ros_lockstep_is_the_env_rollout_bit_for_bit(twor_arm, env_class):
    env = env_class(**IMPERFECT)
    assert_replays_bit_for_bit(twor_arm, env, linear_policy(1, env.observation_space.shape[0]))


def test_a_stable_baselines3_policy_in_ros_lockstep_is_the_env_rollout_bit_for_bit(twor_arm):
    sb3 = pytest.importorskip("stable_baselines3", reason="Stable-Baselines3 not installed")
    import gymnasium as gym
    from stable_baselines3.common.logger import Logger

    model = sb3.SAC("MlpPolicy", gym.make("twor_sim/Reach-v0", **IMPERFECT), learning_starts=50, seed=0)
    model.set_logger(Logger(None, []))  # (else SB3 makes a /tmp/SB3-<date> folder per learn())
    model.learn(150)  # (a few gradient steps: a policy SAC made, not its initial one)
    env = ReachEnv(**IMPERFECT)
    assert_replays_bit_for_bit(twor_arm, env, lambda obs: model.predict(obs, deterministic=True)[0])
