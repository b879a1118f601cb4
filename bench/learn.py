"""The learning part (``make bench ARGS="--only learn"``): Stable-Baselines3 with its defaults
learns ``twor_sim/Reach-v0``, ``twor_sim/Hold-v0`` and Gymnasium's ``Reacher-v5`` in the same
run; and PPO's rollouts through the native-vector adapter beside ``make_vec_env``.

A benchmark, not a test: each training is a child process (``python -m bench.learn --job
NAME``, one torch thread), ``LEARN_JOBS`` (default 2) at a time; wall times are of that
run on that machine. Every policy is scored on 20 deterministic episodes, seeds
10000–10019: the final tip distance (m: Reach's ``info["distance"]``, Reacher-v5's
fingertip − target) and the return; the hand-made policies beside them on the same seeds
(:mod:`twor_sim.gym.baselines`: Reach's Jacobian-transpose PD + G, Hold's joint PD + G).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

EVAL_SEEDS = tuple(range(10000, 10020))
SAC_STEPS, PPO_STEPS = 30_000, 100_000

#: name: (algorithm, env id, seed, steps, how: "single" | "make_vec_env")
JOBS = {
    "sac_reach_0": ("SAC", "twor_sim/Reach-v0", 0, SAC_STEPS, "single"),
    "sac_reach_1": ("SAC", "twor_sim/Reach-v0", 1, SAC_STEPS, "single"),
    "sac_hold_0": ("SAC", "twor_sim/Hold-v0", 0, SAC_STEPS, "single"),
    "sac_hold_1": ("SAC", "twor_sim/Hold-v0", 1, SAC_STEPS, "single"),
    "sac_reacher_0": ("SAC", "Reacher-v5", 0, SAC_STEPS, "single"),
    "ppo_reach_0": ("PPO", "twor_sim/Reach-v0", 0, PPO_STEPS, "make_vec_env"),
    "ppo_reach_1": ("PPO", "twor_sim/Reach-v0", 1, PPO_STEPS, "make_vec_env"),
    "ppo_reach_2": ("PPO", "twor_sim/Reach-v0", 2, PPO_STEPS, "make_vec_env"),
    "ppo_reach_3": ("PPO", "twor_sim/Reach-v0", 3, PPO_STEPS, "make_vec_env"),
    "ppo_reacher_0": ("PPO", "Reacher-v5", 0, PPO_STEPS, "make_vec_env"),
}
N_ENVS = 8
QUICK = ("sac_reach_0",)  # the smoke run's (--quick; a PPO rollout alone is 16,384 steps)


def _missing() -> str | None:
    for module in ("stable_baselines3", "torch", "mujoco"):
        try:
            __import__(module)
        except ImportError:
            return f"{module} is not installed (pip install -r bench/requirements.txt)"
    return None


# ---------------------------------------------------------------- in the child


def _hand_policy(env_id: str):
    """The hand PD + G policy of a twor_sim env (:func:`twor_sim.gym.baselines.pd_policy`),
    or None."""
    import gymnasium as gym

    from twor_sim.gym.baselines import pd_policy

    return pd_policy(gym.make(env_id)) if env_id.startswith("twor_sim/") else None


def _final_distance(env, info) -> float | None:
    if "distance" in info:
        return float(info["distance"])
    u = env.unwrapped
    if hasattr(u, "get_body_com"):  # Reacher-v5
        return float(np.linalg.norm(u.get_body_com("fingertip") - u.get_body_com("target")))
    return None


def evaluate(env_id: str, policy) -> dict:
    """Final distance and return of ``policy`` (observation → action) on the 20 seeds."""
    import gymnasium as gym

    import twor_sim.gym  # noqa: F401

    env = gym.make(env_id)
    distances, returns, lengths = [], [], []
    for seed in EVAL_SEEDS:
        obs, info = env.reset(seed=seed)
        total, done, n = 0.0, False, 0
        while not done:
            obs, r, terminated, truncated, info = env.step(policy(obs))
            total += float(r)
            n += 1
            done = terminated or truncated
        distances.append(_final_distance(env, info))
        returns.append(total)
        lengths.append(n)
    out = {"return_median": statistics.median(returns), "return_mean": statistics.fmean(returns),
           "returns": returns, "episode_length_mean": statistics.fmean(lengths)}
    if distances[0] is not None:
        out.update(final_distance_median=statistics.median(distances),
                   final_distance_mean=statistics.fmean(distances), final_distances=distances)
    return out


def run_job(name: str, steps: int | None = None) -> dict:
    import torch

    torch.set_num_threads(1)
    import gymnasium as gym
    import stable_baselines3 as sb3
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import Logger

    import twor_sim.gym  # noqa: F401

    algo, env_id, seed, default_steps, how = JOBS[name]
    steps = steps or default_steps
    env = make_vec_env(env_id, n_envs=N_ENVS, seed=seed) if how == "make_vec_env" else gym.make(env_id)
    model = getattr(sb3, algo)("MlpPolicy", env, seed=seed, verbose=0)
    model.set_logger(Logger(None, []))  # (else SB3 makes a /tmp/SB3-<date> folder per learn())
    t0, c0 = time.perf_counter(), time.process_time()
    model.learn(steps)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    result = {"algorithm": algo, "env": env_id, "seed": seed, "steps": steps, "how": how,
              "wall_s": round(wall, 1), "cpu_s": round(cpu, 1), "steps_per_s": round(steps / wall, 1),
              "policy": evaluate(env_id, lambda o: model.predict(o, deterministic=True)[0])}
    hand = _hand_policy(env_id)
    if hand is not None:
        result["hand"] = evaluate(env_id, hand)
    return result


def _rollout_rate(make_env, calls: int) -> float:
    """PPO (defaults) env-steps/s while it collects a rollout (policy forward, env step,
    buffer): ``calls`` steps of the vector env after 20 warm-up steps, then stop (before any
    training)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import Logger

    class Clock(BaseCallback):
        def _on_step(self) -> bool:
            if self.n_calls == 20:
                self.t0 = time.perf_counter()
            if self.n_calls == 20 + calls:
                self.rate = calls * self.training_env.num_envs / (time.perf_counter() - self.t0)
                return False
            return True

    clock = Clock()
    model = PPO("MlpPolicy", make_env(), seed=0, verbose=0)
    model.set_logger(Logger(None, []))  # (else SB3 makes a /tmp/SB3-<date> folder per learn())
    model.learn(10**9, callback=clock)
    return clock.rate


