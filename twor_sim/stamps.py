"""Stamps ↔ integer nanoseconds, written once: the only place simulated time (integer ns
everywhere) is split into, or joined from, a message's (sec, nanosec). No ROS import: any
object with ``sec`` and ``nanosec`` will do.

>>> from types import SimpleNamespace
>>> stamp_to_ns(SimpleNamespace(sec=2, nanosec=500_000_000))
2500000000
>>> ns_to_sec_nanosec(2_500_000_000)
(2, 500000000)
>>> stamp_to_sec(SimpleNamespace(sec=1, nanosec=250_000_000))
1.25
"""

from __future__ import annotations

from typing import Any

__all__ = ["NS_PER_SEC", "stamp_to_ns", "stamp_to_sec", "ns_to_sec_nanosec"]

#: Nanoseconds per second.
NS_PER_SEC = 1_000_000_000


def stamp_to_ns(stamp: Any) -> int:
    """``stamp.sec · 10⁹ + stamp.nanosec``, exactly (an int).

    >>> from types import SimpleNamespace
    >>> stamp_to_ns(SimpleNamespace(sec=0, nanosec=1))
    1
    """
    return stamp.sec * NS_PER_SEC + stamp.nanosec


def stamp_to_sec(stamp: Any) -> float:
    """The stamp in seconds, as a float (for display and arithmetic; compare stamps with
    :func:`stamp_to_ns`)."""
    return stamp_to_ns(stamp) * 1e-9


def ns_to_sec_nanosec(ns: int) -> tuple[int, int]:
    """(sec, nanosec) of ``ns`` nanoseconds, nanosec in [0, 10⁹) (as builtin_interfaces/Time
    wants it; negative times floor, so that sec · 10⁹ + nanosec == ns still).

    >>> ns_to_sec_nanosec(999_999_999), ns_to_sec_nanosec(-1)
    ((0, 999999999), (-1, 999999999))
    """
    return divmod(ns, NS_PER_SEC)
