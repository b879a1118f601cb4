"""The tables of docs/ that are generated (one source per fact): the nodes' parameter tables,
rendered from their parameter specs, and the launch files' argument tables, rendered from
twor_sim/launch_args.py (tools/launch_tables.py).

    python -m tools.param_tables          rewrite every table between its markers
    python -m tools.param_tables --check  exit 1, naming the tables, if a page differs from its source

Each table sits in one page of docs/ between ``<!-- BEGIN generated: NAME -->`` and
``<!-- END generated: NAME -->``; what is outside the markers is left alone. test/test_docs.py
runs the check.
"""

from __future__ import annotations

import argparse
import importlib
import math
import re
import sys
from collections.abc import Callable
from pathlib import Path

from . import launch_tables

# Where the specs live: one line per module (a module moved is a one-line change here).
SPEC_MODULES = {
    "robot": "twor_sim.ros.params.robot",  # ROBOT_SPECS, shared by every node
    "simulator": "twor_sim.ros.params.simulator",  # SPECS, IMPERFECTIONS
    "gravity_compensation": "twor_sim.ros.params.controllers",  # GRAVITY_COMPENSATION_SPECS
    "computed_torque": "twor_sim.ros.params.controllers",  # COMPUTED_TORQUE_SPECS
    "fleet": "twor_sim.ros.params.fleet",  # SPECS
    "viewer": "twor_sim.ros.params.viewer",  # SPECS
}

REPO = Path(__file__).resolve().parent.parent
DOCS = REPO / "docs"
COMMAND = "python -m tools.param_tables"
HEADER = ("| name | type | default | range | run time | description (`ros2 param describe`) |\n"
          "|---|---|---|---|---|---|")


def _module(key: str):
    return importlib.import_module(SPEC_MODULES[key])


def _number(x: float) -> str:
    """A bound as written in the tables: 1e6 rather than 1000000 or 1e+06; 0.1, 3600, -1000."""
    if math.isinf(x):
        return ".inf" if x > 0 else "-.inf"
    if x != 0 and (abs(x) >= 1e5 or abs(x) < 1e-3):
        return re.sub(r"e\+?(-?)0*(\d)", r"e\1\2", f"{x:g}")
    return f"{x:g}"


def _value(value) -> str:
    """A default as one writes it in a parameter file: [1.0, 1.0], .inf, false, rk4."""
    if isinstance(value, list):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and math.isinf(value):
        return _number(value)
    if isinstance(value, (int, float)):
        return repr(value)
    return str(value)


def _type(spec) -> str:
    from rclpy.parameter import Parameter

    t = Parameter.Type
    scalar = {t.BOOL: "bool", t.INTEGER: "int", t.DOUBLE: "double", t.STRING: "string"}
    array = {t.BOOL_ARRAY: "bool", t.INTEGER_ARRAY: "int", t.DOUBLE_ARRAY: "double", t.STRING_ARRAY: "string"}
    kind = spec.param_type
    if kind in scalar:
        return scalar[kind]
    return f"{array[kind]}[{len(spec.default) or ''}]"


def _cell(text: str) -> str:
    """Plain text in a table cell: ``|``, ``*`` (N*m) and ``~`` taken literally."""
    return re.sub(r"([\\|*~])", r"\\\1", text)


def _row(spec) -> str:
    span = "" if spec.range is None else f"{_number(spec.range[0])} … {_number(spec.range[1])}"
    return (f"| `{spec.name}` | {_type(spec)} | {_value(spec.default)} | {span} | "
            f"{'no' if spec.read_only else 'yes'} | {_cell(spec.description)} |")


def _table(specs, *, shared_model: bool = True) -> str:
    """The rows of ``specs``; with ``shared_model`` the robot model's four (the simulator's,
    unchanged) as one row."""
    robot = list(_module("robot").ROBOT_SPECS)
    rows = [HEADER]
    if shared_model and specs[:len(robot)] == robot:
        names = ", ".join(f"`{s.name}`" for s in robot)
        rows.append(f"| {names} | as the simulator | as the simulator | as the simulator | "
                    f"{'no' if any(s.read_only for s in robot) else 'yes'} | the robot model |")
        specs = specs[len(robot):]
    rows += [_row(s) for s in specs]
    return "\n".join(rows)


