"""Core benchmarks (no ROS): one RK4 step of one arm, and a batch of arms.

* ``step``: twor_sim's scalar RK4 step (``make_stepper('rk4', ...)``, the fast path a
  simulator uses) vs MuJoCo ``mj_step`` with its RK4 integrator vs an RK4 over
  Pinocchio's ``aba``, all on the same arm, all driven from a Python loop, timed
  interleaved. Before timing, the three trajectories are compared (they must agree to
  :data:`TRAJECTORY_TOLERANCE`). Also the cost per step of ``Simulator.step(n)``.
* ``batch``: arm-steps per second of the batch path (the vector env's numba kernel, the
  core's rk4 compiled; without numba ``backend=ARRAY``, each arm on floats) for several N,
  vs the single-arm loop measured in ``step``.
"""

from __future__ import annotations

import numpy as np

from twor_sim.model.dynamics import ARRAY, ArmParams
from twor_sim.model.integrators import make_stepper
from twor_sim.sim.simulation import SimConfig, Simulator

from . import models
from .timing import interleaved, summary

__all__ = ["ARM", "DT", "bench_step", "bench_batch"]

ARM = ArmParams(1.0, 1.0, 1.0, 1.0)  # the simulator's defaults
DT = 1e-3  # the simulator's default physics_rate, 1 kHz
START = (0.3, -0.5, 0.0, 0.0)  # θ1, θ2, θ̇1, θ̇2: the release pose, twor_sim.defaults.RELEASE_POSE
TORQUE = (0.5, -0.2)  # for the trajectory check: non-zero, so torque signs are checked too
CHECK_STEPS = 1000  # 1 s of simulated time
TRAJECTORY_TOLERANCE = 1e-9  # rad, rad/s: "the same arm" (observed ~3e-12 and ~1e-15)


def single_arm_loop():
    """``loop(n)``: n RK4 steps of one arm through twor_sim's scalar stepper, from START."""
    step = make_stepper("rk4", ARM, DT)

    def twor(n):
        s = START
        for _ in range(n):
            s = step(*s, 0.0, 0.0)

    return twor


def bench_step(quick: bool) -> dict:
    """One RK4 step of one arm (µs), twor_sim vs MuJoCo vs Pinocchio, plus Simulator.step."""
    seconds, rounds = (0.02, 3) if quick else (0.15, 9)
    out: dict = {"arm": {"m1": ARM.m1, "m2": ARM.m2, "l1": ARM.l1, "l2": ARM.l2, "g": ARM.g},
                 "dt": DT, "method": f"median of {rounds} interleaved rounds, Python loop, gc off"}

    dev = models.max_deviation(ARM, DT, START, TORQUE, CHECK_STEPS)
    out["trajectory_check"] = {
        "what": f"max deviation from twor_sim over {CHECK_STEPS} steps from {START}, tau={TORQUE}",
        "tolerance": TRAJECTORY_TOLERANCE,
        "mujoco_point_inertia": models.POINT_INERTIA,
        **dev,
        "same_arm": all(d is None or max(d.values()) <= TRAJECTORY_TOLERANCE for d in dev.values()),
    }

    loops = {"twor_sim": single_arm_loop()}

    try:
        import mujoco
    except ImportError:
        out["mujoco_skipped"] = "mujoco not installed (pip install -r bench/requirements.txt)"
    else:
        m, d = models.mujoco_arm(ARM, DT, START, (0.0, 0.0))
        mj_step = mujoco.mj_step

        def mj(n):
            d.qpos[:], d.qvel[:] = START[:2], START[2:]
            for _ in range(n):
                mj_step(m, d)

        def mj_nstep(n):
            d.qpos[:], d.qvel[:] = START[:2], START[2:]
            mj_step(m, d, n)

        loops["mujoco"] = mj
        loops["mujoco_nstep"] = mj_nstep

    try:
        pin_step = models.pinocchio_rk4(ARM, DT)
    except ImportError:
        out["pinocchio_skipped"] = "pin not installed (pip install -r bench/requirements.txt)"
    else:
        def pin(n):
            q, v, tau = np.array(START[:2]), np.array(START[2:]), np.zeros(2)
            for _ in range(n):
                q, v = pin_step(q, v, tau)

        loops["pinocchio"] = pin

    sim = Simulator(SimConfig(params=ARM, physics_rate=1.0 / DT, initial_positions=START[:2]))
    chunk = 1000

    def sim_chunk(n):  # Simulator.step(1000): the cost per step when a node steps in batches
        full, rest = divmod(n, chunk)
        for _ in range(full):
            sim.step(chunk)
        sim.step(rest)

    def sim_single(n):  # Simulator.step(1) once per call: a node that steps once per tick
        for _ in range(n):
            sim.step(1)

    loops["simulator_step_1000"] = sim_chunk
    loops["simulator_step_1"] = sim_single

    samples = interleaved(loops, seconds, rounds)
    times = {name: summary(xs, 1e6) for name, xs in samples.items()}
    out["us_per_step"] = times
    twor_us = times["twor_sim"]["median"]
    if "mujoco" in times:
        ratios = [a / b for a, b in zip(samples["twor_sim"], samples["mujoco"])]
        out["ratio_vs_mujoco"] = twor_us / times["mujoco"]["median"]
        out["ratio_vs_mujoco_per_round"] = summary(ratios)
        out["ratio_vs_mujoco_nstep"] = twor_us / times["mujoco_nstep"]["median"]
    if "pinocchio" in times:
        out["ratio_vs_pinocchio"] = twor_us / times["pinocchio"]["median"]
    return out


