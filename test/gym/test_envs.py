"""The single envs against Gymnasium's checker and against the core they run on: the
simulator's own sample loop (Simulator + Sensors), its clamping, its sentences."""

import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import twor_sim.gym  # noqa: E402, F401  (registers the envs)
from twor_sim.gym.envs import HoldEnv, ReachEnv  # noqa: E402
from twor_sim.gym.vector import HoldVectorEnv, ReachVectorEnv  # noqa: E402
from twor_sim.sim.command_input import CommandRejected  # noqa: E402
from twor_sim.sim.sensors import Sensors  # noqa: E402
from twor_sim.sim.simulation import Simulator  # noqa: E402
from twor_sim.sim.time_modes import Timing  # noqa: E402
from twor_sim.validation import InvalidValue  # noqa: E402

IMPERFECT = dict(coulomb_friction=(0.3, 0.2), damping=(0.1, 0.05), position_noise=(0.001, 0.002),
                 velocity_noise=(0.01, 0.01), encoder_resolution=(0.0005, 0.0), command_delay=2)


@pytest.mark.parametrize("env_id", twor_sim.gym.ENV_IDS)
@pytest.mark.parametrize("arguments", [{}, IMPERFECT], ids=["ideal", "imperfect"])
def test_check_env_passes(env_id, arguments):
    env = gym.make(env_id, render_mode="rgb_array", **arguments)
    check_env(env.unwrapped)


@pytest.mark.parametrize("env_id, single, vector", [("twor_sim/Reach-v0", ReachEnv, ReachVectorEnv),
                                                    ("twor_sim/Hold-v0", HoldEnv, HoldVectorEnv)])
def test_registered_with_the_native_vector_env_as_vector_entry_point(env_id, single, vector):
    assert isinstance(gym.make(env_id).unwrapped, single)
    envs = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(envs, vector) and envs.num_envs == 3
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP


def _rollout(env, seed, actions):
    out = [env.reset(seed=seed)]
    out += [env.step(a) for a in actions]
    return out


def test_the_seed_fixes_start_target_and_noise():
    actions = np.random.default_rng(1).uniform(-50, 50, (60, 2))
    a = _rollout(ReachEnv(**IMPERFECT), 5, actions)
    b = _rollout(ReachEnv(**IMPERFECT), 5, actions)
    c = _rollout(ReachEnv(**IMPERFECT), 6, actions)
    obs = lambda r: np.array([x[0] for x in r])  # noqa: E731
    assert np.array_equal(obs(a), obs(b))
    assert not np.array_equal(obs(a)[0], obs(c)[0])


def test_one_step_is_one_sample_of_the_simulator_with_its_sensors():
    """The env against the core pieces run by hand: Simulator stepped to the sample
    boundary, Sensors seeded with the episode's noise seed, the command clamped."""
    env = ReachEnv(effort_limits=(20.0, 5.0), position_noise=(0.01, 0.02), velocity_noise=(0.1, 0.1))
    obs, info = env.reset(seed=3)
    config = env.config
    timing = Timing(config.physics_rate)
    sim, sensors = Simulator(config, schedule=timing.schedule), Sensors(config.sensors)
    assert np.array_equal(obs[:4], np.concatenate(sensors.measure(sim.positions, sim.velocities)))
    assert obs[4:6].tolist() == [0.0, 0.0] and info["time"] == 0.0
    for k in range(30):
        action = np.array([100.0, -100.0]) if k % 2 else np.array([3.0, 1.0])
        obs, reward, terminated, truncated, info = env.step(action)
        sim.set_command(action.tolist())
        sim.step(10)
        assert info["positions"].tolist() == list(sim.positions)
        assert info["velocities"].tolist() == list(sim.velocities)
        assert np.array_equal(obs[:4], np.concatenate(sensors.measure(sim.positions, sim.velocities)))
        assert obs[4:6].tolist() == list(sim.last_applied_effort)
        assert info["time"] == sim.time
    assert sim.last_applied_effort == (20.0, -5.0)  # clamped to effort_limits, as the node does


def test_reach_reward_is_minus_the_distance_and_the_control_cost():
    env = ReachEnv(gravity=0.0)
    obs, _ = env.reset(seed=0)
    _, reward, terminated, truncated, info = env.step(np.zeros(2))
    q1, q2 = info["positions"]
    tip = np.array([math.cos(q1) + math.cos(q1 + q2), math.sin(q1) + math.sin(q1 + q2)])
    assert reward == pytest.approx(-np.linalg.norm(tip - obs[6:8]), rel=1e-12)
    assert not terminated and not truncated


def test_reach_truncates_after_episode_steps():
    env = ReachEnv(episode_steps=3)
    env.reset(seed=0)
    assert [env.step(np.zeros(2))[3] for _ in range(3)] == [False, False, True]


def test_hold_terminates_when_the_arm_falls_away_from_the_pose():
    env = HoldEnv(gravity=9.81, disturbance_torque=0.0)
    env.reset(seed=2)
    ends = [env.step(np.zeros(2))[2] for _ in range(200)]  # no torque: it falls
    assert any(ends)


def test_fixed_start_state_and_noise_seed_arguments():
    env = ReachEnv(initial_positions=(0.3, -0.5), initial_velocities=(0.0, 0.0), noise_seed=7)
    _, info = env.reset(seed=1)
    assert info["positions"].tolist() == [0.3, -0.5]
    assert env.config.noise_seed == 7


@pytest.mark.parametrize("arguments, sentence", [
    (dict(masses=[1.0, -1.0]), "masses must be > 0"),
    (dict(publish_rate=5000.0), "publish_rate must be >= 1 and <= physics_rate"),
    (dict(command_delay=-1), "command_delay must be a whole number of samples >= 0"),
    (dict(integrator="euler"), "integrator must be one of rk4, symplectic_euler"),
    (dict(episode_steps=0), "episode_steps must be a whole number >= 1"),
])
def test_bad_arguments_are_refused_with_the_simulators_sentence(arguments, sentence):
    with pytest.raises(InvalidValue, match=sentence):
        ReachEnv(**arguments)


def test_an_unknown_argument_is_a_type_error():
    with pytest.raises(TypeError, match="unknown argument"):
        ReachEnv(mass=[1.0, 1.0])


def test_a_nan_action_is_rejected_as_the_node_rejects_a_command():
    env = ReachEnv()
    env.reset(seed=0)
    with pytest.raises(CommandRejected):
        env.step(np.array([math.nan, 0.0]))


def test_render_is_a_picture_of_the_arm():
    env = HoldEnv(render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (256, 256, 3) and img.dtype == np.uint8
    assert (img != 255).any() and (img == [220, 30, 30]).all(axis=2).any()  # the arm, the target


def test_the_core_does_not_import_gymnasium():
    import subprocess
    import sys

    code = ("import sys, twor_sim.sim.sample_loop, twor_sim.sim.simulation, twor_sim.model.integrators, "
            "twor_sim.testing; print('gymnasium' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False"]
