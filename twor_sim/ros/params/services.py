"""A node's parameter services, made safe against requests rclpy itself cannot read.

:func:`guard_parameter_services` wraps ``set_parameters`` and ``set_parameters_atomically`` so that a
value whose type byte is no ``rcl_interfaces/msg/ParameterType`` is refused with a reason, instead of
raising in rclpy's callback (which would end the executor's spin, and the process with it).
"""

from __future__ import annotations

from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.parameter import Parameter

from ...validation import parameter_message

__all__ = ["guard_parameter_services"]

T = Parameter.Type

#: The type bytes of ``rcl_interfaces/msg/ParameterType``.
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
