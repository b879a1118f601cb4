"""The keyword arguments of :func:`twor_sim.testing.simulated_arm` as the simulator's ROS
parameters: the arm's defaults (lockstep), conversion to rclpy parameters, and the check that
each names a parameter the simulator has.
"""

from __future__ import annotations

from typing import Any

from rclpy.parameter import Parameter

from ..validation import parameter_message

__all__ = ["LOCKSTEP_TIMEOUT", "ros_parameter", "simulator_overrides", "check_simulator_names"]

#: The arm's default ``lockstep_timeout`` (wall s): longer than the simulator's, for discovery under load.
LOCKSTEP_TIMEOUT = 10.0
#: Parameters every rclpy node has, not the simulator's own.
_NOT_SIMULATOR = {"use_sim_time", "start_type_description_service"}


def ros_parameter(name: str, value: Any) -> Parameter:
    """A keyword argument as a ROS parameter: numpy arrays and tuples as lists, a list of
    ints and floats as floats (ROS wants one element type)."""
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, tuple):
        value = list(value)
    if (isinstance(value, list) and any(isinstance(x, float) for x in value)
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)):
        value = [float(x) for x in value]
    try:
        return Parameter(name, value=value)
    except TypeError:
        raise ValueError(parameter_message(name, f"cannot be given as {value!r} (not a ROS parameter value)")
                         ) from None


def simulator_overrides(parameters: dict) -> tuple[bool, list[str], list[Parameter]]:
    """``(lockstep, names, overrides)`` for ``parameters``: ``lockstep`` defaults to True,
    and then ``real_time_factor`` to 0 (as fast as the loop goes) and ``lockstep_timeout`` to
    :data:`LOCKSTEP_TIMEOUT`; ``names`` are the ones given (to check against the simulator's,
    :func:`check_simulator_names`); ``ValueError`` (the parameter named) for a bad value."""
    params = dict(parameters)
    names = [k for k in params if k != "lockstep"]
    lockstep = params.setdefault("lockstep", True)
    if not isinstance(lockstep, bool):
        problem = f"must be a bool (true or false) (got {lockstep!r})"
        raise ValueError(parameter_message("lockstep", problem))
    if lockstep:
        params.setdefault("real_time_factor", 0.0)
        params.setdefault("lockstep_timeout", LOCKSTEP_TIMEOUT)
    return lockstep, names, [ros_parameter(k, v) for k, v in params.items()]


def check_simulator_names(sim, names) -> None:
    """``ValueError`` listing the simulator's parameters unless each of ``names`` is one."""
    for name in names:
        if not sim.has_parameter(name) or name in _NOT_SIMULATOR:
            declared = sim.list_parameters([], 0).names
            known = ", ".join(sorted(p for p in declared if p not in _NOT_SIMULATOR))
            raise ValueError(f"unknown simulator parameter '{name}' (the simulator's parameters: {known})")
