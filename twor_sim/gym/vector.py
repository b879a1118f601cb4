"""The native vector envs: N arms in numpy arrays, every arm's sample in one call of the
batch kernel (:mod:`twor_sim.gym._batch`), Gymnasium 1.x autoreset (next step).

Arm i of a vector env reset with ``seed=s`` is, bit for bit and step after step under the
same actions, the single env of the same arguments reset with ``seed=s + i``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..model.dynamics import Backend
from ..sim.command_input import CommandRejected
from ..validation import InvalidValue, torque_pair
from ._batch import BatchArms, pairs
from ._config import build
from ._exact import exact
from .envs import action_space, episode_start, observation_space, split_arguments
from .tasks import Controller, Hold, Reach

__all__ = ["TworSimVectorEnv", "ReachVectorEnv", "HoldVectorEnv"]


class TworSimVectorEnv(VectorEnv):
    """``num_envs`` arms of the task ``task_class`` (docs/gym.md, "The vector environment");
    ``kwargs`` as the single env's, shared by every arm; ``arm_arguments``: None, or
    ``num_envs`` dicts of simulator parameters, arm i's on top of ``kwargs``. physics_rate,
    publish_rate, command_timeout and wait_for_command are shared, the integrator is rk4;
    otherwise ValueError. ``render_mode`` must be None. ``threads``: integrate slices of the
    arms in that many threads; ``kernel``: "numba", "numpy" or "auto" (numba when installed
    and exact here), the same floats; :attr:`kernel` says which runs.

    Autoreset: ``AutoresetMode.NEXT_STEP`` (the step after an arm's episode ended resets it:
    action ignored, reward 0, terminated and truncated False). ``reset(options={"reset_mask":
    mask})`` resets only the arms of a boolean mask (N,). ``max_episode_steps``: truncation
    (default: the task's). ``info``: the single env's keys as arrays, with their ``_`` masks.
    """

    task_class = Reach
    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, arm_arguments=None,
                 threads: int = 1, kernel: str = "auto", max_episode_steps: int | None = None,
                 **kwargs) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a whole number >= 1 (got {num_envs!r})")
        if render_mode is not None:
            raise ValueError(f"the vector env does not render (render_mode must be None, "
                             f"got {render_mode!r})")
        self.num_envs = n = num_envs
        self.task, sim, fixed = split_arguments(self.task_class, kwargs)
        steps = self.task.max_episode_steps if max_episode_steps is None else max_episode_steps
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
            raise InvalidValue("max_episode_steps", f"must be a whole number >= 1 (got {steps!r})")
        self.max_episode_steps = int(steps)
        if arm_arguments is None:
            base, self._timing = build(sim)
            configs, self._fixed = [base] * n, [fixed] * n
        else:
            arm_arguments = list(arm_arguments)
            if len(arm_arguments) != n:
                raise ValueError(f"arm_arguments must have num_envs ({n}) entries (got {len(arm_arguments)})")
            configs, self._fixed = [], []
            for extra in arm_arguments:
                _, s, f = split_arguments(self.task_class, {**kwargs, **extra})
                c, self._timing = build(s)
                configs.append(c)
                self._fixed.append(f)
            if len({c.effort_limits for c in configs}) > 1:
                raise ValueError("effort_limits must be the same for every arm (the action space)")
        self._configs = configs
        self._has_limits = [c.joints.has_limits for c in configs]  # (then the start is checked)
        self.render_mode = None
        self.metadata = {**self.metadata}
        self.single_observation_space = observation_space(self.task)
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self._arms = BatchArms(configs, self._timing, threads, kernel)
        self._limits = configs[0].effort_limits
        self._lengths = [(c.params.l1, c.params.l2) for c in configs]
        # the controller's gravity on arrays with math's floats elementwise: the single env's floats
        backend = Backend(exact("cos"), exact("sin"), lambda x: float(np.max(np.abs(x))))
        self._controllers = _Controllers(configs, self.task, backend)
        self._mpos = np.zeros((n, 2))  # the last sample's measured angles (the controller's input)
        self._mvel = np.zeros((n, 2))
        self._rngs: list = [None] * n
        self._target = np.zeros((n, 2))
        self._k = np.zeros(n, dtype=np.int64)
        self._autoreset = np.zeros(n, dtype=bool)
        self._hold = isinstance(self.task, Hold)
        if self._hold:
            self._disturbances: list = [None] * n
            self._current = np.zeros((n, 2))  # each arm's disturbance of its current period
        self._started = False

    @property
    def kernel(self) -> str:
        """The RK4 kernel that runs: "numba" or "numpy"."""
        return self._arms.kernel

    def close_extras(self, **kwargs) -> None:
        arms = getattr(self, "_arms", None)  # (None when __init__ raised before)
        if arms is not None:
            arms.close()

    @property
    def configs(self):
        """Each arm's SimConfig (without the episode's start state and noise seed)."""
        return list(self._configs)

    def _reset_arms(self, index: np.ndarray):
        """Draw the episodes of arms ``index`` from their generators, put the arms there;
        their rows of observation and info."""
        positions, velocities, seeds = [], [], []
        check = self._has_limits
        for i in index.tolist():
            ep = self.task.start(self._rngs[i], self._lengths[i])
            p, v, s = episode_start(ep, self._fixed[i])
            if check[i]:
                # the single env's checks of the start state (in the stops), its sentences
                replace(self._configs[i], initial_positions=p, initial_velocities=v)
            positions.append(p)
            velocities.append(v)
            seeds.append(s)
            self._target[i] = ep.target
            if self._hold:
                self._disturbances[i] = ep.disturbance
                self._current[i] = ep.disturbance[0]
        a = self._arms
        a.reset_arms(index, positions, velocities, seeds)
        self._k[index] = 0
        return a.measure(index)

    def _observation(self, pos, vel, rows=slice(None)):
        """The task's observation of arms ``rows`` from their measured angles and velocities;
        keeps the angles for the next action's gravity compensation."""
        self._mpos[rows] = pos
        self._mvel[rows] = vel
        e, t = self._arms.effort[rows], self._target[rows]
        lengths = self._arms.lengths
        if not isinstance(rows, slice):
            lengths = tuple(np.broadcast_to(x, (self.num_envs,))[rows] for x in lengths)
        return self.task.observe(pos[:, 0], pos[:, 1], vel[:, 0], vel[:, 1], e[:, 0], e[:, 1],
                                 t[:, 0], t[:, 1], lengths, self._limits)

    def _info(self):
        a = self._arms
        n = self.num_envs
        ok = np.ones(n, dtype=bool)
        info = {"positions": pairs(a.q1, a.q2), "_positions": ok,
                "velocities": pairs(a.v1, a.v2), "_velocities": ok,
                "time": a.time_ns() * 1e-9, "_time": ok,
                "measured_positions": self._mpos.copy(), "_measured_positions": ok,
                "measured_velocities": self._mvel.copy(), "_measured_velocities": ok,
                "effort": np.array(a.effort), "_effort": ok}
        if not self._hold:
            t = self._target
            info["distance"] = self.task.distance(a.q1, a.q2, t[:, 0], t[:, 1], a.lengths)
            info["_distance"] = ok
        return info

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        """Reset every arm (or those of ``options["reset_mask"]``): ``seed`` an int s gives
        arm i the seed s + i, a list one seed per arm, None continues each arm's generator
        (a fresh one the first time)."""
        super().reset(seed=seed if isinstance(seed, (int, np.integer)) else None)
        n = self.num_envs
        mask = np.ones(n, dtype=bool) if not options or options.get("reset_mask") is None else \
            np.asarray(options["reset_mask"], dtype=bool)
        if mask.shape != (n,):
            raise ValueError(f"reset_mask must have shape ({n},) (got {mask.shape})")
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed must be an int, None or num_envs ({n}) seeds (got {len(seeds)})")
        for i in np.flatnonzero(mask).tolist():
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
        index = np.flatnonzero(mask)
        pos, vel = self._reset_arms(index)
        # (a copy: not the array last returned)
        obs = self._obs.copy() if self._started else np.zeros((n, self.task.size))
        self._started = True
        obs[index] = self._observation(pos, vel, index)
        self._obs = obs
        self._autoreset[index] = False
        return obs, self._info()

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 2)
        q, v = self._mpos, self._mvel  # (the measured state of the sample the actions answer)
        tau1, tau2, a1, a2 = self._controllers.torque(actions[:, 0], actions[:, 1], q[:, 0], q[:, 1],
                                                      v[:, 0], v[:, 1], *self._target.T)
        tau = pairs(tau1, tau2)
        resetting = self._autoreset
        bad = ~np.isfinite(tau).all(axis=1) & ~resetting
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            try:
                torque_pair(tau[i].tolist(), what="command", error=CommandRejected)
            except CommandRejected as e:
                raise CommandRejected(f"arm {i}: {e}") from None
        command = tau
        k = self._k
        if self._hold:
            p = self.task.disturbance_period
            for i in np.flatnonzero((k % p == 0) & (k > 0) & ~resetting).tolist():  # a new period
                self._current[i] = self._disturbances[i][int(k[i]) // p]
            command = tau + self._current
        if resetting.any():
            command = np.where(resetting[:, None], 0.0, command)
        a = self._arms
        a.step_sample(command)
        pos, vel = a.measure()
        l1, l2 = a.lengths
        reward, terminated = self.task.reward(a.q1, a.q2, a.v1, a.v2, a1, a2,
                                              self._target[:, 0], self._target[:, 1], (l1, l2))
        self._k = k = k + 1
        truncated = k >= self.max_episode_steps
        obs = self._observation(pos, vel)
        if resetting.any():
            index = np.flatnonzero(resetting)
            rp, rv = self._reset_arms(index)
            obs[index] = self._observation(rp, rv, index)
            reward = np.where(resetting, 0.0, reward)
            terminated, truncated = terminated & ~resetting, truncated & ~resetting
        self._autoreset = terminated | truncated
        self._obs = obs
        return obs, reward, terminated, truncated, self._info()


class _Controllers:
    """The arms' :class:`~twor_sim.gym.tasks.Controller`: one when the arms share their
    parameters, else each arm's own gravity on its rows (the same floats as its single env)."""

    def __init__(self, configs, task, backend) -> None:
        params, limits = [c.params for c in configs], configs[0].effort_limits
        self._shared = len(set(params)) == 1
        self._each = [Controller(p, limits, task, backend) for p in params[:1 if self._shared else None]]

    def torque(self, *columns):  # a1, a2, q1, q2, v1, v2, t1, t2: arrays (N,)
        if self._shared:
            return self._each[0].torque(*columns)
        rows = [c.torque(*(x[i:i + 1] for x in columns)) for i, c in enumerate(self._each)]
        return tuple(np.concatenate(col) for col in zip(*rows))


class ReachVectorEnv(TworSimVectorEnv):
    """``twor_sim/Reach-v0`` × ``num_envs`` (:class:`~twor_sim.gym.envs.ReachEnv`)."""

    task_class = Reach


class HoldVectorEnv(TworSimVectorEnv):
    """``twor_sim/Hold-v0`` × ``num_envs`` (:class:`~twor_sim.gym.envs.HoldEnv`)."""

    task_class = Hold
