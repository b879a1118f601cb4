"""The tasks, written once for the single env and the vector env: what an episode draws at
its start (from the env's ``np_random``, in a fixed order) and the reward and end of a
sample, the same code on floats (the single env: :mod:`math`) and on arrays of shape (N,)
(the vector env: :func:`twor_sim.gym._exact.exact`'s cos and sin, numpy's sqrt), so both
envs compute the same floats."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.kinematics import end_effector
from ..validation import InvalidValue, real_number

__all__ = ["Episode", "Reach", "Hold", "TASKS"]


@dataclass(frozen=True)
class Episode:
    """An episode's start: state (rad, rad/s), the target (Reach: x, y in m; Hold: θ1, θ2 in
    rad), the noise seed, and the disturbance torques (Hold: one pair per period, N·m)."""

    positions: tuple[float, float]
    velocities: tuple[float, float]
    target: tuple[float, float]
    noise_seed: int
    disturbance: np.ndarray | None = None


def _noise_seed(rng) -> int:
    return int(rng.integers(0, 2**63))


def _check(task) -> None:
    """Every task argument valid, or InvalidValue naming it."""
    for name in ("episode_steps", "disturbance_period"):
        v = getattr(task, name, 1)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise InvalidValue(name, f"must be a whole number >= 1 (got {v!r})")
    for name in ("ctrl_cost_weight", "start_spread", "disturbance_torque"):
        if hasattr(task, name):
            object.__setattr__(task, name, real_number(name, getattr(task, name), minimum=0.0))
    if hasattr(task, "fall_angle"):
        object.__setattr__(task, "fall_angle", real_number("fall_angle", task.fall_angle, minimum=0.0,
                                                           strict=True))


@dataclass(frozen=True)
class Reach:
    """Bring the end effector to a target point against gravity."""

    episode_steps: int = 200
    ctrl_cost_weight: float = 1e-4
    start_spread: float = 0.1

    def __post_init__(self) -> None:
        _check(self)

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
        return Episode(positions, velocities, target, _noise_seed(rng))

    def reward(self, q1, q2, v1, v2, tau1, tau2, t1, t2, l1, l2, ops=math):
        """(−distance(end effector, target) − ctrl_cost_weight (τ1² + τ2²), never terminated);
        ``ops``: cos, sin, sqrt (:mod:`math` on floats)."""
        x, y = end_effector(q1, q2, l1, l2, ops)
        dx, dy = x - t1, y - t2
        r = -ops.sqrt(dx * dx + dy * dy) - self.ctrl_cost_weight * (tau1 * tau1 + tau2 * tau2)
        return r, (False if isinstance(r, float) else np.zeros(np.shape(r), dtype=bool))


@dataclass(frozen=True)
class Hold:
    """Hold a joint pose while random torques push the arm."""

    episode_steps: int = 500
    ctrl_cost_weight: float = 1e-4
    start_spread: float = 0.05
    disturbance_torque: float = 5.0
    disturbance_period: int = 50
    fall_angle: float = 1.0

    def __post_init__(self) -> None:
        _check(self)

    def start(self, rng, lengths: tuple[float, float]) -> Episode:
        """The target pose θ* ~ U(−π, π) × U(−π/2, π/2); the start θ* + U(±spread) rad at
        rest; then the noise seed; then the disturbances, N(0, disturbance_torque) on each
        joint, one pair per disturbance_period samples. (The uniforms: one ``rng.random(4)``.)"""
        u1, u2, u3, u4 = rng.random(4).tolist()
        target = (math.pi * (2.0 * u1 - 1.0), 0.5 * math.pi * (2.0 * u2 - 1.0))
        s = self.start_spread
        positions = (target[0] + s * (2.0 * u3 - 1.0), target[1] + s * (2.0 * u4 - 1.0))
        seed = _noise_seed(rng)
        periods = -(-self.episode_steps // self.disturbance_period)
        d = self.disturbance_torque * rng.standard_normal((periods, 2))
        return Episode(positions, (0.0, 0.0), target, seed, d)

    def reward(self, q1, q2, v1, v2, tau1, tau2, t1, t2, l1, l2, ops=math):
        """(1 − (e1² + e2²) / (2 fall_angle²) − ctrl_cost_weight (τ1² + τ2²), terminated when
        |e1| or |e2| > fall_angle), e = θ − θ* (rad, true positions)."""
        e1, e2 = q1 - t1, q2 - t2
        f = self.fall_angle
        r = 1.0 - (e1 * e1 + e2 * e2) / (2.0 * f * f) - self.ctrl_cost_weight * (tau1 * tau1 + tau2 * tau2)
        return r, (abs(e1) > f) | (abs(e2) > f)


TASKS = {"reach": Reach, "hold": Hold}
