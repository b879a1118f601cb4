"""ROS parameters as a contract: declared with descriptors, validated as a whole.

Both nodes describe their parameters as a list of :class:`ParamSpec` and hand a
``build(values) -> config`` function that raises ``ValueError`` with a sentence naming
the parameter when the set of values is invalid. :class:`ParameterBinding` then

* declares every parameter with a descriptor (description, range, read-only),
* accepts integer literals for double parameters (``-p gravity:=10``,
  ``masses:=[1, 2]``), at start-up and at run time,
* validates at start-up (raising :class:`ConfigurationError`, for ``main`` to print
  and exit non-zero) and on every run-time change (refusing it with the reason), and
* hands each accepted configuration to ``apply(config)``.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter

__all__ = ["ConfigurationError", "ParamSpec", "ParameterBinding", "exit_on_configuration_error"]


class ConfigurationError(ValueError):
    """A node's parameters are invalid; the message is the sentence to show the user."""


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: Any
    description: str
    read_only: bool = False  # fixed after start-up (changing it is refused with a reason)
    range: tuple[float, float] | None = None  # for scalar doubles: shown by `ros2 param describe`
    type: Parameter.Type | None = None  # needed where the default is an empty list

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.range is not None:
            d.floating_point_range = [FloatingPointRange(
                from_value=float(self.range[0]), to_value=float(self.range[1]), step=0.0)]
        if self.read_only:
            d.additional_constraints = "fixed after start-up"
        return d

    @property
    def param_type(self) -> Parameter.Type:
        if self.type is not None:
            return self.type
        return Parameter.Type.from_parameter_value(self.default)


def _coerce(spec_type: Parameter.Type, param: Parameter) -> Parameter:
    """An integer (array) given for a double (array) parameter, as doubles."""
    if spec_type == Parameter.Type.DOUBLE and param.type_ == Parameter.Type.INTEGER:
        return Parameter(param.name, Parameter.Type.DOUBLE, float(param.value))
    if spec_type == Parameter.Type.DOUBLE_ARRAY and param.type_ == Parameter.Type.INTEGER_ARRAY:
        return Parameter(param.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in param.value])
    return param


def _coerce_empty(spec: ParamSpec, param: Parameter) -> Parameter:
    """An empty list set at run time for a typed list parameter, as that type: `ros2 param
    set` sends `[]` as bool[], and NOT_SET would undeclare the parameter."""
    if spec.type is None or param.type_ == spec.type:
        return param
    if param.type_ == Parameter.Type.NOT_SET or (
            param.type_.name.endswith("_ARRAY") and len(param.value) == 0):
        return Parameter(param.name, spec.type, [])
    return param


def _plain(value: Any) -> Any:
    """Parameter values as plain Python (array.array and numpy arrays to lists)."""
    if isinstance(value, (str, bytes, bool, int, float)) or value is None:
        return value
    return list(value)


