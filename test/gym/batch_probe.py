"""The batch kernel's probe shared by test_exact.py and test_kernels.py: one batch sample of
many random arms beside each arm's scalar steps (``model.integrators.rk4``: what
the Simulator runs), bit for bit. (twor_sim.gym is imported on use: this module is collected
for doctests where gymnasium may be missing.)"""

import numpy as np


def assert_batch_sample_is_scalar_steps(arguments: dict, n: int, seed: int, every: int, **batch) -> None:
    """``n`` random arms of the env arguments ``arguments`` (θ in ±1.6, ±1.2 rad, θ̇ ~ N(0, 3)
    rad/s, τ in ±100 N·m, drawn from ``default_rng(seed)``) step one sample (10 steps) as
    :class:`~twor_sim.gym._batch.BatchArms` (``batch``: its ``kernel``, ``threads``); every
    ``every``-th arm ends on the floats of its own scalar steps. AssertionError names the arm."""
    from twor_sim.gym._batch import BatchArms
    from twor_sim.gym._config import build
    from twor_sim.model.integrators import make_stepper, run_steps

    config, timing = build(arguments)
    arms = BatchArms([config] * n, timing, **batch)
    rng = np.random.default_rng(seed)
    q1, q2 = rng.uniform(-1.6, 1.6, n), rng.uniform(-1.2, 1.2, n)
    v1, v2 = rng.normal(0.0, 3.0, n), rng.normal(0.0, 3.0, n)
    tau = rng.uniform(-100.0, 100.0, (n, 2))
    arms.q1, arms.q2, arms.v1, arms.v2 = q1, q2, v1, v2
    arms.step_sample(tau)
    arms.close()
    run = run_steps(make_stepper(config.integrator, config.params, config.dt, joints=config.joints))
    for i in range(0, n, every):
        want = run(10, q1[i], q2[i], v1[i], v2[i], tau[i, 0], tau[i, 1])
        assert (arms.q1[i], arms.q2[i], arms.v1[i], arms.v2[i]) == want, i
