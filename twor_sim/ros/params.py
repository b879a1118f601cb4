"""ROS parameters as a contract: declared with descriptors, validated as a whole.

Both nodes describe their parameters as a list of :class:`ParamSpec` and hand a
``build(values) -> config`` function that raises ``ValueError`` naming the parameter
when the set of values is invalid: a :class:`~twor_sim.validation.InvalidValue` (from
the core, whose fields are named after the parameters; phrased here with
:meth:`~twor_sim.validation.InvalidValue.as_parameter`), or any other ``ValueError``
whose message is the sentence. :class:`ParameterBinding` then

* declares every parameter with a descriptor (description, range, constraints),
* accepts integer literals for double parameters (``-p gravity:=10``,
  ``masses:=[1, 2]``) and an empty list of any type for a list parameter (``[]``), at
  start-up and at run time,
* validates at start-up (raising :class:`ConfigurationError`, for ``main`` to print
  and exit non-zero) and on every run-time change (refusing it with the reason), and
* hands each accepted configuration to ``apply(config)``.

Every refusal is one sentence of ours naming the parameter: rclpy's own checks (type,
range, read-only) answer in its words ("Wrong parameter type, expected '3' got '4'")
and come before any callback, so the parameters are declared with dynamic typing and
without rclpy's read-only flag, and the binding checks type, range and "fixed after
start-up" itself. The descriptor still carries the description, the range and the
constraints, for ``ros2 param describe``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.parameter import Parameter

from ..defaults import DEFAULT_ARM, DEFAULT_JOINT_NAMES
from ..validation import InvalidValue, joint_name_pair, parameter_message, real_number, real_pair
from .overrides import warn_unknown_overrides

__all__ = ["ConfigurationError", "ParamSpec", "ParameterBinding", "exit_on_configuration_error",
           "parameter_value", "ROBOT_SPECS", "robot_specs", "arm_params_from", "joint_names_from",
           "guard_parameter_services"]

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


class ConfigurationError(ValueError):
    """A node's parameters are invalid; the message is the sentence to show the user."""


def _reason(error: ValueError) -> str:
    """The sentence refusing a configuration ``build`` raised ``error`` for: an
    :class:`~twor_sim.validation.InvalidValue` of the core (whose fields are named after
    the parameters) is phrased as a parameter's, any other error says it itself."""
    return error.as_parameter() if isinstance(error, InvalidValue) else str(error)


def _num(x: float) -> str:
    """A number as a user wrote it: 1000000 (not 1e+06), 0.001, nan, -inf."""
    return format(x, ".15g")


def _is_array(t: Parameter.Type) -> bool:
    return t in _ELEMENT


