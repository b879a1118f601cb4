"""The single envs against Gymnasium's and Stable-Baselines3's checkers and against the core
they run on: the simulator's own sample loop (Simulator + Sensors), its clamping, its
sentences; their observations, actions and rewards against independent computations."""

import math
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import twor_sim.gym  # noqa: E402, F401  (registers the envs)
from twor_sim.gym.envs import HoldEnv, ReachEnv  # noqa: E402
from twor_sim.gym.tasks import VELOCITY_SCALE, Disturbance  # noqa: E402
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
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    # No warning but Gymnasium's note that the observation box is unbounded (velocities and
    # the pose error have no bound): the action box is [-1, 1], float32, as it recommends.
    assert [str(w.message) for w in caught if "infinity" not in str(w.message)] == []


@pytest.mark.parametrize("env_id", twor_sim.gym.ENV_IDS)
def test_stable_baselines3_check_env_passes_without_a_warning(env_id):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker",
                                      reason="Stable-Baselines3 not installed")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(gym.make(env_id), warn=True)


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
    actions = np.random.default_rng(1).uniform(-0.5, 0.5, (60, 2)).astype(np.float32)
    a = _rollout(ReachEnv(**IMPERFECT), 5, actions)
    b = _rollout(ReachEnv(**IMPERFECT), 5, actions)
    c = _rollout(ReachEnv(**IMPERFECT), 6, actions)
    obs = lambda r: np.array([x[0] for x in r])  # noqa: E731
    assert np.array_equal(obs(a), obs(b))
    assert not np.array_equal(obs(a)[0], obs(c)[0])


def gravity(q1, q2, m1=1.0, m2=1.0, l1=1.0, l2=1.0, g=9.81):
    """G(θ) of the 2R arm with point masses (Modern Robotics ch. 8), written out here."""
    return ((m1 + m2) * g * l1 * math.cos(q1) + m2 * g * l2 * math.cos(q1 + q2),
            m2 * g * l2 * math.cos(q1 + q2))


def test_one_step_is_one_sample_of_the_simulator_with_its_sensors():
    """The env against the core pieces run by hand: Simulator stepped to the sample
    boundary, Sensors seeded with the episode's noise seed, the command G(θ̂) − 4 θ̂̇ + s a · limits
    (θ̂, θ̂̇ the measured state the action answers; 4 N·m·s/rad the base controller's damping,
    s the action's span: 1 here, so that a = ±1 meets the clamp) clamped to effort_limits."""
    task = ReachEnv().task
    assert (task.base_damping, task.action_scale) == (4.0, 0.5)  # the documented defaults
    env = ReachEnv(effort_limits=(20.0, 5.0), position_noise=(0.01, 0.02), velocity_noise=(0.1, 0.1),
                   action_scale=1.0)
    obs, info = env.reset(seed=3)
    config = env.config
    assert env.timing.publish_rate == 20.0  # the task's control rate: 50 physics steps a sample
    per_sample = 50
    timing = Timing(config.physics_rate, publish_rate=20.0)
    sim, sensors = Simulator(config, schedule=timing.schedule), Sensors(config.sensors)
    measured = np.concatenate(sensors.measure(sim.positions, sim.velocities))
    assert np.array_equal(np.concatenate([info["measured_positions"], info["measured_velocities"]]), measured)
    assert info["effort"].tolist() == [0.0, 0.0] and info["time"] == 0.0
    applied = []
    for k in range(30):
        action = np.array([1.0, -1.0], np.float32) if k % 2 else np.array([0.15, 0.1], np.float32)
        q1, q2, v1, v2 = measured
        g1, g2 = gravity(q1, q2)
        want = (min(max(g1 - 4.0 * v1 + float(action[0]) * 20.0, -20.0), 20.0),
                min(max(g2 - 4.0 * v2 + float(action[1]) * 5.0, -5.0), 5.0))
        obs, reward, terminated, truncated, info = env.step(action)
        assert info["effort"].tolist() == pytest.approx(want, rel=1e-12, abs=1e-12)
        sim.set_command(info["effort"].tolist())  # (the env's own floats, to compare states bit for bit)
        sim.step(per_sample)
        measured = np.concatenate(sensors.measure(sim.positions, sim.velocities))
        assert info["positions"].tolist() == list(sim.positions)
        assert info["velocities"].tolist() == list(sim.velocities)
        got = np.concatenate([info["measured_positions"], info["measured_velocities"]])
        assert np.array_equal(got, measured)
        assert info["effort"].tolist() == list(sim.last_applied_effort)
        assert info["time"] == sim.time
        applied.append(sim.last_applied_effort)
    assert (20.0, -5.0) in applied  # clamped to effort_limits, as the node does


def _tip(q1, q2, l1=1.0, l2=1.0):
    return np.array([l1 * math.cos(q1) + l2 * math.cos(q1 + q2), l1 * math.sin(q1) + l2 * math.sin(q1 + q2)])


