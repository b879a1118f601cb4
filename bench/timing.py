"""Timing helpers: interleaved repeats, medians, ratios (the machines are noisy).

Every competitor in a comparison is timed once per *round*, in the same order each round,
and the figure is the median over rounds. Interleaving means a burst of load from a
neighbour slows every competitor of that round alike, so ratios hold up better than the
raw figures. The garbage collector is off while a loop is timed (as :mod:`timeit` does).
"""

from __future__ import annotations

import gc
import statistics
import time
from collections.abc import Callable

__all__ = ["calibrate", "interleaved", "summary"]


def _timed(fn: Callable[[int], None], n: int) -> float:
    """Seconds per iteration of ``fn(n)`` (which runs n iterations)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        t0 = time.perf_counter()
        fn(n)
        return (time.perf_counter() - t0) / n
    finally:
        if enabled:
            gc.enable()


def calibrate(fn: Callable[[int], None], seconds: float, minimum: int = 3) -> int:
    """Iterations of ``fn`` that take about ``seconds`` (after one warm-up call)."""
    fn(minimum)
    n = minimum
    while True:
        per = _timed(fn, n)
        if per * n >= seconds / 4 or n >= 10**8:
            return max(minimum, int(seconds / max(per, 1e-12)))
        n *= 4


def interleaved(loops: dict[str, Callable[[int], None]], seconds: float, rounds: int) -> dict[str, list]:
    """Seconds per iteration of each loop, ``rounds`` samples each, taken round-robin.

    ``loops[name](n)`` runs n iterations. Each sample lasts about ``seconds``.
    """
    counts = {name: calibrate(fn, seconds) for name, fn in loops.items()}
    samples: dict[str, list] = {name: [] for name in loops}
    for _ in range(rounds):
        for name, fn in loops.items():
            samples[name].append(_timed(fn, counts[name]))
    return samples


def summary(samples: list, scale: float = 1.0) -> dict:
    """Median, min, max and relative spread of ``samples`` (times ``scale``)."""
    xs = [x * scale for x in samples]
    med = statistics.median(xs)
    return {
        "median": med,
        "min": min(xs),
        "max": max(xs),
        "spread": (max(xs) - min(xs)) / med if med else 0.0,
        "n": len(xs),
    }