def parameter_value(value: Any) -> Any:
    """A core default as a ROS parameter value: tuples (and other sequences) as lists,
    None (the core's "none", e.g. no position target) as the empty list.

    >>> parameter_value((0.0, 0.5)), parameter_value(None), parameter_value("rk4"), parameter_value(1000.0)
    ([0.0, 0.5], [], 'rk4', 1000.0)
    """
    if value is None:
        return []
    if isinstance(value, (str, bytes, bool, int, float)):
        return value
    return list(value)


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of a node: its name, default, description and rules.

    Where the default is a field of a core configuration dataclass, take it from there
    with :meth:`from_field`, so that it is written once (in the dataclass).
    """

    name: str
    default: Any
    description: str
    read_only: bool = False  # fixed after start-up: a run-time change is refused with a reason
    range: tuple[float, float] | None = None  # scalar doubles: checked, shown by `ros2 param describe`
    type: Parameter.Type | None = None  # needed where the default is an empty list

    @classmethod
    def from_field(cls, config: Any, name: str, description: str, **rules: Any) -> ParamSpec:
        """The parameter ``name`` whose default is the field of the same name of ``config``:
        a dataclass *instance* (its value) or a dataclass *class* (the field's declared
        default), converted with :func:`parameter_value`. ``rules`` are the other
        :class:`ParamSpec` fields (``read_only``, ``range``, ``type``).

        >>> from twor_sim.sim.simulation import SimConfig
        >>> ParamSpec.from_field(SimConfig, "damping", "viscous friction").default
        [0.0, 0.0]
        >>> ParamSpec.from_field(SimConfig(physics_rate=500.0), "physics_rate", "steps per second").default
        500.0
        """
        if isinstance(config, type):
            field = next((f for f in dataclasses.fields(config) if f.name == name), None)
            if field is None or field.default is dataclasses.MISSING:
                raise ValueError(f"{config.__name__} has no field {name!r} with a default")
            default = field.default
        else:
            default = getattr(config, name)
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


def _plain(value: Any) -> Any:
    """Parameter values as plain Python (array.array and numpy arrays to lists)."""
    if isinstance(value, (str, bytes, bool, int, float)) or value is None:
        return value
    return list(value)


def _shown(param: Parameter) -> str:
    """A parameter value in words, for "(got ...)"."""
    kind, value = param.type_, _plain(param.value)
    if kind == T.NOT_SET:
        return "no value"
    if _is_array(kind):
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


def _coerce(spec: ParamSpec, param: Parameter) -> Parameter:
    """The value as the parameter's own type where that is unambiguous: an integer
    (list) for a double (list), an empty list of any type for a list (``ros2 param set``
    sends ``[]`` as bool[]; ``-p name:=[]`` and YAML ``[]`` arrive with no type)."""
    want = spec.param_type
    if want == T.DOUBLE and param.type_ == T.INTEGER:
        return Parameter(param.name, T.DOUBLE, float(param.value))
    if want == T.DOUBLE_ARRAY and param.type_ == T.INTEGER_ARRAY:
        return Parameter(param.name, T.DOUBLE_ARRAY, [float(x) for x in param.value])
    if _is_array(want) and _is_array(param.type_) and param.type_ != want and len(param.value) == 0:
        return Parameter(param.name, want, [])
    return param


def _check(spec: ParamSpec, param: Parameter) -> str | None:
    """Why the (coerced) value is not acceptable for this parameter on its own, or None."""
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


class _Refused(Parameter):
    """Stands in, between the pre-set and the on-set callback, for a value the binding
    has already refused: a string, so that rclpy's own descriptor checks (a range on a
    double) let it through to the on-set callback, which answers with ``reason``."""

    def __init__(self, name: str, reason: str) -> None:
        super().__init__(name, T.STRING, reason)
        self.reason = reason


def _same(a: Parameter, b: Parameter) -> bool:
    """The same type and value."""
    return a.type_ == b.type_ and _plain(a.value) == _plain(b.value)


class ParameterBinding:
    """Declares ``specs`` on ``node``, builds the configuration, keeps it valid.

    ``build(values: dict[name, value]) -> config`` raises ``ValueError`` (an
    :class:`~twor_sim.validation.InvalidValue`, or one whose message is the reason) for an
    invalid set; ``apply(config)`` is called with each accepted run-time configuration.
    The start-up configuration is :attr:`config`. Raises :class:`ConfigurationError`
    (one sentence naming the parameter) for invalid start-up values.
    """

    def __init__(self, node, specs: Sequence[ParamSpec], build: Callable[[dict], Any],
                 apply: Callable[[Any], None] | None = None) -> None:
        self._node = node
        self._specs = {s.name: s for s in specs}
        self._build = build
        self._apply = apply
        self._local = threading.local()  # pending config between on-set and post-set, per call
        # Declared with no range and dynamic typing first, so that rclpy accepts whatever
        # the overrides hold (YAML, -p) and the checks below give the reasons. A YAML or
        # -p `[]` arrives with no type (NOT_SET): an empty list.
        for spec in specs:
            node.declare_parameter(spec.name, spec.default, ParameterDescriptor(dynamic_typing=True))
        for spec in specs:
            param = node.get_parameter(spec.name)
            if param.type_ == T.NOT_SET:
                param = Parameter(spec.name, T.BOOL_ARRAY, [])
            param = _coerce(spec, param)
            reason = _check(spec, param)
            if reason is not None:
                raise ConfigurationError(reason)
            if not _same(param, node.get_parameter(spec.name)):
                node.set_parameters([param])
            node.set_descriptor(spec.name, spec.descriptor())
        try:
            self.config = build(self.values())
        except ValueError as e:
            raise ConfigurationError(_reason(e)) from None
        node.add_pre_set_parameters_callback(self._pre_set)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)
        guard_parameter_services(node)
        warn_unknown_overrides(node)  # a misspelled -p is otherwise ignored without a word

    def values(self) -> dict[str, Any]:
        """The current value of every parameter of the binding, as plain Python."""
        return {name: _plain(self._node.get_parameter(name).value) for name in self._specs}

    # Run-time changes: coerce and check each → validate as a whole → apply.
    def _refusal(self, param: Parameter) -> str | None:
        """Why a run-time change of one of our parameters is refused on its own, or None."""
        name = param.name
        spec = self._specs[name]
        if isinstance(param, _Refused):
            return param.reason
        if param.type_ == T.NOT_SET:
            return parameter_message(name, "cannot be unset or deleted")
        if spec.read_only and not _same(param, self._node.get_parameter(name)):
            return parameter_message(name, "is fixed after start-up; "
                                           f"restart the node with -p {name}:=<value>")
        return _check(spec, param)

    def _pre_set(self, params: list[Parameter]) -> list[Parameter]:
        out = []
        for param in params:
            if param.name in self._specs:
                param = _coerce(self._specs[param.name], param)
                reason = self._refusal(param)
                if reason is not None:
                    param = _Refused(param.name, reason)
            out.append(param)
        return out

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        self._local.pending = None
        mine = [param for param in params if param.name in self._specs]
        if not mine:
            return SetParametersResult(successful=True)
        values = self.values()
        reason = None
        for param in mine:
            reason = self._refusal(param)
            if reason is not None:
                break
            values[param.name] = _plain(param.value)
        if reason is None:
            try:
                pending = self._build(values)
            except ValueError as e:
                reason = _reason(e)
        if reason is not None:
            self._restore_descriptor_types(mine)
            return SetParametersResult(successful=False, reason=reason)
        self._local.pending = pending
        return SetParametersResult(successful=True)

    def _restore_descriptor_types(self, params: list[Parameter]) -> None:
        # With dynamic typing rclpy writes the offered value's type into the stored
        # descriptor before asking us; a refused value must not change what
        # `ros2 param describe` reports.
        for param in params:
            self._node.describe_parameter(param.name).type = self._node.get_parameter(param.name).type_.value

    def _post_set(self, params: list[Parameter]) -> None:
        config = getattr(self._local, "pending", None)
        if config is None or not any(param.name in self._specs for param in params):
            return
        self._local.pending = None
        self.config = config
        if self._apply is not None:
            self._apply(config)


_TYPES = frozenset(t.value for t in T)


def _unusable(p: ParameterMsg) -> str | None:
    """Why rclpy could not even read this rcl_interfaces/msg/Parameter, or None."""
    if p.value.type not in _TYPES:
        return parameter_message(p.name, f"has an unknown type {p.value.type} "
                                         f"(rcl_interfaces/msg/ParameterType defines 0 to {max(_TYPES)})")
    return None


def guard_parameter_services(node) -> None:
    """Make ``node``'s set_parameters services refuse, with a reason, what rclpy's own
    callbacks would raise on (a value whose type byte is no ParameterType: ``{type: 42}``),
    which would otherwise end the executor's spin, and the process with it."""
    for service in list(node.services):
        if service.srv_type is SetParameters:
            service.callback = _guarded_set(service.callback)
        elif service.srv_type is SetParametersAtomically:
            service.callback = _guarded_set_atomically(service.callback)