def run_throughput(quick: bool = False) -> dict:
    """PPO's rollout env-steps/s: make_vec_env n_envs = 8 (DummyVecEnv of single envs) and
    the native-vector adapter at n_envs = 8 and 256, interleaved over 3 rounds (medians)."""
    import torch

    torch.set_num_threads(1)
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecMonitor

    from twor_sim.gym import SB3VecEnv

    env_id = "twor_sim/Reach-v0"
    kinds = {
        "make_vec_env n_envs=8": (lambda: make_vec_env(env_id, n_envs=8, seed=0), 1500),
        "SB3VecEnv n_envs=8": (lambda: VecMonitor(SB3VecEnv(env_id, n_envs=8, seed=0)), 1500),
        "SB3VecEnv n_envs=256": (lambda: VecMonitor(SB3VecEnv(env_id, n_envs=256, seed=0)), 300),
    }
    rounds = 1 if quick else 3
    samples: dict = {k: [] for k in kinds}
    for _ in range(rounds):
        for k, (make, calls) in kinds.items():
            samples[k].append(_rollout_rate(make, calls // 30 if quick else calls))
    rates = {k: statistics.median(v) for k, v in samples.items()}
    base = rates["make_vec_env n_envs=8"]
    return {"env": env_id, "rates": rates, "samples": samples,
            "ratios_vs_make_vec_env_8": {k: v / base for k, v in rates.items()}}


# ---------------------------------------------------------------- the part


def _child(args: list, out: Path) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, "-m", "bench.learn", *args, "--out", str(out)], env=env,
                            cwd=Path(__file__).resolve().parent.parent)


def bench_learn(quick: bool = False, jobs: int | None = None) -> dict:
    """Every training of :data:`JOBS` and the throughput, ``jobs`` child processes at a time
    (``LEARN_JOBS``, default 2); ``quick``: :data:`QUICK` only, 1/150 of the steps (a smoke
    run of the code: no learning)."""
    missing = _missing()
    if missing:
        return {"skipped": missing}
    jobs = jobs or int(os.environ.get("LEARN_JOBS", "2"))
    names = QUICK if quick else tuple(JOBS)
    todo = [([f"--job={n}"] + (["--quick"] if quick else []), n) for n in names]
    todo.append((["--throughput"] + (["--quick"] if quick else []), "throughput"))
    results, running = {}, []
    with tempfile.TemporaryDirectory(prefix="twor_learn_") as tmp:
        while todo or running:
            while todo and len(running) < jobs:
                args, name = todo.pop(0)
                out = Path(tmp) / f"{name}.json"
                print(f"[bench]   learn: {name} ...", flush=True)
                running.append((name, out, _child(args, out)))
            time.sleep(1.0)
            for item in list(running):
                name, out, proc = item
                if proc.poll() is not None:
                    running.remove(item)
                    results[name] = json.loads(out.read_text()) if proc.returncode == 0 and out.exists() \
                        else {"error": f"exit {proc.returncode}"}
                    print(f"[bench]   learn: {name} done", flush=True)
    return {"runs": {n: results[n] for n in names}, "throughput": results["throughput"], "jobs": jobs,
            "quick": quick, "eval_seeds": [EVAL_SEEDS[0], EVAL_SEEDS[-1]]}