class ParameterBinding:
    """Declares ``specs`` on ``node``, builds the configuration, keeps it valid.

    ``build(values: dict[name, value]) -> config`` raises ``ValueError`` (reason) for an
    invalid set; ``apply(config)`` is called with each accepted run-time configuration.
    The start-up configuration is :attr:`config`.
    """

    def __init__(self, node, specs: Sequence[ParamSpec], build: Callable[[dict], Any],
                 apply: Callable[[Any], None] | None = None) -> None:
        self._node = node
        self._specs = {s.name: s for s in specs}
        self._build = build
        self._apply = apply
        self._pending = None
        # Integer literals for doubles: fix the overrides before declaring. rclpy keeps
        # them in Node._parameter_overrides (stable since Foxy; no public accessor).
        overrides = getattr(node, "_parameter_overrides", {})
        for name, spec in self._specs.items():
            if name in overrides:
                overrides[name] = _coerce(spec.param_type, overrides[name])
        for spec in specs:
            try:
                if spec.type is not None and not spec.default:
                    # An empty list (default, YAML `[]`, `-p name:=[]`) arrives NOT_SET and
                    # would stay uninitialised: give it the typed value [].
                    node.declare_parameter(spec.name, spec.type, spec.descriptor())
                    if node.get_parameter_or(spec.name).type_ == Parameter.Type.NOT_SET:
                        node.set_parameters([Parameter(spec.name, spec.type, [])])
                else:
                    node.declare_parameter(spec.name, spec.default, spec.descriptor())
            except InvalidParameterTypeException:
                raise ConfigurationError(
                    f"parameter '{spec.name}' must be of type "
                    f"{spec.param_type.name.lower().replace('_array', '[]')} "
                    f"(got {overrides[spec.name].value!r})" if spec.name in overrides else
                    f"parameter '{spec.name}' has the wrong type") from None
            except InvalidParameterValueException as e:
                raise ConfigurationError(f"parameter '{spec.name}': {e}") from None
        try:
            self.config = build(self.values())
        except ValueError as e:
            raise ConfigurationError(str(e)) from None
        node.add_pre_set_parameters_callback(self._pre_set)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def values(self) -> dict[str, Any]:
        out = {}
        for name, spec in self._specs.items():
            p = self._node.get_parameter(name)
            out[name] = _plain(p.value) if p.type_ != Parameter.Type.NOT_SET else []
        return out

    # Run-time changes: coerce → validate as a whole → apply.
    def _pre_set(self, params: list[Parameter]) -> list[Parameter]:
        return [_coerce_empty(self._specs[p.name], _coerce(self._specs[p.name].param_type, p))
                if p.name in self._specs else p for p in params]

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        mine = [p for p in params if p.name in self._specs]
        if not mine:
            return SetParametersResult(successful=True)
        values = self.values()
        for p in mine:
            spec = self._specs[p.name]
            if p.type_ != spec.param_type and not (
                    p.type_ == Parameter.Type.NOT_SET and spec.type is not None):
                return SetParametersResult(
                    successful=False,
                    reason=f"parameter '{p.name}' must be of type {spec.param_type.name.lower()}")
            values[p.name] = _plain(p.value) if p.type_ != Parameter.Type.NOT_SET else []
        try:
            self._pending = self._build(values)
        except ValueError as e:
            return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    def _post_set(self, params: list[Parameter]) -> None:
        if self._pending is None:
            return
        config, self._pending = self._pending, None
        self.config = config
        if self._apply is not None:
            self._apply(config)


def pair(values: dict, name: str, *, positive: bool = False, nonnegative: bool = False,
         allow_inf: bool = False) -> tuple[float, float]:
    """``values[name]`` as two floats, or ValueError naming the parameter."""
    v = values[name]
    if len(v) != 2:
        raise ValueError(f"parameter '{name}' must have exactly 2 values (got {len(v)}: {list(v)})")
    a, b = float(v[0]), float(v[1])
    for x in (a, b):
        if math.isnan(x) or (math.isinf(x) and not allow_inf):
            raise ValueError(f"parameter '{name}' must be finite (got {[a, b]})")
        if positive and not x > 0.0:
            raise ValueError(f"parameter '{name}' must be > 0 (got {[a, b]})")
        if nonnegative and not x >= 0.0:
            raise ValueError(f"parameter '{name}' must be >= 0 (got {[a, b]})")
    return a, b


def exit_on_configuration_error(node_name: str, error: ConfigurationError) -> None:
    """Print the reason (no traceback) and exit with status 2."""
    print(f"[{node_name}] invalid configuration: {error}", file=sys.stderr)
    raise SystemExit(2)


# The robot model: the same parameters, in the same words, on both nodes (config/twor_sim.yaml
# sets them once under /**).
ROBOT_SPECS = [
    ParamSpec("masses", [1.0, 1.0], "m1, m2: point masses at the ends of links 1 and 2 (kg), > 0"),
    ParamSpec("lengths", [1.0, 1.0], "L1, L2: link lengths (m), > 0"),
    ParamSpec("gravity", 9.81, "gravity (m/s^2) along -y of the base frame", range=(-1000.0, 1000.0)),
    ParamSpec("joint_names", ["joint1", "joint2"], "names of the two joints in JointState"),
]


def arm_params_from(values: dict):
    """ArmParams from the ``masses``, ``lengths``, ``gravity`` parameter values."""
    from .dynamics import ArmParams

    m1, m2 = pair(values, "masses", positive=True)
    l1, l2 = pair(values, "lengths", positive=True)
    g = float(values["gravity"])
    if not math.isfinite(g):
        raise ValueError(f"parameter 'gravity' must be finite (got {g})")
    return ArmParams(m1, m2, l1, l2, g)


def joint_names_from(values: dict) -> tuple[str, str]:
    names = list(values["joint_names"])
    if len(names) != 2 or not all(isinstance(n, str) and n for n in names) or names[0] == names[1]:
        raise ValueError(f"parameter 'joint_names' must be 2 distinct non-empty names (got {names})")
    return names[0], names[1]
