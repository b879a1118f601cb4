"""Defaults that several entry points share, each written once (ROS-free, imports nothing from
the package's folders).

>>> RELEASE_POSE, VIEWER_PORT
((0.3, -0.5), 8080)
"""

from __future__ import annotations

__all__ = ["RELEASE_POSE", "DEFAULT_JOINT_NAMES", "DEFAULT_EFFORT_LIMITS", "VIEWER_PORT"]

#: The joints' names: ``joint_names`` of every node, and the URDF's, unless configured.
DEFAULT_JOINT_NAMES: tuple[str, str] = ("joint1", "joint2")

#: ±N·m the applied torque is clamped to (``effort_limits``; the URDF's ``<limit effort>``).
DEFAULT_EFFORT_LIMITS: tuple[float, float] = (100.0, 100.0)

#: θ1, θ2 (rad) the demos release the arm from, at rest (``make run``, the demo, ``python -m twor_sim``).
RELEASE_POSE: tuple[float, float] = (0.3, -0.5)

#: The viewer's default TCP port (arm K of the launch file's several: ``VIEWER_PORT + K``).
VIEWER_PORT = 8080
