"""Warn about parameter overrides that name no parameter of the node (a misspelling), which
rclpy drops without a word.

Each node warns once per such override from the command line (``-p name:=value``,
``-p node:name:=value``) or from a parameter-file section keyed to it (``simulator:``,
``/**/simulator:``, ``/arm0/simulator:``, ...), with the nearest declared name. ``/**``
sections stay quiet: they feed every node, each of which uses some of them.
"""

from __future__ import annotations

import difflib
import functools
import os
import re
import sys
from collections.abc import Sequence

__all__ = ["override_sources", "unknown_overrides", "warn_unknown_overrides"]


def _ros_args(args: Sequence[str]) -> list[str]:
    """The arguments inside ``--ros-args ... [--]`` sections."""
    out, inside = [], False
    for a in args:
        if a == "--ros-args":
            inside = True
        elif a == "--" and inside:
            inside = False
        elif inside:
            out.append(a)
    return out


def _key_matches(key: str, fqn: str) -> bool:
    """Whether a parameter-file section key (``/**/simulator``, ``simulator``, ``/*/sim*``...)
    names the node of fully qualified name ``fqn``."""
    tokens = [t for t in (key if key.startswith("/") else "/" + key).split("/") if t]
    pattern = ""
    for t in tokens:
        if t == "**":
            pattern += "(/[^/]+)*"
        else:
            pattern += "/" + "[^/]*".join(re.escape(part) for part in t.split("*"))
    return re.fullmatch(pattern or "/", fqn) is not None


def _flatten(params: dict, prefix: str = "") -> list[str]:
    names = []
    for k, v in params.items():
        name = f"{prefix}{k}"
        names += _flatten(v, name + ".") if isinstance(v, dict) else [name]
    return names


def _params_file(path: str):
    """The parameter file at ``path``, parsed once per version of it (a fleet's nodes all
    read the same files: one YAML parse, not one per node)."""
    st = os.stat(path)
    return _parsed(path, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=16)
def _parsed(path: str, mtime_ns: int, size: int):
    import yaml

    with open(path, encoding="utf-8") as f:
        return yaml.safe_load(f) or {}


def override_sources(args: Sequence[str], fqn: str) -> tuple[set[str], set[str]]:
    """(names given for this node on the command line or in a section keyed to it, names
    given in ``/**`` sections) for the node ``fqn``. Unreadable files are skipped (rcl has
    refused them already)."""
    node_name = fqn.rsplit("/", 1)[-1]
    loud, shared = set(), set()
    ros = _ros_args(args)
    for flag, value in zip(ros, ros[1:]):
        if flag in ("-p", "--param") and ":=" in value:
            name = value.split(":=", 1)[0]
            target, _, name = name.rpartition(":")
            if not target or target == node_name or _key_matches(target, fqn):
                loud.add(name)
        elif flag == "--params-file":
            try:
                doc = _params_file(value)
            except (OSError, ValueError, ImportError):
                continue
            if not isinstance(doc, dict):
                continue
            for key, section in doc.items():
                params = section.get("ros__parameters") if isinstance(section, dict) else None
                if not isinstance(params, dict):
                    continue
                if key == "/**":
                    shared.update(_flatten(params))
                elif _key_matches(str(key), fqn):
                    loud.update(_flatten(params))
    return loud, shared


def unknown_overrides(node, args: Sequence[str] | None = None) -> list[tuple[str, str | None]]:
    """(override name, nearest declared name or None) for each override of ``node`` that
    names none of its declared parameters and came from the command line or a
    parameter-file section keyed to it (not ``/**``), in name order. Which source each came
    from is read off ``args`` (default ``sys.argv``) as rcl parsed them."""
    # rclpy keeps the overrides a node was given only in this private dict: it has no public
    # listing of them (get_parameters_by_prefix and has_parameter see declared parameters only).
    overrides = getattr(node, "_parameter_overrides", None) or {}  # noqa: SLF001
    declared = sorted(node.get_parameters_by_prefix(""))  # "": every declared parameter
    stray = [name for name in overrides if not node.has_parameter(name)]
    if not stray:
        return []
    loud, _ = override_sources(sys.argv if args is None else args, node.get_fully_qualified_name())
    out = []
    for name in sorted(stray):
        if name in loud:
            nearest = difflib.get_close_matches(name, declared, n=1, cutoff=0.0)
            out.append((name, nearest[0] if nearest else None))
    return out


def warn_unknown_overrides(node, args: Sequence[str] | None = None) -> list[str]:
    """Log one warning per :func:`unknown_overrides`; returns the lines logged."""
    lines = []
    for name, nearest in unknown_overrides(node, args):
        hint = f"; did you mean '{nearest}'?" if nearest else ""
        lines.append(f"parameter '{name}' is set but is no parameter of this node "
                     f"({node.get_fully_qualified_name()}): ignored{hint}")
        node.get_logger().warning(lines[-1])
    return lines
