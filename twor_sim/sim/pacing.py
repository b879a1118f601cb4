"""When to step and when to publish: simulated time against a steady wall clock.

ROS-free and clock-free: callers pass the steady (monotonic) time in nanoseconds, so the
logic is tested without waiting.

* :class:`PublishSchedule` — JointState goes out at every 1/publish_rate of *simulated*
  time: sample k is published after step ceil(k · physics_rate / publish_rate).
* :class:`Pacer` — in real-time mode (real_time_factor > 0) the steps due at wall time
  ``now`` are those that bring simulated time up to ``rtf · (now − anchor)``, counted
  from an anchor (never accumulated), so simulated time tracks wall time over hours with
  no drift. Falling behind by more than ``max_lag`` simulated seconds (a stall, an
  overloaded machine) drops the excess instead of bursting through it, and says so.

The time modes built on these (real time, as fast as possible, lockstep) are
:mod:`twor_sim.sim.time_modes`.
"""

from __future__ import annotations

import math
from fractions import Fraction

from ..stamps import NS_PER_SEC

__all__ = ["PublishSchedule", "Pacer", "MAX_CATCH_UP", "sample_step", "ns_of_steps"]

#: Most simulated time run in one catch-up after a stall (real time); the rest is dropped.
#: (At least two publish periods, when publishing is slower than that.)
MAX_CATCH_UP = 0.25


def sample_step(k, p: int, q: int):
    """The step that ends sample ``k``, ceil(k · p / q), for p / q steps per sample (exact,
    in integers: ints or numpy int arrays alike)."""
    return k * p if q == 1 else -(-k * p // q)


def ns_of_steps(steps, num: int, den: int):
    """round(steps · num / den), halves to even, in integers (ints or numpy int arrays): the
    simulated time in ns of ``steps`` steps of num / den ns each.

    >>> ns_of_steps(3, 1_000_000_000, 3), ns_of_steps(1, 1, 2), ns_of_steps(3, 1, 2)
    (1000000000, 0, 2)
    """
    if den == 1:
        return steps * num
    q, r = divmod(steps * num, den)
    return q + ((2 * r > den) | ((2 * r == den) & (q % 2 == 1)))


class PublishSchedule:
    """Which physics steps end with a published sample."""

    def __init__(self, physics_rate: float, publish_rate: float) -> None:
        if not 0.0 < publish_rate <= physics_rate:
            raise ValueError(f"publish_rate must be in (0, physics_rate] (got {publish_rate})")
        ratio = Fraction(physics_rate) / Fraction(publish_rate)  # steps per sample, exact
        self._p, self._q = ratio.numerator, ratio.denominator

    def next_publish_step(self, step: int) -> int:
        """The first publishing step strictly after ``step``."""
        return sample_step(step * self._q // self._p + 1, self._p, self._q)  # the next sample's end

    def last_publish_step(self, step: int) -> int:
        """The last publishing step at or before ``step`` (0, the initial sample, if none)."""
        return sample_step(step * self._q // self._p, self._p, self._q)  # the last sample's end

    def is_publish_step(self, step: int) -> bool:
        return self.next_publish_step(step - 1) == step

    def first_publish_step_at_or_after(self, step: int) -> int:
        return self.next_publish_step(step - 1)

    @property
    def steps_per_sample(self) -> Fraction:
        """physics_rate / publish_rate, exact (the mean number of steps in a sample)."""
        return Fraction(self._p, self._q)


class Pacer:
    """Maps steady wall time to the physics steps that are due (real-time mode).

    ``grid_steps``: anchor only on the wall-time grid of that many steps (a sample), the
    multiples of its wall period since the steady clock's origin, the first at or after
    the moment asked for. Arms of one period anchored so share their sample boundaries in
    wall time: a thread running many of them wakes once per period for all (a start or
    resume then waits less than one period)."""

    def __init__(self, physics_rate: float, real_time_factor: float, max_lag: float = MAX_CATCH_UP,
                 grid_steps: Fraction | int | None = None) -> None:
        if not (math.isfinite(real_time_factor) and real_time_factor > 0.0):
            raise ValueError(f"real_time_factor must be > 0 for pacing (got {real_time_factor})")
        speed = Fraction(physics_rate) * Fraction(real_time_factor)  # steps per wall second
        self._num, self._den = speed.numerator, speed.denominator * NS_PER_SEC
        self._max_lag_steps = max(1, math.ceil(max_lag * physics_rate))
        self._grid_ns = None if grid_steps is None else Fraction(grid_steps) * self._den / self._num
        self._anchor_ns: int | Fraction | None = None
        self._anchor_step = 0

    def anchor(self, now_ns: int, step: int) -> None:
        """Simulated step ``step`` corresponds to wall time ``now_ns`` (start, resume,
        change of rate), or to the first grid time at or after it."""
        if self._grid_ns is not None:  # the grid point itself (a Fraction: no rounding carried on)
            now_ns = math.ceil(now_ns / self._grid_ns) * self._grid_ns
        self._anchor_ns, self._anchor_step = now_ns, step

    def target_step(self, now_ns: int) -> int:
        """The step simulated time should have reached at wall time ``now_ns``."""
        return self._anchor_step + (now_ns - self._anchor_ns) * self._num // self._den

    def due(self, now_ns: int, step: int) -> tuple[int, int]:
        """(steps to run now, steps dropped because we fell too far behind)."""
        if self._anchor_ns is None:
            self.anchor(now_ns, step)
        n = self.target_step(now_ns) - step
        if n > self._max_lag_steps:
            dropped = n - self._max_lag_steps
            # Re-anchor so that after this catch-up we are exactly on time again.
            self._anchor_step -= dropped
            return self._max_lag_steps, dropped
        return max(n, 0), 0

    def wall_ns_of_steps(self, steps: int) -> int:
        """The wall time (ns, rounded up) that ``steps`` steps take at this pace."""
        return -(-steps * self._den // self._num)

    def wall_ns_of_step(self, step: int) -> int:
        """The wall time at which ``step`` becomes due."""
        if self._grid_ns is None:
            return self._anchor_ns - (-(step - self._anchor_step) * self._den // self._num)
        return math.ceil(self._anchor_ns + Fraction((step - self._anchor_step) * self._den, self._num))
