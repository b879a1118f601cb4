"""The ``viewer`` node's parameters as a contract: their specs (the robot model's, and the
viewer's own with the defaults of :class:`~twor_sim.view.history.ViewerConfig`) and the
node's configuration built from their values.
"""

from __future__ import annotations

from ...view.history import ViewerConfig
from .robot import ROBOT_SPECS, arm_params_from, joint_names_from
from .specs import ParamSpec

__all__ = ["SPECS", "build_config"]


#: The node's parameters; the defaults of its own are :class:`ViewerConfig`'s.
SPECS = ROBOT_SPECS + [
    ParamSpec.from_field(ViewerConfig, "host", "address the page is served on (127.0.0.1: this machine "
                         "only; 0.0.0.0: every interface)", read_only=True),
    ParamSpec.from_field(ViewerConfig, "port", "TCP port of the page (0: any free port; if taken, the "
                         "next free one)", read_only=True),
    ParamSpec.from_field(ViewerConfig, "history", "seconds of plots and end-effector trace",
                         range=(0.1, 3600.0)),
    ParamSpec.from_field(ViewerConfig, "simulator_node_name", "the simulator the page's reset / pause / "
                         "real-time-factor controls talk to", read_only=True),
    ParamSpec.from_field(ViewerConfig, "controller_node_name", "the controller whose target_positions, "
                         "kp and kd the page sets", read_only=True),
]


def build_config(v: dict) -> ViewerConfig:
    return ViewerConfig(params=arm_params_from(v), joint_names=joint_names_from(v), host=v["host"],
                        port=v["port"], history=v["history"], simulator_node_name=v["simulator_node_name"],
                        controller_node_name=v["controller_node_name"])