def test_reach_observation_is_built_from_the_measured_sample():
    env = ReachEnv(lengths=(1.2, 0.7), effort_limits=(50.0, 20.0), position_noise=(0.01, 0.01),
                   velocity_noise=(0.1, 0.1))
    env.reset(seed=5)
    target = np.array(env.target)
    for action in np.random.default_rng(2).uniform(-0.3, 0.3, (20, 2)).astype(np.float32):
        obs, _, _, _, info = env.step(action)
        (q1, q2), v, e = info["measured_positions"], info["measured_velocities"], info["effort"]
        want = np.concatenate([[math.cos(q1), math.sin(q1), math.cos(q1 + q2), math.sin(q1 + q2)],
                               v * VELOCITY_SCALE, e / [50.0, 20.0], _tip(q1, q2, 1.2, 0.7) - target, target])
        assert obs.shape == (12,) and obs == pytest.approx(want, rel=1e-12, abs=1e-12)
        assert env.observation_space.contains(obs)
        tq = info["positions"]
        assert info["distance"] == pytest.approx(np.linalg.norm(_tip(*tq, 1.2, 0.7) - target), rel=1e-12)


def test_hold_observation_is_built_from_the_measured_sample():
    env = HoldEnv(position_noise=(0.01, 0.01))
    env.reset(seed=5)
    target = np.array(env.target)
    for _ in range(10):
        obs, _, _, _, info = env.step(np.array([0.05, -0.02], np.float32))
        (q1, q2), v, e = info["measured_positions"], info["measured_velocities"], info["effort"]
        want = np.concatenate([[math.cos(q1), math.sin(q1), math.cos(q1 + q2), math.sin(q1 + q2)],
                               v * VELOCITY_SCALE, e / 100.0, np.array([q1, q2]) - target])
        assert obs.shape == (10,) and obs == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_reach_reward_is_minus_the_distance_and_the_control_cost():
    """With actions that cost (issue 35: a zero action never checked the control cost) and
    with a ctrl_cost_weight and a span of its own: −‖tip − target‖ − w ‖s a‖², a clipped to
    [−1, 1], s the action_scale (the cost of the torque added, as a fraction of the limits)."""
    for weight, scale in ((0.1, 0.5), (0.37, 1.0)):
        env = ReachEnv(ctrl_cost_weight=weight, action_scale=scale)
        env.reset(seed=0)
        target = np.array(env.target)
        actions = [np.array([0.5, -0.25], np.float32), np.array([-0.8, 0.3], np.float32),
                   np.array([2.0, -3.0], np.float32)]  # (the last clipped to [1, -1])
        for action in actions:
            _, reward, terminated, truncated, info = env.step(action)
            a = scale * np.clip(action.astype(np.float64), -1.0, 1.0)
            want = -np.linalg.norm(_tip(*info["positions"]) - target) - weight * float(a @ a)
            assert reward == pytest.approx(want, rel=1e-12)
            assert not terminated and not truncated
        assert weight * 2.0 > 0.1  # (the clipped action's cost is a whole term of the reward)


def test_hold_reward_is_one_less_the_error_and_the_control_cost():
    for weight, fall, scale in ((0.1, 1.0, 0.5), (0.5, 0.4, 0.8)):
        env = HoldEnv(ctrl_cost_weight=weight, fall_angle=fall, disturbance_torque=0.0, action_scale=scale,
                      base_pd=None)
        env.reset(seed=1)
        target = np.array(env.target)
        for action in (np.array([0.3, -0.1], np.float32), np.array([-0.2, 0.6], np.float32)):
            _, reward, terminated, _, info = env.step(action)
            a = scale * action.astype(np.float64)
            e = info["positions"] - target
            assert reward == pytest.approx(1.0 - np.linalg.norm(e) / fall - weight * float(a @ a), rel=1e-12)
            assert terminated == bool(np.any(np.abs(e) > fall))


def test_the_env_does_not_truncate_itself_the_registration_does():
    env = ReachEnv()
    env.reset(seed=0)
    assert not any(env.step(np.zeros(2, np.float32))[3] for _ in range(150))  # past 60: no TimeLimit
    env = gym.make("twor_sim/Reach-v0", max_episode_steps=3)
    env.reset(seed=0)
    assert [env.step(np.zeros(2, np.float32))[3] for _ in range(3)] == [False, False, True]


def test_the_envs_run_at_their_tasks_control_rate_unless_given():
    for env_id in twor_sim.gym.ENV_IDS:
        env = gym.make(env_id)
        assert env.unwrapped.timing.publish_rate == env.unwrapped.task.publish_rate == 20.0
        env.reset(seed=0)
        assert env.step(np.zeros(2, np.float32))[4]["time"] == pytest.approx(0.05, abs=1e-15)
        envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
        envs.reset(seed=0)
        assert envs.step(np.zeros((2, 2), np.float32))[4]["time"] == pytest.approx([0.05, 0.05], abs=1e-15)
    assert gym.make("twor_sim/Reach-v0", publish_rate=100.0).unwrapped.timing.publish_rate == 100.0


