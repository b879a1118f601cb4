"""The validation rules of twor_sim, each written once: the core and the ROS shells call these.

Each check returns the value normalised (floats, tuples) or raises. A named value's check
raises :class:`InvalidValue` (a ``ValueError``): ``str(error)`` is ``"<field> <problem>"``,
:meth:`InvalidValue.as_parameter` ``"parameter '<field>' <problem>"``.

>>> real_pair("damping", [0.5, -1.0], nonnegative=True)
Traceback (most recent call last):
...
twor_sim.validation.InvalidValue: damping must be >= 0 (got [0.5, -1.0])
>>> try:
...     real_pair("kp", [1.0])
... except InvalidValue as e:
...     print(e.field, "|", e.problem, "|", e.as_parameter())
kp | must have exactly 2 values (got 1: [1.0]) | parameter 'kp' must have exactly 2 values (got 1: [1.0])
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Collection
from typing import Any

from .stamps import NS_PER_SEC

__all__ = ["InvalidValue", "parameter_message", "is_real", "is_sequence", "real_number", "one_of",
           "real_pair", "torque_pair", "joint_name_pair", "shown_number", "shown_pair", "shown_seconds"]

Pair = tuple[float, float]


def shown_number(x: float) -> str:
    """A number in a refusal or fault sentence: six significant digits.

    >>> shown_number(1000.0), shown_number(1e-7)
    ('1000', '1e-07')
    """
    return format(x, ".6g")


def shown_pair(a: float, b: float) -> str:
    """Two numbers as ``[a, b]``, each as :func:`shown_number` shows it.

    >>> shown_pair(1.0, 0.25)
    '[1, 0.25]'
    """
    return f"[{shown_number(a)}, {shown_number(b)}]"


def shown_seconds(ns: int) -> str:
    """A time of integer nanoseconds in a refusal sentence: seconds, as :func:`shown_number`
    shows them.

    >>> shown_seconds(1_500_000_000)
    '1.5 s'
    """
    return f"{shown_number(ns / NS_PER_SEC)} s"


def parameter_message(name: str, problem: str) -> str:
    """The sentence that refuses a value of ROS parameter ``name``.

    >>> parameter_message("gravity", "must be a double (got the string 'down')")
    "parameter 'gravity' must be a double (got the string 'down')"
    """
    return f"parameter '{name}' {problem}"


class InvalidValue(ValueError):
    """A value that breaks a rule: :attr:`field` names it, :attr:`problem` says what is
    wrong (``"must be ... (got ...)"``). ``str`` is ``"<field> <problem>"``.

    >>> e = InvalidValue("physics_rate", "must be finite and > 0 (got 0.0)")
    >>> print(e)
    physics_rate must be finite and > 0 (got 0.0)
    >>> print(e.as_parameter())
    parameter 'physics_rate' must be finite and > 0 (got 0.0)
    """

    def __init__(self, field: str, problem: str) -> None:
        super().__init__(field, problem)
        self.field = field
        self.problem = problem

    def __str__(self) -> str:
        return f"{self.field} {self.problem}"

    def as_parameter(self) -> str:
        """The same problem phrased for the ROS parameter of the same name."""
        return parameter_message(self.field, self.problem)


ErrorType = Callable[[str, str], Exception]


def is_real(x: Any) -> bool:
    """A real number, and not a bool (nor a string that ``float()`` would parse).

    >>> is_real(1), is_real(2.5), is_real(True), is_real("1.0")
    (True, True, False, False)
    """
    return isinstance(x, numbers.Real) and not isinstance(x, bool) and type(x).__name__ != "bool_"


def is_sequence(x: Any) -> bool:
    """Indexable with a length, and not a string, bytes or a dict (lists, tuples, arrays).

    >>> is_sequence((1, 2)), is_sequence("12"), is_sequence(None)
    (True, False, False)
    """
    return not isinstance(x, (str, bytes, dict)) and hasattr(x, "__len__") and hasattr(x, "__getitem__")


def real_number(field: str, value: Any, *, minimum: float | None = None, strict: bool = False,
                hint: str = "", error: ErrorType = InvalidValue) -> float:
    """``value`` as a float: a real number (not a bool or string), finite, and with a
    ``minimum`` ``>= minimum`` (``> minimum`` if ``strict``). ``hint`` is added to the
    problem after a semicolon. Raises ``error(field, problem)``.

    >>> real_number("command_timeout", 0)
    0.0
    >>> real_number("physics_rate", 0.0, minimum=0.0, strict=True)
    Traceback (most recent call last):
    ...
    twor_sim.validation.InvalidValue: physics_rate must be finite and > 0 (got 0.0)
    """
    if not is_real(value):
        raise error(field, f"must be a number (got {value!r})")
    x = float(value)
    ok = math.isfinite(x)
    rule = "finite"
    if minimum is not None:
        ok = ok and (x > minimum if strict else x >= minimum)
        rule += f" and {'>' if strict else '>='} {minimum:g}"
    if not ok:
        raise error(field, f"must be {rule} (got {value})" + (f"; {hint}" if hint else ""))
    return x


def real_pair(field: str, values: Any, *, positive: bool = False, nonnegative: bool = False,
              allow_inf: bool = False, error: ErrorType = InvalidValue) -> Pair:
    """``values`` as two floats: a list (tuple, array) of exactly two real numbers (not
    bools or strings), finite (NaN never; ±inf only with ``allow_inf``), each ``> 0`` with
    ``positive``, ``>= 0`` with ``nonnegative``. The values are checked in order, each
    for finiteness and then sign. Raises ``error(field, problem)``.

    >>> real_pair("effort_limits", [5, float("inf")], positive=True, allow_inf=True)
    (5.0, inf)
    >>> real_pair("initial_positions", "12")
    Traceback (most recent call last):
    ...
    twor_sim.validation.InvalidValue: initial_positions must be a list of two numbers (got '12')
    """
    if not is_sequence(values) or not all(is_real(x) for x in values):
        raise error(field, f"must be a list of two numbers (got {values!r})")
    floats = [float(x) for x in values]
    if len(floats) != 2:
        raise error(field, f"must have exactly 2 values (got {len(floats)}: {floats})")
    for x in floats:
        if math.isnan(x) or (math.isinf(x) and not allow_inf):
            raise error(field, f"must be finite (got {floats})")
        if positive and not x > 0.0:
            raise error(field, f"must be > 0 (got {floats})")
        if nonnegative and not x >= 0.0:
            raise error(field, f"must be >= 0 (got {floats})")
    return floats[0], floats[1]


def one_of(field: str, value: Any, choices: Collection[str], *, error: ErrorType = InvalidValue) -> str:
    """``value`` if it is one of ``choices`` (names, such as the integrators'), else
    ``error(field, problem)`` listing them.

    >>> one_of("integrator", "rk4", ("rk4", "symplectic_euler"))
    'rk4'
    >>> one_of("integrator", "euler", ("rk4", "symplectic_euler"))
    Traceback (most recent call last):
    ...
    twor_sim.validation.InvalidValue: integrator must be one of rk4, symplectic_euler (got 'euler')
    """
    if not isinstance(value, str) or value not in choices:
        raise error(field, f"must be one of {', '.join(choices)} (got {value!r})")
    return value


def torque_pair(values: Any, *, what: str, error: Callable[[str], Exception]) -> Pair:
    """A torque vector [τ1, τ2] (N·m): exactly two finite real numbers, as floats.

    The one rule for every torque a node receives (the simulator's commands, the
    controller's feed-forward). ``what`` names it in the message ("command",
    "feed-forward"); ``error(message)`` is what is raised.

    >>> torque_pair((1, -2.5), what="command", error=ValueError)
    (1.0, -2.5)
    >>> torque_pair([1.0], what="feed-forward", error=ValueError)
    Traceback (most recent call last):
    ...
    ValueError: feed-forward must have 2 torques [tau1, tau2], got 1
    """
    if not is_sequence(values):
        raise error(f"{what} must be a list of 2 torques (got {values!r})")
    n = len(values)
    if n != 2:
        raise error(f"{what} must have 2 torques [tau1, tau2], got {n}")
    if not (is_real(values[0]) and is_real(values[1])):
        raise error(f"{what} torques must be numbers (got {list(values)!r})")
    tau1, tau2 = float(values[0]), float(values[1])
    if not (math.isfinite(tau1) and math.isfinite(tau2)):
        raise error(f"{what} torques must be finite (got [{tau1}, {tau2}])")
    return tau1, tau2


def joint_name_pair(field: str, names: Any, *, error: ErrorType = InvalidValue) -> tuple[str, str]:
    """Two distinct non-empty joint names (a list or tuple of two strings).

    >>> joint_name_pair("joint_names", ["shoulder", "elbow"])
    ('shoulder', 'elbow')
    >>> joint_name_pair("joint_names", ["j", "j"])
    Traceback (most recent call last):
    ...
    twor_sim.validation.InvalidValue: joint_names must be 2 distinct non-empty names (got ['j', 'j'])
    """
    if not is_sequence(names):
        raise error(field, f"must be 2 distinct non-empty names (got {names!r})")
    if len(names) != 2 or not all(isinstance(name, str) and name for name in names) or names[0] == names[1]:
        raise error(field, f"must be 2 distinct non-empty names (got {list(names)})")
    return names[0], names[1]
