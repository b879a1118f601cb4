"""The launch files' argument rules, written once (both launch files use them; ROS-free).

>>> as_bool("viewer", "True")
True
>>> as_bool("viewer", "yes")
Traceback (most recent call last):
...
ValueError: launch argument 'viewer' must be true or false (got 'yes')
"""

from __future__ import annotations

__all__ = ["BOOLS", "refuse", "as_bool"]

#: The values a boolean launch argument takes (any case).
BOOLS = ("true", "false")


def refuse(name: str, value: str, rule: str):
    """Refuse ``value`` of the launch argument ``name`` with a sentence naming it."""
    raise ValueError(f"launch argument '{name}' {rule} (got '{value}')")


def as_bool(name: str, value: str) -> bool:
    """``value`` of the boolean launch argument ``name`` (true / false, any case)."""
    if value.lower() not in BOOLS:
        refuse(name, value, "must be true or false")
    return value.lower() == "true"
