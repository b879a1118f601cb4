"""twor_sim: the 2R planar arm of Modern Robotics ch. 8, exact, for ROS 2.

The ROS-free API, importable from here (``from twor_sim import Simulator, SimConfig``): the
arm's model, the Simulator and its sample loop, the control laws. Each name is imported on
first use, so ``import twor_sim`` costs nothing (no numpy, no rclpy). The ROS nodes are in
:mod:`twor_sim.ros`, the pytest kit in :mod:`twor_sim.testing`; docs/python-api.md.
"""

from __future__ import annotations

from importlib import import_module

#: Each public name and the module it lives in.
_WHERE = {
    # the arm
    "ArmParams": "model.arm_params", "DEFAULT_ARM": "model.arm_params",
    "mass_matrix": "model.dynamics", "coriolis": "model.dynamics", "gravity": "model.dynamics",
    "forward_dynamics": "model.dynamics", "inverse_dynamics": "model.dynamics", "energy": "model.dynamics",
    "make_stepper": "model.integrators", "INTEGRATORS": "model.integrators",
    "JointLoads": "model.joint_loads", "forward_kinematics": "model.kinematics", "arm_urdf": "model.urdf",
    # simulated time
    "SimConfig": "sim.config", "Simulator": "sim.simulation", "CommandRejected": "sim.simulation",
    "StateDiverged": "sim.simulation", "CommandStatus": "sim.simulation", "Timing": "sim.time_modes",
    "SampleLoop": "sim.sample_loop", "Sample": "sim.sample_loop", "SensorConfig": "sim.sensors",
    "PublishSchedule": "sim.pacing",
    # control
    "GravityCompensationConfig": "control.gravity_compensation",
    "gravity_compensation_effort": "control.gravity_compensation",
    "ComputedTorqueConfig": "control.computed_torque", "ComputedTorque": "control.computed_torque",
    "Trajectory": "control.trajectory", "Waypoint": "control.trajectory",
    # input rules
    "InvalidValue": "validation",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module 'twor_sim' has no attribute {name!r}")
    value = getattr(import_module(f".{_WHERE[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

