"""config/ros2_controllers.yaml, the example controller manager configuration, agrees with the
<ros2_control> block of the URDF and with the simulator's configuration (config/twor_sim.yaml):
the controllers name the simulator's joints and only interfaces the block offers, at 100 Hz;
and the joint_trajectory_controller's PID gains hold the arm. ros2_control itself is not on
PyPI: its law (effort = p e + i ∫e dt + d (v_d − v), at update_rate) is written here and run on
the simulated arm with 10 and 20 ms of loop delay."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from conftest import REPO
from twor_sim.model.dynamics import ArmParams
from twor_sim.model.urdf import arm_urdf
from twor_sim.sim.simulation import SimConfig, Simulator

yaml = pytest.importorskip("yaml")

CONTROLLERS = yaml.safe_load((REPO / "config/ros2_controllers.yaml").read_text())
SIM_CONFIG = yaml.safe_load((REPO / "config/twor_sim.yaml").read_text())


def simulator_values() -> dict:
    """The simulator's parameters from config/twor_sim.yaml (the robot under /**, its own under
    /**/simulator), as a ROS node named simulator reads them."""
    return {**SIM_CONFIG["/**"]["ros__parameters"], **SIM_CONFIG["/**/simulator"]["ros__parameters"]}


def block() -> dict:
    """Joint -> (command interfaces, state interfaces) of the URDF's <ros2_control> block for
    the configured arm."""
    v = simulator_values()
    xml = arm_urdf(ArmParams(*v["masses"], *v["lengths"]), v["joint_names"], effort_limits=v["effort_limits"],
                   ros2_control=True)
    (b,) = ET.fromstring(xml.encode()).findall("ros2_control")
    return {j.get("name"): ([c.get("name") for c in j.findall("command_interface")],
                            [s.get("name") for s in j.findall("state_interface")])
            for j in b.findall("joint")}


def params(name: str) -> dict:
    return CONTROLLERS[name]["ros__parameters"]


def test_the_controller_manager_runs_the_three_controllers_at_100_hz():
    cm = params("controller_manager")
    assert cm["update_rate"] == 100
    assert {k: v["type"] for k, v in cm.items() if isinstance(v, dict)} == {
        "joint_state_broadcaster": "joint_state_broadcaster/JointStateBroadcaster",
        "effort_controller": "effort_controllers/JointGroupEffortController",
        "joint_trajectory_controller": "joint_trajectory_controller/JointTrajectoryController",
    }


def test_the_controllers_name_the_simulators_joints_and_the_blocks_interfaces():
    joints = simulator_values()["joint_names"]
    interfaces = block()
    assert list(interfaces) == joints
    for name in ("effort_controller", "joint_trajectory_controller"):
        assert params(name)["joints"] == joints, name
    jtc = params("joint_trajectory_controller")
    assert jtc["command_interfaces"] == ["effort"]
    for joint in joints:
        commands, states = interfaces[joint]
        assert commands == ["effort"]  # what JointGroupEffortController claims too
        assert set(jtc["state_interfaces"]) <= set(states) and states == ["position", "velocity", "effort"]
        gains = jtc["gains"][joint]
        assert all(gains[k] > 0 for k in ("p", "i", "d")), joint


@pytest.mark.parametrize("delay", [1, 2])
@pytest.mark.parametrize("start", [None, (0.0, 0.0), (-1.2, 1.5)])
def test_the_trajectory_controllers_gains_hold_the_arm(delay, start):
    """From rest, the integral at zero (as on activation, holding the pose it starts at), the
    PID at update_rate with ``delay`` periods between the state it reads and the effort
    taking effect: the arm sags while the integral takes its weight, then holds the pose:
    within 1 mrad over the last second of 8 s, never more than 0.35 rad away."""
    v = simulator_values()
    jtc = params("joint_trajectory_controller")
    gains = [jtc["gains"][j] for j in v["joint_names"]]
    p, i, d = (np.array([g[k] for g in gains]) for k in ("p", "i", "d"))
    rate = params("controller_manager")["update_rate"]
    start = tuple(v["initial_positions"]) if start is None else start
    cfg = SimConfig(params=ArmParams(*v["masses"], *v["lengths"], v["gravity"]), initial_positions=start,
                    effort_limits=tuple(v["effort_limits"]), physics_rate=v["physics_rate"],
                    command_timeout=0.0)
    sim = Simulator(cfg)
    steps = round(cfg.physics_rate / rate)
    hold, integral, pending, errors = np.array(start), np.zeros(2), [(0.0, 0.0)] * delay, []
    for _ in range(8 * rate):
        e = hold - np.array(sim.positions)
        integral += e / rate
        pending.append(tuple(p * e + i * integral - d * np.array(sim.velocities)))
        sim.set_command(pending.pop(0))
        sim.step(steps)
        errors.append(float(np.max(np.abs(e))))
    print(f"sag {max(errors):.3f} rad, last second {max(errors[-rate:]):.2e} rad")
    assert max(errors) < 0.35
    assert max(errors[-rate:]) < 1e-3
