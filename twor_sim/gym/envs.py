"""The single envs: one arm, one :class:`~twor_sim.sim.sample_loop.SampleLoop` (the
simulator's own sample loop, the one ``simulator_node`` drives), one env step per sample."""

from __future__ import annotations

from dataclasses import fields, replace

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..model.kinematics import forward_kinematics
from ..sim.sample_loop import SampleLoop
from ._config import EPISODE_ARGUMENTS, SIM_ARGUMENTS, build
from .render import draw_arm
from .tasks import Controller, Disturbance, Episode, Hold, Reach

__all__ = ["TworSimEnv", "ReachEnv", "HoldEnv", "split_arguments", "episode_start", "observation_space",
           "action_space"]


def split_arguments(task_class, kwargs: dict):
    """(the task, the simulator's parameters, the episode arguments given) from an env's
    keyword arguments; TypeError for a name that is neither. ``publish_rate`` is the task's
    (its control rate) unless given."""
    names = {f.name for f in fields(task_class)}
    task = task_class(**{k: v for k, v in kwargs.items() if k in names})
    sim = {"publish_rate": task_class.publish_rate, **{k: v for k, v in kwargs.items() if k not in names}}
    unknown = sorted(set(sim) - set(SIM_ARGUMENTS))
    if unknown:
        raise TypeError(f"unknown argument(s) {', '.join(unknown)}: an env takes the task's "
                        f"({', '.join(sorted(names))}) and the simulator's ({', '.join(SIM_ARGUMENTS)})")
    fixed = {k: sim[k] for k in EPISODE_ARGUMENTS if sim.get(k) is not None}
    return task, sim, fixed


def episode_start(ep: Episode, fixed: dict) -> tuple:
    """(positions, velocities, noise_seed) of an episode: the drawn ones, or those given."""
    return (tuple(fixed.get("initial_positions", ep.positions)),
            tuple(fixed.get("initial_velocities", ep.velocities)),
            fixed.get("noise_seed", ep.noise_seed))


def observation_space(task) -> spaces.Box:
    """The task's observation space (see :meth:`~twor_sim.gym.tasks.Reach.observe`)."""
    return spaces.Box(-np.inf, np.inf, shape=(task.size,), dtype=np.float64)


def action_space() -> spaces.Box:
    """[−1, 1]², float32: the residual torque around gravity compensation as a fraction of
    ``effort_limits`` (:class:`~twor_sim.gym.tasks.Controller`)."""
    return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)


