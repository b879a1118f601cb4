"""The tasks, written once for the single env, the vector env and the ROS bridge: what an
episode draws at its start (from the env's ``np_random``, in a fixed order), the observation,
the torque an action commands, and a sample's reward and end, on floats and on arrays of
shape (N,) alike, so all compute the same floats. Geometry and gravity come from
:mod:`twor_sim.model`: no trigonometry of joint angles here.

The action is a residual around gravity compensation with joint damping (:class:`Controller`):
a = 0 holds the arm, damped, so a learner's first random policy explores around a still arm
instead of watching it fall, and learns the task rather than the arm's weight or its braking.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.dynamics import SCALAR, ArmParams, Backend, make_gravity
from ..model.kinematics import link_directions, tip
from ..sim.command_input import clamped
from ..validation import InvalidValue, real_number, real_pair

__all__ = ["Episode", "Reach", "Hold", "TASKS", "Disturbance", "VELOCITY_SCALE", "Controller"]

#: Observed velocities are θ̇ · VELOCITY_SCALE (s/rad): order 1 for a network's input.
VELOCITY_SCALE = 0.1


@dataclass(frozen=True)
class Episode:
    """An episode's start: state (rad, rad/s), the target (Reach: x, y in m; Hold: θ1, θ2 in
    rad), the noise seed, and Hold's disturbance torques."""

    positions: tuple[float, float]
    velocities: tuple[float, float]
    target: tuple[float, float]
    noise_seed: int
    disturbance: Disturbance | None = None


class Disturbance:
    """Hold's disturbance torques of one episode, N(0, ``torque``) N·m on each joint: row j
    (a pair, N·m) acts over period j (samples j·period … (j + 1)·period − 1), drawn on demand
    from ``numpy.random.default_rng(seed)`` in blocks, so any episode length has its rows and
    row j is the same whoever asks first. ``d[j]`` is row j; :meth:`rows` the first m."""

    BLOCK = 16

    def __init__(self, seed: int, torque: float) -> None:
        self.seed, self.torque = seed, torque
        self._rng = np.random.default_rng(seed)
        self._rows = np.zeros((0, 2))

    def rows(self, m: int) -> np.ndarray:
        while len(self._rows) < m:
            block = self.torque * self._rng.standard_normal((self.BLOCK, 2))
            self._rows = np.concatenate([self._rows, block])
        out = self._rows[:m]
        out.flags.writeable = False
        return out

    def __getitem__(self, j: int) -> np.ndarray:
        return self.rows(j + 1)[j]


def _seed(rng) -> int:
    return int(rng.integers(0, 2**63))


def _check(task) -> None:
    """Every task argument valid, or InvalidValue naming it."""
    v = getattr(task, "disturbance_period", 1)
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise InvalidValue("disturbance_period", f"must be a whole number >= 1 (got {v!r})")
    positive = ("action_scale", "fall_angle")  # > 0; the others >= 0
    for name in ("ctrl_cost_weight", "base_damping", "start_spread", "disturbance_torque", *positive):
        if hasattr(task, name):
            value = real_number(name, getattr(task, name), minimum=0.0, strict=name in positive)
            object.__setattr__(task, name, value)
    if getattr(task, "base_pd", None) is not None:  # None, or the gains (kp, kd), each >= 0
        object.__setattr__(task, "base_pd", real_pair("base_pd", task.base_pd, nonnegative=True))


def _stack(columns):
    """The observation: columns (floats, or arrays (N,)) side by side, float64."""
    return np.stack(np.broadcast_arrays(*columns), axis=-1).astype(np.float64, copy=False)


def _links(q1, q2, lengths):
    """The links' directions (cos θ1, sin θ1, cos(θ1 + θ2), sin(θ1 + θ2)) and the tip (x, y)
    in m, by :mod:`twor_sim.model.kinematics` with numpy's cos and sin on floats and on arrays
    (N,) alike (lengths floats or arrays: each arm its own), so both envs get the same floats."""
    directions = link_directions(q1, q2, np)
    return directions, tip(directions, *lengths)


def _common(q1, q2, v1, v2, e1, e2, lengths, limits):
    """The features every task observes: the links' directions, the scaled velocities, the
    applied torques as fractions of ``effort_limits``; and the tip (m)."""
    lim1, lim2 = limits
    directions, tip = _links(q1, q2, lengths)
    cols = [*directions, v1 * VELOCITY_SCALE, v2 * VELOCITY_SCALE, e1 / lim1, e2 / lim2]
    return cols, tip


