"""The names the nodes and their arms go by, each written once: the nodes' default names, and
the namespaces of several arms side by side (``arm0``, ``arm1``, ...; one arm alone: the root
namespace, or the one given).

>>> arm_namespace(3), arm_namespace(0, "lab")
('arm3', 'lab/arm0')
>>> arm_namespaces(1), arm_namespaces(2, "/lab/")
([''], ['lab/arm0', 'lab/arm1'])
"""

from __future__ import annotations

__all__ = ["SIMULATOR", "GRAVITY_COMPENSATION", "COMPUTED_TORQUE", "VIEWER", "FLEET", "MONITOR",
           "DEMO_TRAJECTORY", "CONTROLLERS", "arm_namespace", "arm_namespaces"]

#: simulator_node's name.
SIMULATOR = "simulator"
#: gravity_compensation_node's name.
GRAVITY_COMPENSATION = "gravity_compensation"
#: computed_torque_node's name.
COMPUTED_TORQUE = "computed_torque"
#: viewer_node's name.
VIEWER = "viewer"
#: fleet_node's name: many arms in one process.
FLEET = "fleet"
#: The demo's console printer.
MONITOR = "twor_sim_monitor"
#: The demo's trajectory source for computed_torque.
DEMO_TRAJECTORY = "twor_sim_demo_trajectory"

#: The controllers of the arm, by node name; each node's executable is ``<name>_node``.
CONTROLLERS = (GRAVITY_COMPENSATION, COMPUTED_TORQUE)


def arm_namespace(k: int, base: str = "") -> str:
    """The namespace of arm ``k`` of several: ``arm{k}``, under ``base`` if one is given
    (relative: no leading or trailing slash)."""
    base = base.strip("/")
    return f"{base}/arm{k}" if base else f"arm{k}"


def arm_namespaces(arms: int, base: str = "") -> list[str]:
    """The namespaces of ``arms`` arms: one arm alone in ``base`` itself (empty: the root
    namespace), several in ``arm_namespace(k, base)`` for k = 0 … arms − 1."""
    if arms == 1:
        return [base.strip("/")]
    return [arm_namespace(k, base) for k in range(arms)]