def learn_rows(s: dict, t) -> None:
    runs = s["runs"]

    def dist(name):
        return runs.get(name, {}).get("policy", {}).get("final_distance_median")

    sac = [dist("sac_reach_0"), dist("sac_reach_1")]
    reacher = dist("sac_reacher_0")
    if None not in sac:
        med = statistics.median(sac)
        t.row("SAC 30k, Reach-v0: median final tip distance (m), seeds 0 / 1",
              f"{sac[0]:.3f} / {sac[1]:.3f}", f"Reacher-v5 {reacher:.3f}" if reacher else "—", "—",
              "≤ 0.10 m", med <= 0.10)
    ppo = [d for d in (dist(f"ppo_reach_{k}") for k in range(4)) if d is not None]
    ppo_reacher = dist("ppo_reacher_0")
    if ppo:
        med = statistics.median(ppo)
        t.row(f"PPO 100k make_vec_env ×8, Reach-v0: final tip distance (m), seeds 0–{len(ppo) - 1}, median",
              f"{' / '.join(f'{d:.3f}' for d in ppo)}: {med:.3f}",
              f"Reacher-v5 {ppo_reacher:.3f}" if ppo_reacher else "—", "—", "≤ 0.30 m", med <= 0.30)
    hold = [runs[n] for n in ("sac_hold_0", "sac_hold_1") if "policy" in runs.get(n, {})]
    if hold:
        rs, h = [x["policy"]["return_median"] for x in hold], hold[0]["hand"]["return_median"]
        r = statistics.median(rs)
        t.row(f"SAC 30k, Hold-v0: median return, seeds 0–{len(rs) - 1}, median",
              f"{' / '.join(f'{x:.2f}' for x in rs)}: {r:.2f}", f"joint PD + G {h:.2f}", f"{r - h:+.2f}",
              "> PD + G", r > h)
    th = s.get("throughput", {})
    if "rates" in th:
        base = th["rates"]["make_vec_env n_envs=8"]
        for k, v in th["rates"].items():
            if k.startswith("SB3VecEnv"):
                big = k.endswith("256")
                t.row(f"PPO rollout env-steps/s, {k}", f"{v:.3g}", f"make_vec_env ×8 {base:.3g}",
                      f"{v / base:.2f}×", "≥ 5×" if big else "—", (v / base >= 5.0) if big else None)


def markdown(s: dict) -> str:
    """The part's results as a Markdown table (for bench/RESULTS.md): one row per training."""
    lines = ["| run | env | steps | wall (s) | final tip distance, median (mean) m | return, median "
             "| hand PD + G: distance m, return |", "|---|---|---|---|---|---|---|"]
    for name, r in s["runs"].items():
        if "policy" not in r:
            lines.append(f"| {name} | — | — | — | {r.get('error', r.get('skipped', 'not run'))} | | |")
            continue
        p, h = r["policy"], r.get("hand")
        d = (f"{p['final_distance_median']:.3f} ({p['final_distance_mean']:.3f})"
             if "final_distance_median" in p else "—")
        hand = "—"
        if h:
            hd = f"{h['final_distance_median']:.3f}, " if "final_distance_median" in h else ""
            hand = f"{hd}{h['return_median']:.1f}"
        how = " (make_vec_env × 8)" if r["how"] == "make_vec_env" else ""
        lines.append(f"| {r['algorithm']}{how}, seed {r['seed']} | {r['env']} | {r['steps']} "
                     f"| {r['wall_s']:.0f} | {d} | {p['return_median']:.1f} | {hand} |")
    th = s.get("throughput", {})
    if "rates" in th:
        lines += ["", "| PPO rollout, twor_sim/Reach-v0 | env-steps/s | × make_vec_env n_envs = 8 |",
                  "|---|---|---|"]
        base = th["rates"]["make_vec_env n_envs=8"]
        lines += [f"| {k} | {v:.3g} | {v / base:.2f} |" for k, v in th["rates"].items()]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.learn", description=__doc__.split("\n")[0])
    ap.add_argument("--job", choices=sorted(JOBS))
    ap.add_argument("--throughput", action="store_true")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--markdown", type=Path, default=None, metavar="JSON",
                    help="print the learn part of a results file (bench/results.json) as Markdown")
    args = ap.parse_args(argv)
    if args.markdown:
        results = json.loads(args.markdown.read_text())
        print(markdown(results.get("learn", results)))
        return 0
    if args.out is None:
        ap.error("--out is required")
    if args.job:
        steps = JOBS[args.job][3] // 150 if args.quick else None
        result = run_job(args.job, steps)
    elif args.throughput:
        result = run_throughput(args.quick)
    else:
        result = bench_learn(args.quick)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
