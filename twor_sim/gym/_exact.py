"""Elementwise cos and sin on arrays that give the floats :mod:`math` gives on each
element: the vector env's task rewards (the end effector, :mod:`twor_sim.model.kinematics`)
must be the single env's, which calls ``math.cos`` and ``math.sin``, bit for bit.

numpy's ufuncs call the C library for float64 cos and sin on most builds, but use their own SIMD code on
some (AVX-512), which can differ in the last bit. Each function here is chosen once, the first time it is
asked for, by probing candidates against :mod:`math` over many arguments of every magnitude the arm meets:
the ufunc itself, then a plain loop over :mod:`math` (always exact, ~10x slower). (The joints' tanh runs
in the compiled kernel or on floats: :mod:`twor_sim.gym._numba`.) test/gym/test_exact.py holds the choice
to :mod:`math` over random states.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

__all__ = ["exact", "choice"]


def _probe() -> np.ndarray:
    rng = np.random.default_rng(20261224)
    parts = [rng.uniform(-s, s, 20_000) for s in (1e-9, 1e-4, 0.1, 1.0, 4.0, 10.0, 30.0, 100.0, 1e4)]
    return np.concatenate(parts + [np.array([0.0, -0.0, 22.0, -22.0, 1.0, -1.0, 2.0 ** -56])])


def _loop(f):
    u = np.frompyfunc(f, 1, 1)

    def g(x):
        return u(x).astype(float)

    g.__name__ = f"math_{f.__name__}"
    return g


_CANDIDATES = {"cos": (math.cos, [np.cos]), "sin": (math.sin, [np.sin])}


@cache
def exact(name: str):
    """The fastest of the candidates for ``name`` ("cos" or "sin") that gives, on
    every probe argument, the float :mod:`math` gives; a loop over :mod:`math` if none does.
    Raises KeyError for another name."""
    reference, candidates = _CANDIDATES[name]
    x = _probe()
    want = np.array([reference(v) for v in x.tolist()])
    for f in candidates:
        got = f(x)
        if np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want)):
            return f
    return _loop(reference)


def choice() -> dict[str, str]:
    """Which implementation each function uses on this machine (for reports and the bench)."""
    return {name: getattr(exact(name), "__name__", repr(exact(name))) for name in _CANDIDATES}
