"""Defaults that several entry points share, each written once.

:data:`DEFAULT_JOINT_NAMES` are the names of the arm's two joints (``joint_names``): in
JointState, in the controllers' configurations and in the URDF. (The default arm itself,
``DEFAULT_ARM``, is model data: :mod:`twor_sim.model.arm_params`. This module, like every
top-level basic, imports nothing from the package's folders.)

:data:`RELEASE_POSE` is the pose the arm is released from by ``make run`` (the
``simulator``'s ``initial_positions`` in config/twor_sim.yaml, and :mod:`twor_sim.ros.demo`
without a configuration file) and by ``python -m twor_sim`` (:mod:`twor_sim.cli`). It is
not the simulator's own default (``initial_positions`` [0, 0]: :class:`SimConfig
<twor_sim.sim.config.SimConfig>`), which is a plain starting point; this one shows the arm
bent, away from any singular or symmetric pose. test/ros/test_config.py holds the YAML to it.

:data:`VIEWER_PORT` is the browser view's TCP port (the ``viewer`` node's ``port``
default, :class:`ViewerConfig <twor_sim.view.history.ViewerConfig>`); the demo's ``--port``
and the launch file (arm K of several: ``VIEWER_PORT + K``) take it from here.

>>> RELEASE_POSE, VIEWER_PORT
((0.3, -0.5), 8080)
"""

from __future__ import annotations

__all__ = ["RELEASE_POSE", "DEFAULT_JOINT_NAMES", "DEFAULT_EFFORT_LIMITS", "VIEWER_PORT"]

#: The joints' names: ``joint_names`` of every node, and the URDF's, unless configured.
DEFAULT_JOINT_NAMES: tuple[str, str] = ("joint1", "joint2")

#: ±N·m the applied torque is clamped to (the simulator's and computed torque's ``effort_limits``,
#: the URDF's ``<limit effort>``), unless configured.
DEFAULT_EFFORT_LIMITS: tuple[float, float] = (100.0, 100.0)

#: θ1, θ2 (rad) of the demonstrations' release, at rest.
RELEASE_POSE: tuple[float, float] = (0.3, -0.5)

#: The browser view's TCP port.
VIEWER_PORT = 8080
