"""Learn ``twor_sim/Reach-v0`` with numpy alone, then run the learned policy in ROS.

The policy is linear in a few features of the observation (no network, no torch):

    τ = W φ(obs),   φ = [J1ᵀe, J2ᵀe, θ̇1, θ̇2, cos θ1, cos(θ1 + θ2), 1]

with e the target minus the end effector (from the measured angles) and Jiᵀe the two
Jacobian-transpose terms per link, so that W can hold a Jacobian-transpose PD law plus
gravity compensation. W (2 × 7) is found by the cross-entropy method: each iteration draws
a population of W, scores each on a few episodes in the native vector env (all of them in
one ``step`` call per sample), and refits the mean and spread to the best.

Then the learned policy runs as a controller node against ``simulator_node`` in lockstep
(the testing kit), from the same episode as an env rollout, and the two runs are plotted
on one figure: they coincide, bit for bit (the script checks it).

    python examples/learn_reach.py [--iterations 25] [--population 48] [--out reach.png]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import twor_sim.gym  # noqa: F401  (registers twor_sim/Reach-v0)

ARM = dict(coulomb_friction=[0.2, 0.1], damping=[0.05, 0.05], position_noise=[1e-4, 1e-4],
           velocity_noise=[1e-3, 1e-3], command_delay=1)  # learned and run with imperfections on
N_FEATURES = 7


#: A baseline by hand: τ = Jᵀ k e − d θ̇ + G(θ) of the default arm (k = 150, d = 20).
HAND = np.array([[150.0, 150.0, -20.0, 0.0, 19.62, 9.81, 0.0], [0.0, 150.0, 0.0, -20.0, 0.0, 9.81, 0.0]])


def features(obs: np.ndarray, lengths=(1.0, 1.0)) -> np.ndarray:
    """φ(obs) for observations of shape (..., 8)."""
    l1, l2 = lengths
    q1, q2, v1, v2 = obs[..., 0], obs[..., 1], obs[..., 2], obs[..., 3]
    c1, s1, c12, s12 = np.cos(q1), np.sin(q1), np.cos(q1 + q2), np.sin(q1 + q2)
    ex = obs[..., 6] - (l1 * c1 + l2 * c12)
    ey = obs[..., 7] - (l1 * s1 + l2 * s12)
    return np.stack([-s1 * ex + c1 * ey, -s12 * ex + c12 * ey, v1, v2, c1, c12, np.ones_like(q1)], -1)


def linear_policy(w: np.ndarray):
    """The policy of one W (2 × 7): a callable observation (8,) → torques (2,)."""
    return lambda obs: w @ features(obs)


def evaluate(envs, ws: np.ndarray, episodes: int, seed: int) -> np.ndarray:
    """Mean return of each W of ``ws`` (P, 2, 7) over ``episodes`` episodes each (arm
    p·episodes + j runs W p), all in one vector env of P · episodes arms."""
    obs, _ = envs.reset(seed=seed)
    w = np.repeat(ws, episodes, axis=0)
    total = np.zeros(len(w))
    steps = envs.task.episode_steps
    for _ in range(steps):
        obs, reward, *_ = envs.step(np.einsum("nij,nj->ni", w, features(obs)))
        total += reward
    return total.reshape(len(ws), episodes).mean(axis=1)


def learn(iterations: int, population: int, episodes: int, elite: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    envs = gym.make_vec("twor_sim/Reach-v0", num_envs=population * episodes,
                        vectorization_mode="vector_entry_point", **ARM)
    mean, std = np.zeros((2, N_FEATURES)), np.full((2, N_FEATURES), 30.0)
    for it in range(iterations):
        ws = mean + std * rng.standard_normal((population, 2, N_FEATURES))
        scores = evaluate(envs, ws, episodes, seed=1000 * it)
        best = ws[np.argsort(scores)[-elite:]]
        mean, std = best.mean(axis=0), best.std(axis=0) + 1.0 / (it + 1)
        print(f"iteration {it + 1:2d}: best return {scores.max():8.2f}, mean {scores.mean():8.2f}")
    return mean


def _tip(q) -> np.ndarray:
    return np.array([np.cos(q[0]) + np.cos(q[0] + q[1]), np.sin(q[0]) + np.sin(q[0] + q[1])])


def env_rollout(env, policy, seed: int):
    obs, info = env.reset(seed=seed)
    rows = [info["positions"]]
    for _ in range(env.task.episode_steps):
        obs, _, _, _, info = env.step(policy(obs))
        rows.append(info["positions"])
    return np.array(rows), obs[6:8]


def ros_rollout(env, policy):
    """The same episode through simulator_node in lockstep (the env just reset)."""
    from twor_sim.gym.ros_bridge import PolicyNode, simulator_parameters
    from twor_sim.testing import simulated_arm

    with simulated_arm(**simulator_parameters(env)) as arm:
        arm.add_node(PolicyNode(policy, env, context=arm.context))
        arm.run(env.task.episode_steps / env.timing.publish_rate)
        return arm.trajectory


def plot(path, t, env_q, ros_q, target):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tip = lambda q: (np.cos(q[:, 0]) + np.cos(q.sum(1)), np.sin(q[:, 0]) + np.sin(q.sum(1)))  # noqa: E731
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.2))
    ax1.plot(*tip(env_q), lw=3, alpha=0.5, label="env (twor_sim/Reach-v0)")
    ax1.plot(*tip(ros_q), "k--", lw=1, label="ROS (simulator_node, lockstep)")
    ax1.plot(*target, "r*", ms=14, label="target")
    ax1.set(xlabel="x (m)", ylabel="y (m)", aspect="equal", title="end effector")
    ax1.legend(fontsize=8)
    for j in range(2):
        ax2.plot(t, env_q[:, j], lw=3, alpha=0.5, label=f"θ{j + 1} env")
        ax2.plot(t, ros_q[:, j], "k--", lw=1, label=f"θ{j + 1} ROS")
    ax2.set(xlabel="t (s)", ylabel="rad", title="joint angles")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--iterations", type=int, default=25)
    ap.add_argument("--population", type=int, default=48)
    ap.add_argument("--episodes", type=int, default=4, help="episodes per candidate and iteration")
    ap.add_argument("--elite", type=int, default=8)
    ap.add_argument("--out", default="reach.png")
    ap.add_argument("--no-ros", action="store_true", help="learn and evaluate only")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    w = learn(args.iterations, args.population, args.episodes, args.elite)
    print(f"learned in {time.perf_counter() - t0:.0f} s: W =\n{np.array2string(w, precision=2)}")
    check = gym.make_vec("twor_sim/Reach-v0", num_envs=64, vectorization_mode="vector_entry_point", **ARM)
    learned, by_hand = evaluate(check, np.stack([w, HAND]), 32, seed=777)
    print(f"mean return on 32 new episodes: learned {learned:.1f}, a Jacobian-transpose PD with "
          f"gravity compensation tuned by hand {by_hand:.1f}")
    policy = linear_policy(w)
    env = gym.make("twor_sim/Reach-v0", **ARM).unwrapped
    env_q, target = env_rollout(env, policy, seed=12345)
    q1, q2 = env_q[-1]
    tip = np.array([np.cos(q1) + np.cos(q1 + q2), np.sin(q1) + np.sin(q1 + q2)])
    print(f"a new episode: the end effector ends {np.linalg.norm(tip - target):.3f} m from the target "
          f"(it started {np.linalg.norm(_tip(env_q[0]) - target):.3f} m away)")
    if args.no_ros:
        return 0
    env.reset(seed=12345)
    rec = ros_rollout(env, policy)
    same = np.array_equal(rec.positions, env_q)
    print(f"ROS lockstep run == env rollout, bit for bit: {same}")
    plot(args.out, rec.t, env_q, rec.positions, target)
    print(f"wrote {args.out}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
