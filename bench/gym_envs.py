"""The Gymnasium part: env-steps per second of twor_sim's envs beside Gymnasium's own arms.

``twor_sim/Reach-v0`` (one env, through ``gymnasium.make``, as Gymnasium's are) and its
native vector env at several N, beside ``Reacher-v5`` (MuJoCo), ``Acrobot-v1`` (classic
control) and a sync vector env of 16 ``Reacher-v5``, timed in the same interleaved rounds.
Every env runs under random actions drawn beforehand and resets when its episode ends.
"""

from __future__ import annotations

import numpy as np

from .timing import interleaved, summary

SIZES = (1, 16, 1024, 65536)
IMPERFECT = dict(coulomb_friction=(0.3, 0.2), damping=(0.1, 0.05), position_noise=(0.001, 0.002),
                 velocity_noise=(0.01, 0.01), encoder_resolution=(0.0005, 0.0), command_delay=2)


def _steps(env, pool, autoreset: bool = False):
    """``run(n)``: ``n`` steps of ``env`` (reset with seed 0 first) under the actions of
    ``pool`` in turn, carried on from the last call; a single env is reset when its episode
    ends, a vector env (``autoreset``) resets its arms itself."""
    env.reset(seed=0)
    state = {"i": 0}

    def run(n):
        i = state["i"]
        for _ in range(n):
            _, _, terminated, truncated, _ = env.step(pool[i % len(pool)])
            i += 1
            if not autoreset and (terminated or truncated):
                env.reset()
        state["i"] = i

    return run


def _single(env, pool):
    return _steps(env, pool)


def _vector(envs, pool):
    return _steps(envs, pool, autoreset=True)


def bench_gym(quick: bool) -> dict:
    """Env-steps/s of each env (median of interleaved rounds) and the ratios to Reacher-v5."""
    try:
        import gymnasium as gym
    except ImportError:
        return {"skipped": "gymnasium not installed (pip install -r bench/requirements.txt)"}
    import twor_sim.gym  # noqa: F401  (registers twor_sim/Reach-v0)
    from twor_sim.gym._exact import choice

    seconds, rounds = (0.2, 1) if quick else (1.5, 3)
    sizes = SIZES[:3] if quick else SIZES
    rng = np.random.default_rng(0)
    loops, per_iteration = {}, {}

    def add(name, run, n_envs):
        loops[name], per_iteration[name] = run, n_envs

    # at the node's publish_rate, 10 RK4 steps per env step (the envs' own default is 20 Hz)
    node_rate = {"publish_rate": 100.0}
    reach = gym.make("twor_sim/Reach-v0", **node_rate)
    add("twor_sim Reach-v0", _single(reach, rng.uniform(-50.0, 50.0, (1000, 2))), 1)
    errors = {}
    try:
        reacher = gym.make("Reacher-v5")
        add("Reacher-v5", _single(reacher, rng.uniform(-1.0, 1.0, (1000, 2))), 1)
        sync = gym.make_vec("Reacher-v5", num_envs=16, vectorization_mode="sync")
        add("Reacher-v5 x16 sync", _vector(sync, rng.uniform(-1.0, 1.0, (100, 16, 2))), 16)
    except Exception as e:  # mujoco missing or broken: the rest still runs
        errors["Reacher-v5"] = f"{type(e).__name__}: {e}"
    acrobot = gym.make("Acrobot-v1")
    add("Acrobot-v1", _single(acrobot, rng.integers(0, 3, 1000)), 1)
    kernels = {}
    for n in sizes:
        envs = gym.make_vec("twor_sim/Reach-v0", num_envs=n, vectorization_mode="vector_entry_point",
                            **node_rate)
        kernels[n] = envs.unwrapped.kernel
        add(f"twor_sim Reach-v0 vector N={n}", _vector(envs, rng.uniform(-50.0, 50.0, (8, n, 2))), n)
    if not quick:
        n = SIZES[-1]
        envs = gym.make_vec("twor_sim/Reach-v0", num_envs=n, vectorization_mode="vector_entry_point",
                            threads=2, **node_rate)
        add(f"twor_sim Reach-v0 vector N={n} threads=2", _vector(envs, rng.uniform(-50, 50, (8, n, 2))), n)
    if "numba" in kernels.values():  # the numpy kernel beside it (what runs without numba)
        for n in sizes[1:]:
            envs = gym.make_vec("twor_sim/Reach-v0", num_envs=n, vectorization_mode="vector_entry_point",
                                kernel="numpy", **node_rate)
            pool = rng.uniform(-50, 50, (8, n, 2))
            add(f"twor_sim Reach-v0 vector N={n} kernel=numpy", _vector(envs, pool), n)
    n_imp = 1024
    envs = gym.make_vec("twor_sim/Reach-v0", num_envs=n_imp, vectorization_mode="vector_entry_point",
                        **IMPERFECT, **node_rate)
    add(f"twor_sim Reach-v0 vector N={n_imp} imperfect", _vector(envs, rng.uniform(-50, 50, (8, n_imp, 2))),
        n_imp)

    samples = interleaved(loops, seconds, rounds)
    rates = {}
    for name, xs in samples.items():
        s = summary(xs)
        rates[name] = {"env_steps_per_s": per_iteration[name] / s["median"], "spread": s["spread"],
                       "envs_per_call": per_iteration[name]}
    base = rates.get("Reacher-v5", {}).get("env_steps_per_s")
    for v in rates.values():
        v["ratio_vs_reacher_v5"] = v["env_steps_per_s"] / base if base else None
    return {
        "method": (f"median of {rounds} interleaved rounds of ~{seconds} s per env; random actions drawn "
                   "beforehand; single envs through gymnasium.make (its wrappers), reset at episode end; "
                   "vector envs autoreset (kernel 'auto' unless named); twor_sim at the node's defaults "
                   "(physics_rate 1000 Hz, publish_rate 100 Hz: 10 RK4 steps per env step)"),
        "gymnasium": gym.__version__,
        "exact_functions": choice(),
        "vector_kernel": kernels,  # the kernel "auto" chose at each N (numba when installed)
        "errors": errors,
        "rates": rates,
    }
