"""A node's parameters bound to its core configuration: declared, validated as a whole, applied.

Every refusal is one sentence of ours naming the parameter. rclpy's own checks (type, range, read-only)
would answer first and in its words, so the parameters are declared with dynamic typing and without
rclpy's read-only flag, and :class:`ParameterBinding` checks type, range and "fixed after start-up"
itself; the descriptor still carries the description, range and constraints for ``ros2 param describe``.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter

from ...validation import InvalidValue, parameter_message
from .overrides import warn_unknown_overrides
from .services import guard_parameter_services
from .specs import ParamSpec, coerce, plain, refusal, same

__all__ = ["ConfigurationError", "ParameterBinding"]

T = Parameter.Type


class ConfigurationError(ValueError):
    """A node's parameters are invalid; the message is the sentence to show the user."""


def reason_of(error: ValueError) -> str:
    """The sentence refusing a configuration ``build`` raised ``error`` for: an
    :class:`~twor_sim.validation.InvalidValue` of the core (whose fields are named after
    the parameters) is phrased as a parameter's, any other error says it itself."""
    return error.as_parameter() if isinstance(error, InvalidValue) else str(error)


class _Refused(Parameter):
    """Stands in, between the pre-set and the on-set callback, for a value the binding
    has already refused: a string, so that rclpy's own descriptor checks (a range on a
    double) let it through to the on-set callback, which answers with ``reason``."""

    def __init__(self, name: str, reason: str) -> None:
        super().__init__(name, T.STRING, reason)
        self.reason = reason


class ParameterBinding:
    """Declares ``specs`` on ``node``, builds the configuration, keeps it valid.

    ``build(values: dict[name, value]) -> config`` raises ``ValueError`` (an
    :class:`~twor_sim.validation.InvalidValue`, or one whose message is the reason) for an
    invalid set; ``apply(config)`` is called with each accepted run-time configuration
    (a refused change is answered with the reason). Integer literals are accepted for
    doubles and ``[]`` for any list. The start-up configuration is :attr:`config`. Raises
    :class:`ConfigurationError` (one sentence naming the parameter) for invalid start-up
    values.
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
            param = coerce(spec, param)
            reason = refusal(spec, param)
            if reason is not None:
                raise ConfigurationError(reason)
            if not same(param, node.get_parameter(spec.name)):
                node.set_parameters([param])
            node.set_descriptor(spec.name, spec.descriptor())
        try:
            self.config = build(self.values())
        except ValueError as e:
            raise ConfigurationError(reason_of(e)) from None
        node.add_pre_set_parameters_callback(self._pre_set)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)
        guard_parameter_services(node)
        warn_unknown_overrides(node)  # a misspelled -p is otherwise ignored without a word

    def values(self) -> dict[str, Any]:
        """The current value of every parameter of the binding, as plain Python."""
        return {name: plain(self._node.get_parameter(name).value) for name in self._specs}

    # Run-time changes: coerce and check each → validate as a whole → apply.
    def _refusal(self, param: Parameter) -> str | None:
        """Why a run-time change of one of our parameters is refused on its own, or None."""
        name = param.name
        spec = self._specs[name]
        if isinstance(param, _Refused):
            return param.reason
        if param.type_ == T.NOT_SET:
            return parameter_message(name, "cannot be unset or deleted")
        if spec.read_only and not same(param, self._node.get_parameter(name)):
            return parameter_message(name, "is fixed after start-up; "
                                           f"restart the node with -p {name}:=<value>")
        return refusal(spec, param)

    def _pre_set(self, params: list[Parameter]) -> list[Parameter]:
        out = []
        for param in params:
            if param.name in self._specs:
                param = coerce(self._specs[param.name], param)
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
            values[param.name] = plain(param.value)
        if reason is None:
            try:
                pending = self._build(values)
            except ValueError as e:
                reason = reason_of(e)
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