def _simulator(imperfections: bool) -> str:
    sim = _module("simulator")
    specs = [s for s in sim.SPECS if (s.name in sim.IMPERFECTIONS) == imperfections]
    return _table(specs, shared_model=False)


#: Every node's parameter table: its name in the markers, and how it is rendered.
PARAMETER_TABLES: dict[str, Callable[[], str]] = {
    "simulator parameters": lambda: _simulator(imperfections=False),
    "simulator imperfection parameters": lambda: _simulator(imperfections=True),
    "gravity_compensation parameters":
        lambda: _table(_module("gravity_compensation").GRAVITY_COMPENSATION_SPECS),
    "computed_torque parameters": lambda: _table(_module("computed_torque").COMPUTED_TORQUE_SPECS),
    "fleet parameters": lambda: _table(_module("fleet").SPECS),
    "viewer parameters": lambda: _table(_module("viewer").SPECS),
}

#: Every generated table: the parameter tables, then each launch file's argument table.
TABLES: dict[str, Callable[[], str]] = PARAMETER_TABLES | {
    name: (lambda f=f: launch_tables.table(f)) for name, f in launch_tables.TABLES.items()}

#: What each table is generated from, as its drift message names it.
SOURCES = {name: "the parameter specs" for name in PARAMETER_TABLES} | {
    name: f"twor_sim/launch_args.py's {launch_tables.LAUNCH_FILES[f]} (the arguments of {f})"
    for name, f in launch_tables.TABLES.items()}


def _pattern(name: str) -> re.Pattern:
    return re.compile(rf"(<!-- BEGIN generated: {re.escape(name)} -->\n)(.*?)(<!-- END generated: "
                      rf"{re.escape(name)} -->)", re.S)


def render(pages: dict[Path, str], names=None) -> tuple[dict[Path, str], list[str]]:
    """``pages`` (path → text) with every table (or those ``names``) rewritten, and the problems:
    a table not found, in more than one place or not rendered, and each table whose text
    differed from its source."""
    out, problems = dict(pages), []
    for name in TABLES if names is None else names:
        found = [(p, m) for p, text in out.items() for m in _pattern(name).finditer(text)]
        if len(found) != 1:
            problems.append(f"table {name!r}: {len(found)} places in docs/ (want exactly one pair of "
                            f"'<!-- BEGIN generated: {name} -->' / '<!-- END generated: {name} -->')")
            continue
        try:
            table = TABLES[name]() + "\n"
        except ValueError as e:  # a launch file the reader cannot read
            problems.append(f"table {name!r}: not rendered: {e}")
            continue
        page, match = found[0]
        if match[2] != table:
            problems.append(f"{page.relative_to(REPO)}: the table {name!r} differs from {SOURCES[name]}")
            out[page] = out[page][:match.start(2)] + table + out[page][match.end(2):]
    return out, problems


def drift(names=None) -> list[str]:
    """What differs between docs/ and the sources (every table, or those ``names``), one line
    each; empty when up to date."""
    return render({p: p.read_text() for p in sorted(DOCS.glob("*.md"))}, names)[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 if a page differs")
    args = parser.parse_args(argv)
    if args.check:
        problems = drift()
        for line in problems:
            print(line, file=sys.stderr)
        if problems:
            print(f"run `{COMMAND}` to rewrite the tables", file=sys.stderr)
        return 1 if problems else 0
    pages = {p: p.read_text() for p in sorted(DOCS.glob("*.md"))}
    new, problems = render(pages)
    for p in pages:
        if new[p] != pages[p]:
            p.write_text(new[p])
            print(f"wrote {p.relative_to(REPO)}")
    missing = [line for line in problems if line.startswith("table ")]
    for line in missing:
        print(line, file=sys.stderr)
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
