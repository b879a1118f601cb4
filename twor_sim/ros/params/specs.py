"""ROS parameters as a contract: each one's spec, its descriptor, and the words that refuse it.

A node lists its parameters as :class:`ParamSpec` objects, each default taken from the core
(:meth:`ParamSpec.from_field`); :func:`coerce` reads a value offered (integer literals for doubles, ``[]``
for any list) and :func:`refusal` gives the sentence that refuses one, naming the parameter.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.parameter import Parameter

from ...validation import parameter_message

__all__ = ["ParamSpec", "parameter_value", "plain", "coerce", "refusal", "same"]

T = Parameter.Type

#: What a parameter of each type must be, in the refusal sentences.
_KIND = {
    T.BOOL: "a bool (true or false)", T.INTEGER: "an integer", T.DOUBLE: "a double",
    T.STRING: "a string", T.BYTE_ARRAY: "a list of bytes", T.BOOL_ARRAY: "a list of bools",
    T.INTEGER_ARRAY: "a list of integers", T.DOUBLE_ARRAY: "a list of doubles",
    T.STRING_ARRAY: "a list of strings",
}
_ELEMENT = {T.BYTE_ARRAY: "byte", T.BOOL_ARRAY: "bool", T.INTEGER_ARRAY: "integer",
            T.DOUBLE_ARRAY: "double", T.STRING_ARRAY: "string"}


def _num(x: float) -> str:
    """A number as a user wrote it: 1000000 (not 1e+06), 0.001, nan, -inf."""
    return format(x, ".15g")


def parameter_value(value: Any) -> Any:
    """A core default as a ROS parameter value: tuples (and other sequences) as lists,
    None (the core's "none", e.g. no position target) as the empty list.

    >>> parameter_value((0.0, 0.5)), parameter_value(None), parameter_value("rk4"), parameter_value(1000.0)
    ([0.0, 0.5], [], 'rk4', 1000.0)
    """
    return [] if value is None else plain(value)


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of a node: its name, default, description and rules.

    A node's own parameters take their defaults from a core configuration dataclass with
    :meth:`from_field`, so that each is written once (in the dataclass); the robot model's
    come from :mod:`twor_sim.defaults` (:mod:`twor_sim.ros.params.robot`).
    """

    name: str
    default: Any
    description: str
    read_only: bool = False  # fixed after start-up: a run-time change is refused with a reason
    range: tuple[float, float] | None = None  # scalar doubles: checked, shown by `ros2 param describe`
    type: Parameter.Type | None = None  # needed where the default is an empty list

    @classmethod
    def from_field(cls, config: type, name: str, description: str, **rules: Any) -> ParamSpec:
        """The parameter ``name`` whose default is the declared default of the field of the
        same name of the dataclass ``config`` (a class, not an instance: the default is the
        one written in the class), converted with :func:`parameter_value`. ``rules`` are the
        other :class:`ParamSpec` fields (``read_only``, ``range``, ``type``).

        >>> from twor_sim.sim.config import SimConfig
        >>> ParamSpec.from_field(SimConfig, "damping", "viscous friction").default
        [0.0, 0.0]
        >>> ParamSpec.from_field(SimConfig, "params", "the arm")
        Traceback (most recent call last):
        ...
        ValueError: SimConfig's field 'params' is no parameter value (ArmParams)
        """
        if not isinstance(config, type):
            raise TypeError(f"from_field takes a dataclass, not an instance ({type(config).__name__})")
        field = next((f for f in dataclasses.fields(config) if f.name == name), None)
        if field is None or field.default is dataclasses.MISSING:
            raise ValueError(f"{config.__name__} has no field {name!r} with a default")
        default = field.default
        if not (default is None or isinstance(default, (str, bytes, bool, int, float, tuple, list))):
            raise ValueError(f"{config.__name__}'s field {name!r} is no parameter value "
                             f"({type(default).__name__})")
        return cls(name, parameter_value(default), description, **rules)

    @property
    def param_type(self) -> Parameter.Type:
        if self.type is not None:
            return self.type
        return T.from_parameter_value(self.default)

    def constraints(self) -> str:
        """The rules of this parameter in words (``additional_constraints``)."""
        text = f"must be {_KIND[self.param_type]}"
        if self.param_type in (T.DOUBLE, T.DOUBLE_ARRAY):
            text += " (integers accepted)"
        if self.range is not None:
            text += f", finite and between {_num(self.range[0])} and {_num(self.range[1])}"
        if self.read_only:
            text += "; fixed after start-up"
        return text

    def descriptor(self) -> ParameterDescriptor:
        """The descriptor ``ros2 param describe`` shows. Dynamically typed and never
        rclpy-read-only, so that every check (and its sentence) is the binding's."""
        descriptor = ParameterDescriptor(description=self.description, dynamic_typing=True,
                                         additional_constraints=self.constraints())
        if self.range is not None:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(self.range[0]), to_value=float(self.range[1]), step=0.0)]
        return descriptor


