"""What the encoders report: the true joint state plus seeded Gaussian noise, quantised.

    position_i = q_r(θ_i + σp_i · n_pi),   velocity_i = θ̇_i + σv_i · n_vi,
    q_r(x) = r · rint(x / r) when r > 0 (else x)

The n come from ``numpy.random.default_rng(noise_seed)``, made anew at start-up, at every
reset and at every change of ``noise_seed``: ``standard_normal(4)`` per new sample, nothing
drawn while every σ and r is zero. ROS-free, clock-free.

>>> s = Sensors(SensorConfig(position_noise=(0.0, 0.0), encoder_resolution=(0.01, 0.0)))
>>> s.measure((0.123, 0.5), (1.0, 2.0))
((0.12, 0.5), (1.0, 2.0))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..validation import InvalidValue, real_pair

__all__ = ["SensorConfig", "Sensors", "quantise", "reading"]


@dataclass(frozen=True)
class SensorConfig:
    """The encoders' parameters (names are the simulator's), validated on construction."""

    position_noise: tuple[float, float] = (0.0, 0.0)
    velocity_noise: tuple[float, float] = (0.0, 0.0)
    encoder_resolution: tuple[float, float] = (0.0, 0.0)
    noise_seed: int = 0

    def __post_init__(self) -> None:
        for name in ("position_noise", "velocity_noise", "encoder_resolution"):
            object.__setattr__(self, name, real_pair(name, getattr(self, name), nonnegative=True))
        seed = self.noise_seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InvalidValue("noise_seed", f"must be an integer >= 0 (got {seed!r})")
        object.__setattr__(self, "noise_seed", int(seed))
        values = (*self.position_noise, *self.velocity_noise, *self.encoder_resolution)
        object.__setattr__(self, "_active", any(x != 0.0 for x in values))

    @property
    def active(self) -> bool:
        """Any noise or quantisation: the published state differs from the truth."""
        return self._active


def quantise(x, r, rint=round):
    """q_r(x) = r · rint(x / r) for r > 0 (rint: to the nearest, ties to even), else x. On
    floats, or on arrays with ``rint`` numpy.rint (each element its own r).

    >>> quantise(0.0249, 0.01), quantise(0.025, 0.01) == 0.02, quantise(0.3, 0.0)
    (0.02, True, 0.3)
    """
    if rint is round:
        return r * round(x / r) if r > 0.0 else x
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(r > 0.0, r * rint(x / r), x)


def reading(position, velocity, sp, sv, r, n_p, n_v, rint=round):
    """One joint's published (position, velocity) from the true ones and two standard normal
    draws: (q_r(θ + σp n_p), θ̇ + σv n_v). Floats, or arrays as for :func:`quantise`."""
    return quantise(position + sp * n_p, r, rint), velocity + sv * n_v


class Sensors:
    """The encoders of one arm: :meth:`measure` a new sample, :meth:`reset` the sequence."""

    def __init__(self, config: SensorConfig = SensorConfig()) -> None:
        self._config = config
        self.reset()

    @property
    def config(self) -> SensorConfig:
        return self._config

    @property
    def active(self) -> bool:
        return self._config.active

    def reconfigure(self, config: SensorConfig) -> None:
        """New parameters; the sequence restarts only if ``noise_seed`` changed."""
        old, self._config = self._config, config
        if config.noise_seed != old.noise_seed:
            self.reset()

    def reset(self) -> None:
        """Restart the random sequence from ``noise_seed``."""
        self._rng = np.random.default_rng(self._config.noise_seed)

    def measure(self, positions, velocities) -> tuple[tuple[float, float], tuple[float, float]]:
        """(published positions, published velocities) of a new sample of the true state;
        the truth itself, drawing nothing, when no noise or resolution is set."""
        c = self._config
        if not c.active:
            return (positions[0], positions[1]), (velocities[0], velocities[1])
        n = self._rng.standard_normal(4)
        (sp1, sp2), (sv1, sv2), (r1, r2) = c.position_noise, c.velocity_noise, c.encoder_resolution
        n1, n2, n3, n4 = n.tolist()
        (x1, y1), (x2, y2) = (reading(positions[0], velocities[0], sp1, sv1, r1, n1, n3),
                              reading(positions[1], velocities[1], sp2, sv2, r2, n2, n4))
        return (x1, x2), (y1, y2)