def test_the_hand_pd_finishes_a_reach_within_the_registered_episode():
    """The task can be done in its episode (Reach's target may be above the shoulder of the
    arm hanging down, a swing of up to π rad): the hand PD + G ends within 2 cm of the target,
    median of 20 episodes. (At the former 100 samples of 10 ms, 1 s, it ended at 16 cm.)"""
    from twor_sim.gym.baselines import pd_policy

    env = gym.make("twor_sim/Reach-v0")
    policy, final, ends = pd_policy(env), [], []
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        truncated = False
        while not truncated:
            obs, _, _, truncated, info = env.step(policy(obs))
        final.append(info["distance"])
        ends.append(info["time"])
    assert np.median(final) <= 0.02, final
    assert ends == pytest.approx([3.0] * 20)


def test_hold_disturbance_rows_are_the_seeds_normals_whatever_the_length():
    d = Disturbance(42, 5.0)
    first = d[0].copy()
    rows = d.rows(40)  # past a block of 16
    assert np.array_equal(rows, 5.0 * np.random.default_rng(42).standard_normal((40, 2)))
    assert np.array_equal(rows[0], first) and np.array_equal(d[33], rows[33])


def test_hold_adds_its_disturbance_to_the_command():
    env = HoldEnv(disturbance_period=3, effort_limits=(1000.0, 1000.0), base_pd=None)
    env.reset(seed=4)
    damping, span = env.task.base_damping, env.task.action_scale * 1000.0
    for k in range(8):
        last = env.unwrapped._last  # the sample the action answers
        (q1, q2), (v1, v2) = last.measured_positions, last.measured_velocities
        g1, g2 = gravity(q1, q2)
        b1, b2 = g1 - damping * v1, g2 - damping * v2  # the base controller: G(θ̂) − damping θ̂̇
        _, _, _, _, info = env.step(np.array([0.01, 0.02], np.float32))
        d = env.disturbance[k // 3]
        want = [b1 + float(np.float32(0.01)) * span + d[0], b2 + float(np.float32(0.02)) * span + d[1]]
        assert info["effort"].tolist() == pytest.approx(want, rel=1e-12)


def test_holds_base_is_the_hand_joint_pd_and_the_cost_is_on_the_whole_command():
    """Hold's action rides on the hand joint PD + G toward θ* (base_pd = GAINS["hold"]): a = 0
    commands G(θ̂) + kp (θ* − θ̂) − kd θ̂̇ (unclipped here), pd_policy is a = 0, and the cost is on
    that whole command a' (as a fraction of effort_limits, times the span)."""
    from twor_sim.gym.baselines import GAINS, pd_policy

    env = HoldEnv(disturbance_torque=0.0)
    kp, kd = env.task.base_pd
    assert (kp, kd) == GAINS["hold"]
    obs, _ = env.reset(seed=5)
    t1, t2 = env.target
    span = env.task.action_scale * np.asarray(env.config.effort_limits)
    policy = pd_policy(env)
    for _ in range(5):
        assert not policy(obs).any()
        last = env.unwrapped._last
        (q1, q2), (v1, v2) = last.measured_positions, last.measured_velocities
        g1, g2 = gravity(q1, q2)
        want = np.array([g1 + kp * (t1 - q1) - kd * v1, g2 + kp * (t2 - q2) - kd * v2])
        obs, reward, _, _, info = env.step(np.zeros(2, np.float32))
        assert info["effort"] == pytest.approx(want, rel=1e-9, abs=1e-9)
        # the cost's s a' = what the command adds to the damped base G − D θ̂̇, over the limits
        d = env.task.base_damping
        sa = (want - np.array([g1 - d * v1, g2 - d * v2])) / span * env.task.action_scale
        e = info["positions"] - np.array([t1, t2])
        cost = env.task.ctrl_cost_weight * float(sa @ sa)
        assert reward == pytest.approx(1.0 - np.linalg.norm(e) / env.task.fall_angle - cost, rel=1e-9)


def test_hold_terminates_when_the_arm_falls_away_from_the_pose():
    env = HoldEnv(gravity=9.81, disturbance_torque=0.0, base_pd=None)  # (the hand PD base would hold it)
    env.reset(seed=2)
    ends = [env.step(-np.ones(2, np.float32))[2] for _ in range(200)]  # full torque down: it falls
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
    (dict(ctrl_cost_weight=-1.0), "ctrl_cost_weight must be finite and >= 0"),
    (dict(action_scale=0.0), "action_scale must be finite and > 0"),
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