class TworSimEnv(gym.Env):
    """The base of :class:`ReachEnv` and :class:`HoldEnv` (its task: ``task_class``)."""

    task_class = Reach
    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}

    def __init__(self, render_mode: str | None = None, **kwargs) -> None:
        self.task, sim, self._fixed = split_arguments(self.task_class, kwargs)
        self._base, self._timing = build(sim)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']} "
                             f"(got {render_mode!r})")
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": self._timing.publish_rate}
        self._limits = self._base.effort_limits
        self._params = p = self._base.params
        self._lengths = (p.l1, p.l2)
        self.controller = Controller(p, self._limits, self.task)
        self.action_space = action_space()
        self.observation_space = observation_space(self.task)
        self._loop = None
        self._target = self._disturbance = None  # the episode's, from reset()

    @property
    def config(self):
        """The episode's SimConfig (the simulator's configuration to reproduce it in ROS)."""
        return self._loop.config if self._loop is not None else self._base

    @property
    def timing(self):
        return self._timing

    @property
    def target(self) -> tuple[float, float] | None:
        """The episode's target (Reach: x, y in m; Hold: θ1*, θ2* in rad); None before
        :meth:`reset`."""
        return self._target

    @property
    def disturbance(self) -> Disturbance | None:
        """Hold's disturbance torques of the episode (:class:`~twor_sim.gym.tasks.Disturbance`:
        ``disturbance[j]`` is the pair, N·m, that step k adds to the command for
        k // disturbance_period = j); None for Reach and before :meth:`reset`."""
        return self._disturbance

    def _observe(self, s):
        (p1, p2), (v1, v2) = s.measured_positions, s.measured_velocities
        (e1, e2), (t1, t2) = s.effort, self._target
        obs = self.task.observe(p1, p2, v1, v2, e1, e2, t1, t2, self._lengths, self._limits)
        info = {"positions": np.array(s.positions), "velocities": np.array(s.velocities),
                "time": s.time_ns * 1e-9, "measured_positions": np.array(s.measured_positions),
                "measured_velocities": np.array(s.measured_velocities), "effort": np.array(s.effort)}
        if isinstance(self.task, Reach):
            (q1, q2) = s.positions
            info["distance"] = float(self.task.distance(q1, q2, t1, t2, self._lengths))
        return obs, info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        ep = self.task.start(self.np_random, self._lengths)
        positions, velocities, noise_seed = episode_start(ep, self._fixed)
        config = replace(self._base, initial_positions=positions, initial_velocities=velocities,
                         noise_seed=noise_seed)
        self._loop = SampleLoop(config, self._timing, clock=lambda: 0)  # no wall time: clock at 0
        self._target, self._disturbance, self._k = ep.target, ep.disturbance, 0
        self._last = s = self._loop.publish()
        return self._observe(s)

    def command(self, action) -> tuple[float, float, float, float]:
        """(τ1, τ2, a1, a2) the action commands now: the torques (N·m, disturbance excluded)
        and the action clipped to [−1, 1], from the last sample's measured angles."""
        a1, a2 = action.tolist() if isinstance(action, np.ndarray) else action
        (q1, q2), (v1, v2) = self._last.measured_positions, self._last.measured_velocities
        return self.controller.torque(float(a1), float(a2), q1, q2, v1, v2, *self._target)

    def step(self, action):
        if self._loop is None:
            raise RuntimeError("call reset() before step()")
        tau1, tau2, a1, a2 = self.command(action)
        command = (tau1, tau2)
        if self._disturbance is not None:
            d1, d2 = self._disturbance[self._k // self.task.disturbance_period].tolist()
            command = (tau1 + d1, tau2 + d2)
        self._loop.command(command)  # raises CommandRejected
        self._last = s = self._loop.step_sample()
        (q1, q2), (v1, v2), (t1, t2) = s.positions, s.velocities, self._target
        reward, terminated = self.task.reward(q1, q2, v1, v2, a1, a2, t1, t2, self._lengths)
        self._k += 1
        obs, info = self._observe(s)
        return obs, float(reward), bool(terminated), False, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        p = self._base.params
        q = self._last.positions if self._loop is not None else self._base.initial_positions
        t = self._target if self._loop is not None else None
        if t is not None and isinstance(self.task, Hold):
            t = tuple(forward_kinematics(np.array(t), self._lengths)[1].tolist())  # the pose's tip
        return draw_arm(q[0], q[1], p.l1, p.l2, t)


def _task_arguments(task_class) -> str:
    """The task's arguments with their defaults (from the dataclass: written once)."""
    return ", ".join(f"``{f.name}`` ({f.default!r})" for f in fields(task_class))


_SIM = ", ".join(f"``{n}``" for n in SIM_ARGUMENTS if n not in EPISODE_ARGUMENTS)


_ARGUMENTS = """
    ## Arguments

    ``gymnasium.make("twor_sim/{name}-v0", render_mode=None, max_episode_steps=None,
    **arguments)``. Every argument is a keyword; an unknown name raises TypeError, a bad
    value the simulator's own :class:`~twor_sim.validation.InvalidValue` (a ValueError)
    naming it.

    * The task's: {task}.
    * Every simulator parameter, by the ``simulator`` node's name and with its default
      (:class:`~twor_sim.sim.config.SimConfig`, :class:`~twor_sim.sim.time_modes.Timing`):
      {sim}. One env step is one sample, 1/publish_rate s; the env's publish_rate unless
      given is the task's control rate, {rate:g} Hz, not the node's 100 Hz.
    * ``initial_positions``, ``initial_velocities``, ``noise_seed``: None (default) draws
      them at every reset (Starting State); a value fixes them for every episode.
    * ``render_mode``: None or ``"rgb_array"`` (a 256 × 256 picture of the arm).

    The episode's simulator configuration is :attr:`config`: ``simulator_node`` run with it
    in lockstep, fed this env's commands, publishes the samples of this env's observations
    bit for bit (:mod:`twor_sim.gym.ros_bridge`). After :meth:`reset`, :attr:`target` is
    the episode's target and :attr:`disturbance` Hold's disturbance torques (None for Reach).
"""

_ACTION = """
    ## Action Space

    ``Box(-1, 1, (2,), float32)``: a residual torque around damped gravity compensation,
    τ = clamp(G(θ̂) − base_damping θ̂̇ + action_scale a ⊙ effort_limits, ±effort_limits) (N·m),
    G the arm's gravity torque at the measured state θ̂, θ̂̇ of the sample the action answers
    (what a controller in ROS sees), a clipped to [−1, 1]; clamped as ``simulator_node`` clamps
    a command, held over the sample (zero-order hold; with ``command_delay`` d it acts d samples
    later). a = 0 holds the arm still. A NaN raises :class:`~twor_sim.sim.command_input.CommandRejected`.
"""
_HOLD_BASE = """    Hold's a rides on the hand joint PD toward θ* (``base_pd`` (kp, kd); None: none):
    a' = clip(a + clip(p)), p = (kp (θ* − θ̂) − (kd − base_damping) θ̂̇) / (action_scale effort_limits),
    is a above and in the cost, so a = 0 is the hand PD + G (:mod:`twor_sim.gym.baselines`).
"""

_INFO = """
    ``info`` (reset and step): ``measured_positions``, ``measured_velocities``, ``effort``
    (what ``joint_states`` carries: the measured state, noise and ``encoder_resolution``
    included, and the torque applied over the sample, N·m), ``positions``, ``velocities``
    (the true state), ``time`` (the sample's simulated time, s), each pair an array (2,).
"""

_LINKS = """    | 0–3   | cos θ1, sin θ1, cos(θ1 + θ2), sin(θ1 + θ2): the links' directions |
    | 4, 5  | θ̇1, θ̇2 × ``VELOCITY_SCALE`` (0.1 s/rad)                          |
    | 6, 7  | the applied torque / ``effort_limits``                               |
"""


class ReachEnv(TworSimEnv):
    __doc__ = """Reach: bring the end effector of the 2R arm to a target point against gravity.

    ## Description

    The arm of Modern Robotics ch. 8 (point masses at the links' ends, gravity along −y),
    simulated by twor_sim's own sample loop, the one ``simulator_node`` runs: exact
    closed-form dynamics, RK4 at ``physics_rate``, the imperfections when configured. The
    target is a point (x, y) in m in the base frame.
""" + _ACTION + """
    ## Observation Space

    ``Box(-inf, inf, (12,), float64)``, from the measured sample (θ the measured angles):

""" + _LINKS + """    | 8, 9  | tip − target (m)                                                     |
    | 10, 11| the target (m)                                                       |
""" + _INFO + """    and ``distance``: the true tip's distance from the target (m).

    ## Rewards

    ``−‖p(θ) − target‖ − ctrl_cost_weight ‖s a‖²`` per step, p the tip of the true angles
    (m), a the clipped action, s = ``action_scale``.

    ## Starting State

    Drawn from the env's ``np_random`` in this order: θ = (−π/2, 0) + U(±start_spread)
    rad (hanging down), θ̇ = U(±start_spread) rad/s; the target's distance from the base
    uniform over the middle 80 % of the reachable annulus [|l1 − l2|, l1 + l2], its
    direction uniform; the noise seed (an integer < 2⁶³).

    ## Episode End

    Never terminated; truncated after ``max_episode_steps`` (registered: 60, 3 s at the
    default 20 Hz: time to swing the arm up to a target above it and settle there).
""" + _ARGUMENTS.format(name="Reach", task=_task_arguments(Reach), sim=_SIM, rate=Reach.publish_rate)
    task_class = Reach


class HoldEnv(TworSimEnv):
    __doc__ = """Hold: keep the 2R arm at a joint pose while random torques push it.

    ## Description

    The arm as in ``twor_sim/Reach-v0``; the target is a pose (θ1*, θ2*) in rad. Every
    ``disturbance_period`` samples a new disturbance torque, N(0, ``disturbance_torque``)
    N·m on each joint, is added to the command before the simulator clamps the sum (the
    simulator sees one command: τ + disturbance).
""" + _ACTION + _HOLD_BASE + """
    ## Observation Space

    ``Box(-inf, inf, (10,), float64)``, from the measured sample:

""" + _LINKS + """    | 8, 9  | θ̂ − θ* (rad), the measured angles less the pose                     |
""" + _INFO + """
    ## Rewards

    ``1 − ‖θ − θ*‖ / fall_angle − ctrl_cost_weight ‖s a'‖²`` per step, θ the true angles
    (rad), a' the action the command carries (above), s = ``action_scale``.

    ## Starting State

    Drawn from ``np_random`` in this order: θ1* ~ U(−π, π), θ2* ~ U(−π/2, π/2);
    θ = θ* + U(±start_spread) rad at rest; the noise seed; the disturbances' seed.

    ## Episode End

    Terminated when |θ1 − θ1*| or |θ2 − θ2*| exceeds ``fall_angle`` (rad); truncated after
    ``max_episode_steps`` (registered: 100, 5 s at the default 20 Hz).
""" + _ARGUMENTS.format(name="Hold", task=_task_arguments(Hold), sim=_SIM, rate=Hold.publish_rate)
    task_class = Hold
