"""A picture of the arm as an RGB array (no display, no matplotlib): links as thick grey
lines, joints and the end effector as dots, the target in red (a point for Reach, the
pose's end effector for Hold), gravity down the picture."""

from __future__ import annotations

import numpy as np

from ..model.kinematics import elbow as elbow_xy
from ..model.kinematics import end_effector

__all__ = ["draw_arm"]

_SIZE = 256


def _segment_mask(px, py, a, b, width):
    (ax, ay), (bx, by) = a, b
    dx, dy = bx - ax, by - ay
    ll = dx * dx + dy * dy
    t = np.clip(((px - ax) * dx + (py - ay) * dy) / ll, 0.0, 1.0) if ll > 0 else 0.0
    cx, cy = ax + t * dx, ay + t * dy
    return (px - cx) ** 2 + (py - cy) ** 2 <= width * width


def draw_arm(q1: float, q2: float, l1: float, l2: float, target_xy=None, size: int = _SIZE) -> np.ndarray:
    """(size, size, 3) uint8: the arm at joint angles ``q1``, ``q2`` (rad) with link lengths
    ``l1``, ``l2`` (m), base in the middle, and a red dot at ``target_xy`` (m) if given."""
    reach = l1 + l2
    scale = 0.45 * size / reach  # pixels per metre
    ys, xs = np.mgrid[0:size, 0:size]
    px, py = (xs - size / 2) / scale, (size / 2 - ys) / scale  # metres, y up
    img = np.full((size, size, 3), 255, dtype=np.uint8)
    elbow, tip = elbow_xy(q1, l1), end_effector(q1, q2, l1, l2)
    w = 0.03 * reach
    for a, b in (((0.0, 0.0), elbow), (elbow, tip)):
        img[_segment_mask(px, py, a, b, w)] = (90, 90, 90)
    for (cx, cy), colour in (((0.0, 0.0), (0, 0, 0)), (elbow, (40, 40, 200)), (tip, (40, 40, 200))):
        img[(px - cx) ** 2 + (py - cy) ** 2 <= (1.6 * w) ** 2] = colour
    if target_xy is not None:
        tx, ty = target_xy
        img[(px - tx) ** 2 + (py - ty) ** 2 <= (1.2 * w) ** 2] = (220, 30, 30)
    return img
