"""Forward kinematics of the 2R planar arm, and a time-windowed trace buffer (no ROS).

The geometry the pictures and the browser view draw: base at the origin, θ1 from the
base +x axis, θ2 relative to link 1, lengths L1, L2 (the point masses sit at the elbow
and at the end effector):

    elbow = (L1 cos θ1, L1 sin θ1)
    tip   = elbow + (L2 cos(θ1 + θ2), L2 sin(θ1 + θ2))
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

__all__ = ["forward_kinematics", "elbow", "link_directions", "tip", "end_effector", "about_z", "TraceBuffer"]


def elbow(q1, l1, ops=math):
    """(x, y) of the elbow: floats with ``ops`` :mod:`math`, arrays with an ``ops`` whose
    ``cos`` and ``sin`` work on them (numpy, or the gym's exact elementwise ones)."""
    return l1 * ops.cos(q1), l1 * ops.sin(q1)


def link_directions(q1, q2, ops=math):
    """(cos θ1, sin θ1, cos(θ1 + θ2), sin(θ1 + θ2)): the unit vectors along the two links
    (``ops`` as for :func:`elbow`)."""
    q12 = q1 + q2
    return ops.cos(q1), ops.sin(q1), ops.cos(q12), ops.sin(q12)


def tip(directions, l1, l2):
    """(x, y) of the tip from the links' :func:`link_directions`."""
    c1, s1, c12, s12 = directions
    return l1 * c1 + l2 * c12, l1 * s1 + l2 * s12


def end_effector(q1, q2, l1, l2, ops=math):
    """(x, y) of the tip (``ops`` as for :func:`elbow`).

    >>> end_effector(math.pi / 2, -math.pi / 2, 2.0, 1.0)  # up 2, then 1 along +x
    (1.0000000000000002, 2.0)
    """
    return tip(link_directions(q1, q2, ops), l1, l2)


def about_z(angle: float) -> tuple[float, float, float, float]:
    """The unit quaternion (w, x, y, z) of a rotation by ``angle`` about +z (a link's frame
    for the 3-D view: its absolute angle θ1 or θ1 + θ2).

    >>> about_z(0.0)
    (1.0, 0.0, 0.0, 0.0)
    """
    return (math.cos(angle / 2.0), 0.0, 0.0, math.sin(angle / 2.0))


def forward_kinematics(q, lengths) -> tuple[np.ndarray, np.ndarray]:
    """(elbow, tip) positions in the arm's plane, each of shape (..., 2).

    ``q`` is one pose (shape (2,)) or a batch (shape (N, 2)); ``lengths`` is (L1, L2).

    >>> elbow, tip = forward_kinematics([np.pi / 2, -np.pi / 2], (1.0, 2.0))
    >>> np.round(elbow, 12) + 0.0, np.round(tip, 12) + 0.0
    (array([0., 1.]), array([2., 1.]))
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (2,):
        raise ValueError(f"q must have shape (2,) or (N, 2), got {q.shape}")
    l1, l2 = (float(v) for v in lengths)
    q1, q2 = q[..., 0], q[..., 1]
    return np.stack(elbow(q1, l1, np), axis=-1), np.stack(end_effector(q1, q2, l1, l2, np), axis=-1)


class TraceBuffer:
    """Samples ``(t, values)`` kept for the last ``window`` seconds of ``t``.

    Appending a sample older than the newest (time went back: a reset, a restarted
    simulator) starts the buffer afresh, so a trace never folds back on itself.

    >>> b = TraceBuffer(1.0)
    >>> for t in (0.0, 0.5, 1.0, 1.5):
    ...     b.append(t, (t, 2 * t))
    >>> b.times().tolist(), b.values()[:, 1].tolist()
    ([0.5, 1.0, 1.5], [1.0, 2.0, 3.0])
    """

    def __init__(self, window: float):
        if not (np.isfinite(window) and window > 0):
            raise ValueError(f"window must be finite and > 0 (got {window})")
        self.window = float(window)
        self._samples: deque = deque()

    def __len__(self) -> int:
        return len(self._samples)

    def clear(self) -> None:
        self._samples.clear()

    def append(self, t: float, values) -> None:
        t = float(t)
        if self._samples and t < self._samples[-1][0]:
            self._samples.clear()
        self._samples.append((t, tuple(float(v) for v in values)))
        oldest = t - self.window
        while self._samples and self._samples[0][0] < oldest:
            self._samples.popleft()

    def times(self) -> np.ndarray:
        return np.array([s[0] for s in self._samples], dtype=float)

    def values(self) -> np.ndarray:
        """Shape (N, k) for samples of k values (N = 0: shape (0, 0))."""
        if not self._samples:
            return np.zeros((0, 0))
        return np.array([s[1] for s in self._samples], dtype=float)