class Controller:
    """An action to a command, for one arm (floats) or N arms (arrays; ``backend`` with math's floats):
    τ = clamp(G(θ̂) − damping θ̂̇ + a' ⊙ span, ±effort_limits), a' = clip(a, −1, 1), or with Hold's
    base_pd (kp, kd) clip(a + clip(p)), p = (kp (θ* − θ̂) − (kd − damping) θ̂̇) / span (docs/gym.md)."""

    def __init__(self, params: ArmParams, limits, task, backend: Backend = SCALAR) -> None:
        self._gravity = make_gravity(params, backend)
        self.limits = tuple(float(x) for x in limits)
        self.damping, self.span = task.base_damping, tuple(task.action_scale * x for x in self.limits)
        self.pd = getattr(task, "base_pd", None)

    def torque(self, a1, a2, q1, q2, v1, v2, t1=0.0, t2=0.0):
        """(τ1, τ2, a1', a2'): the clamped torques and the action a' they carry (the cost's)."""
        (l1, l2), (s1, s2) = self.limits, self.span
        ops = (min, max) if isinstance(a1, float) else (np.minimum, np.maximum)
        (g1, g2), d, c = self._gravity(q1, q2), self.damping, lambda x: clamped(x, 1.0, *ops)
        a1, a2 = c(a1), c(a2)
        if self.pd is not None:
            p1, p2 = self.pd_action(*self.pd, t1 - q1, t2 - q2, v1, v2)
            a1, a2 = c(a1 + p1), c(a2 + p2)
        return clamped(g1 - d * v1 + a1 * s1, l1, *ops), clamped(g2 - d * v2 + a2 * s2, l2, *ops), a1, a2

    def pd_action(self, kp, kd, e1, e2, v1, v2):
        """A joint PD's action on this base, clip((kp e − (kd − damping) θ̂̇) / span), e = θ* − θ̂."""
        ops = (min, max) if isinstance(e1, float) else (np.minimum, np.maximum)
        c = lambda e, v, s: clamped((kp * e - (kd - self.damping) * v) / s, 1.0, *ops)  # noqa: E731
        return c(e1, v1, self.span[0]), c(e2, v2, self.span[1])


@dataclass(frozen=True)
class _Task:
    """What both tasks have: the action's cost weight, the base's damping and span, the rate, the checks."""

    ctrl_cost_weight: float = 0.1
    #: N·m·s/rad, the damping of the action's base (:class:`Controller`; 0: gravity compensation
    #: alone): the best of 3, 4, 5 for SB3, stable at 20 Hz (docs/gym.md, "Task design").
    base_damping: float = 4.0
    #: The torque a = ±1 adds to the base, a fraction of ``effort_limits`` (> 0; docs/gym.md, "Task design").
    action_scale: float = 0.5

    #: The env's publish_rate unless given (Hz): one env step is 1/publish_rate s. 20 Hz: a
    #: reach takes about a second, and at the node's 100 Hz a critic with γ = 0.99 (a 1 s
    #: horizon) could hardly tell one step's actions apart.
    publish_rate = 20.0

    def __post_init__(self) -> None:
        _check(self)

    def _cost(self, a1, a2):  # the action's: on the torque it adds, over effort_limits (s·a)
        return self.ctrl_cost_weight * (self.action_scale * self.action_scale) * (a1 * a1 + a2 * a2)