def plain(value: Any) -> Any:
    """Parameter values as plain Python (array.array and numpy arrays to lists)."""
    if isinstance(value, (str, bytes, bool, int, float)) or value is None:
        return value
    return list(value)


def _shown(param: Parameter) -> str:
    """A parameter value in words, for "(got ...)"."""
    kind, value = param.type_, plain(param.value)
    if kind == T.NOT_SET:
        return "no value"
    if kind in _ELEMENT:
        if not value:
            return "an empty list"
        if kind == T.BOOL_ARRAY:
            items = ", ".join("true" if b else "false" for b in value)
        elif kind == T.DOUBLE_ARRAY:
            items = ", ".join(_num(x) for x in value)
        else:
            items = ", ".join(repr(x) for x in value)
        return f"the {_ELEMENT[kind]} list [{items}]"
    if kind == T.BOOL:
        return f"the bool {'true' if value else 'false'}"
    if kind == T.STRING:
        return f"the string {value!r}"
    if kind == T.DOUBLE:
        return f"the double {_num(value)}"
    return f"the integer {value}"


def coerce(spec: ParamSpec, param: Parameter) -> Parameter:
    """The value as the parameter's own type where that is unambiguous: an integer
    (list) for a double (list), an empty list of any type for a list (``ros2 param set``
    sends ``[]`` as bool[]; ``-p name:=[]`` and YAML ``[]`` arrive with no type)."""
    want = spec.param_type
    if want == T.DOUBLE and param.type_ == T.INTEGER:
        return Parameter(param.name, T.DOUBLE, float(param.value))
    if want == T.DOUBLE_ARRAY and param.type_ == T.INTEGER_ARRAY:
        return Parameter(param.name, T.DOUBLE_ARRAY, [float(x) for x in param.value])
    if want in _ELEMENT and param.type_ in _ELEMENT and param.type_ != want and len(param.value) == 0:
        return Parameter(param.name, want, [])
    return param


def refusal(spec: ParamSpec, param: Parameter) -> str | None:
    """Why the (coerced) value is not acceptable for this parameter on its own (type and
    range), as the sentence that refuses it, or None."""
    name = spec.name
    if param.type_ != spec.param_type:
        return parameter_message(name, f"must be {_KIND[spec.param_type]} (got {_shown(param)})")
    if spec.range is not None and param.type_ == T.DOUBLE:
        lo, hi = spec.range
        x = float(param.value)
        if not (math.isfinite(x) and lo <= x <= hi):
            return parameter_message(name, f"must be finite and between {_num(lo)} and {_num(hi)} "
                                           f"(got {_num(x)})")
    return None


def same(a: Parameter, b: Parameter) -> bool:
    """The same type and value."""
    return a.type_ == b.type_ and plain(a.value) == plain(b.value)