def _guarded_set(inner):
    def callback(request: SetParameters.Request, response: SetParameters.Response) -> SetParameters.Response:
        bad = {i: r for i, p in enumerate(request.parameters) if (r := _unusable(p)) is not None}
        if not bad:
            return inner(request, response)
        usable = [p for i, p in enumerate(request.parameters) if i not in bad]
        results = iter(inner(SetParameters.Request(parameters=usable), SetParameters.Response()).results)
        response.results = [SetParametersResult(successful=False, reason=bad[i]) if i in bad
                            else next(results) for i in range(len(request.parameters))]
        return response

    return callback


def _guarded_set_atomically(inner):
    def callback(request: SetParametersAtomically.Request,
                 response: SetParametersAtomically.Response) -> SetParametersAtomically.Response:
        for p in request.parameters:
            reason = _unusable(p)
            if reason is not None:
                response.result = SetParametersResult(successful=False, reason=reason)
                return response
        return inner(request, response)

    return callback


def exit_on_configuration_error(node_name: str, error: ConfigurationError) -> None:
    """Print the reason (no traceback) and exit with status 2."""
    print(f"[{node_name}] invalid configuration: {error}", file=sys.stderr)
    raise SystemExit(2)


def robot_specs(params: Any, joint_names: Sequence[str]) -> list[ParamSpec]:
    """The robot model's parameters (``masses``, ``lengths``, ``gravity``, ``joint_names``)
    with the defaults of ``params`` (an :class:`~twor_sim.model.dynamics.ArmParams`) and
    ``joint_names``."""
    return [
        ParamSpec("masses", [params.m1, params.m2],
                  "m1, m2: point masses at the ends of links 1 and 2 (kg), > 0"),
        ParamSpec("lengths", [params.l1, params.l2], "L1, L2: link lengths (m), > 0"),
        ParamSpec("gravity", params.g, "gravity (m/s^2) along -y of the base frame", range=(-1000.0, 1000.0)),
        ParamSpec("joint_names", list(joint_names), "names of the two joints in JointState"),
    ]


#: The robot model: the same parameters, in the same words and with the same defaults
#: (:data:`~twor_sim.defaults.DEFAULT_ARM`, :data:`~twor_sim.defaults.DEFAULT_JOINT_NAMES`) on every node;
#: config/twor_sim.yaml sets them once under ``/**``.
ROBOT_SPECS = robot_specs(DEFAULT_ARM, DEFAULT_JOINT_NAMES)


def arm_params_from(values: dict[str, Any]):
    """ArmParams from the ``masses``, ``lengths``, ``gravity`` parameter values;
    an :class:`~twor_sim.validation.InvalidValue` names the parameter."""
    from ..model.dynamics import ArmParams

    m1, m2 = real_pair("masses", values["masses"], positive=True)
    l1, l2 = real_pair("lengths", values["lengths"], positive=True)
    g = real_number("gravity", values["gravity"])
    return ArmParams(m1, m2, l1, l2, g)


def joint_names_from(values: dict[str, Any]) -> tuple[str, str]:
    """The ``joint_names`` parameter value as two distinct non-empty names."""
    return joint_name_pair("joint_names", values["joint_names"])