@dataclass(frozen=True)
class Reach(_Task):
    """Bring the end effector to a target point against gravity."""

    start_spread: float = 0.1

    #: The registered episode length (``max_episode_steps``): 3 s at 20 Hz, time to swing
    #: the arm up to a target above it and settle there.
    max_episode_steps = 60
    #: The observation's size.
    size = 12

    def start(self, rng, lengths: tuple[float, float]) -> Episode:
        """Hanging down, (−π/2, 0) + U(±spread) rad, velocities U(±spread) rad/s; the
        target uniform in angle, its distance from the base uniform over the middle 80 %
        of the reachable annulus [|l1 − l2|, l1 + l2]; then the noise seed. (The uniforms
        come from one ``rng.random(6)``: one call per episode, which N arms' resets feel.)"""
        s = self.start_spread
        u1, u2, u3, u4, u5, u6 = rng.random(6).tolist()
        positions = (-math.pi / 2 + s * (2.0 * u1 - 1.0), s * (2.0 * u2 - 1.0))
        velocities = (s * (2.0 * u3 - 1.0), s * (2.0 * u4 - 1.0))
        l1, l2 = lengths
        inner, outer = abs(l1 - l2), l1 + l2
        r = inner + (outer - inner) * (0.1 + 0.8 * u5)
        angle = math.pi * (2.0 * u6 - 1.0)
        target = (r * math.cos(angle), r * math.sin(angle))
        return Episode(positions, velocities, target, _seed(rng))

    def observe(self, q1, q2, v1, v2, e1, e2, t1, t2, lengths, limits) -> np.ndarray:
        """The observation (12,) or (N, 12) from a sample's measured angles, velocities,
        applied torques and the target: the links' directions, θ̇ · VELOCITY_SCALE,
        τ / effort_limits, tip − target (m), target (m)."""
        cols, tip = _common(q1, q2, v1, v2, e1, e2, lengths, limits)
        return _stack(cols + [tip[0] - t1, tip[1] - t2, t1, t2])

    def distance(self, q1, q2, t1, t2, lengths):
        """‖p(θ) − target‖ (m), p the tip."""
        _, (x, y) = _links(q1, q2, lengths)
        dx, dy = x - t1, y - t2
        return np.sqrt(dx * dx + dy * dy)

    def reward(self, q1, q2, v1, v2, a1, a2, t1, t2, lengths):
        """(−‖p(θ) − target‖ − ctrl_cost_weight ‖s a‖², never terminated), θ the true angles, a
        the clipped action, s = ``action_scale`` (the cost of the torque added, over effort_limits)."""
        d = self.distance(q1, q2, t1, t2, lengths)
        r = -d - self._cost(a1, a2)
        return r, np.zeros(np.shape(r), dtype=bool)


@dataclass(frozen=True)
class Hold(_Task):
    """Hold a joint pose while random torques push the arm."""

    start_spread: float = 0.05
    #: The hand joint PD (kp, kd) the action rides on (baselines.GAINS; docs/gym.md, "Task design").
    base_pd: tuple = (220.0, 7.0)
    disturbance_torque: float = 5.0
    disturbance_period: int = 10
    fall_angle: float = 1.0

    #: 5 s at 20 Hz (a disturbance every 0.5 s: ``disturbance_period`` samples).
    max_episode_steps = 100
    size = 10

    def start(self, rng, lengths: tuple[float, float]) -> Episode:
        """The target pose θ* ~ U(−π, π) × U(−π/2, π/2); the start θ* + U(±spread) rad at
        rest; then the noise seed; then the disturbances' seed. (The uniforms: one
        ``rng.random(4)``.)"""
        u1, u2, u3, u4 = rng.random(4).tolist()
        target = (math.pi * (2.0 * u1 - 1.0), 0.5 * math.pi * (2.0 * u2 - 1.0))
        s = self.start_spread
        positions = (target[0] + s * (2.0 * u3 - 1.0), target[1] + s * (2.0 * u4 - 1.0))
        seed = _seed(rng)
        return Episode(positions, (0.0, 0.0), target, seed, Disturbance(_seed(rng), self.disturbance_torque))

    def observe(self, q1, q2, v1, v2, e1, e2, t1, t2, lengths, limits) -> np.ndarray:
        """The observation (10,) or (N, 10): the links' directions, θ̇ · VELOCITY_SCALE,
        τ / effort_limits, θ̂ − θ* (rad, measured angles)."""
        cols, _ = _common(q1, q2, v1, v2, e1, e2, lengths, limits)
        return _stack(cols + [q1 - t1, q2 - t2])

    def reward(self, q1, q2, v1, v2, a1, a2, t1, t2, lengths):
        """(1 − ‖e‖ / fall_angle − ctrl_cost_weight s² (a1² + a2²), terminated when |e1| or |e2|
        > fall_angle), e = θ − θ* (rad, true angles), a the command's a' (:class:`Controller`), s as
        Reach's. (Linear in ‖e‖, as Reach's in the distance: a steady gradient down to e = 0, so
        holding tighter always pays.)"""
        e1, e2 = q1 - t1, q2 - t2
        f = self.fall_angle
        r = 1.0 - np.sqrt(e1 * e1 + e2 * e2) / f - self._cost(a1, a2)
        return r, (abs(e1) > f) | (abs(e2) > f)


TASKS = {"reach": Reach, "hold": Hold}