def bench_batch(quick: bool) -> dict:
    """Arm-steps per second of the batch stepper for several batch sizes N, against
    the single-arm loop timed in the same rounds."""
    from twor_sim.gym import _numba

    run = _numba.kernel()
    sizes = [1000, 100_000] if quick else [1, 100, 1000, 10_000, 100_000, 1_000_000]
    if run is None:
        sizes = [n for n in sizes if n <= 10_000]  # (each arm on floats: ~2 µs an arm-step)
    seconds, rounds = (0.05, 3) if quick else (0.4, 5)
    rng = np.random.default_rng(0)
    per_n = {}
    single_s = []
    for n_arms in sizes:
        state = (rng.uniform(-np.pi, np.pi, n_arms), rng.uniform(-np.pi, np.pi, n_arms),
                 rng.uniform(-1.0, 1.0, n_arms), rng.uniform(-1.0, 1.0, n_arms))
        t1, t2 = np.zeros(n_arms), np.zeros(n_arms)
        if run is None:
            step = make_stepper("rk4", ARM, DT, backend=ARRAY)
        else:
            consts, out = _numba.table([SimConfig(params=ARM)] * n_arms), np.empty((4, n_arms))

            def step(q1, q2, v1, v2, t1, t2, consts=consts, out=out):
                run(1, q1, q2, v1, v2, t1, t2, consts, DT, out)
                return out[0].copy(), out[1].copy(), out[2].copy(), out[3].copy()

        def batch(n, state=state, t1=t1, t2=t2, step=step):
            s = state
            for _ in range(n):
                s = step(*s, t1, t2)

        rounds_by_loop = interleaved({"batch": batch, "single": single_arm_loop()}, seconds, rounds)
        single_s += rounds_by_loop["single"]
        s = summary(rounds_by_loop["batch"])
        steps_per_s = n_arms / s["median"]
        per_n[str(n_arms)] = {
            "us_per_batch_step": s["median"] * 1e6,
            "us_per_arm_step": s["median"] * 1e6 / n_arms,
            "arm_steps_per_s": steps_per_s,
            "spread": s["spread"],
        }
    single = 1.0 / summary(single_s)["median"]
    for v in per_n.values():
        v["ratio_vs_single_arm_loop"] = v["arm_steps_per_s"] / single
    return {
        "method": f"median of {rounds} rounds per N; state arrays of shape (N,), tau = 0; kernel "
                  f"{'numba' if run is not None else 'each arm on floats'}",
        "single_arm_loop_arm_steps_per_s": single,
        "by_n_arms": per_n,
    }
