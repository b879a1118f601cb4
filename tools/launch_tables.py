"""The launch files' argument tables in docs/, read from the launch files (one source per fact).

ROS ``launch`` is not importable here (it is not on PyPI), so a launch file is read with
:mod:`ast`, not run: its arguments are the ``(name, default, description, choices)`` tuples its
``_arguments(...)`` returns (bound as ``generate_launch_description`` calls it), and any
``DeclareLaunchArgument("name", default_value=..., description=..., choices=...)`` call with a
literal name. The values are evaluated from the file and the twor_sim modules it imports
(strings, f-strings, names, ``list(...)``, subscripts); ``get_package_share_directory("pkg")``
stands for the share directory a user finds with ``ros2 pkg prefix --share pkg``, and a default
that cannot be worked out here is shown as the expression that computes it at launch.

The tables are written by ``python -m tools.param_tables`` with the parameter tables (see
there); this module only renders them.
"""

from __future__ import annotations

import ast
import os.path
import re
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

#: The launch files whose argument tables docs/ holds (each table's name: "<file name> arguments").
LAUNCH_FILES = ("launch/twor_sim.launch.py", "launch/twor_sim_ros2_control.launch.py")

HEADER = ("| launch argument | default | choices | description (`--show-args`) |\n"
          "|---|---|---|---|")


def share_directory(package: str) -> str:
    """What a launch file's ``get_package_share_directory(package)`` stands for in the tables."""
    return f"$(ros2 pkg prefix --share {package})"


#: A path in a package's share directory (as :func:`share_directory` writes it): (package, path).
_INSTALLED = re.compile(r"\$\(ros2 pkg prefix --share ([\w-]+)\)/(.+)")


@dataclass(frozen=True)
class Computed:
    """A default worked out only at launch: the expression's source text."""

    source: str


@dataclass(frozen=True)
class Argument:
    """One declared launch argument, as ``ros2 launch ... --show-args`` lists it."""

    name: str
    default: str | Computed | None  # None: no default (the argument must be given)
    description: str
    choices: tuple[str, ...] | None


def _assigned(stmt: ast.stmt) -> str | None:
    """The name a ``name = expr`` (or ``name: type = expr``) statement binds, else None."""
    if isinstance(stmt, ast.Assign) and len(stmt.targets) == 1 and isinstance(stmt.targets[0], ast.Name):
        return stmt.targets[0].id
    if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name) and stmt.value:
        return stmt.target.id
    return None


def _where(path: Path) -> str:
    return str(path.relative_to(REPO)) if path.is_relative_to(REPO) else str(path)


class Unresolved(Exception):
    """An expression this reader does not evaluate (a call it does not know, a name it cannot find)."""


class _Scope:
    """The names one Python file binds at its top level (assignments, imports from the twor_sim
    package), each evaluated on first use. ``scopes`` (path -> scope) is shared by the files of
    one read, so a file is parsed once per read and an edit is seen by the next."""

    def __init__(self, path: Path, scopes: dict[Path, _Scope]):
        self.path, self.scopes = path, scopes
        self.tree = ast.parse(path.read_text(), filename=str(path))
        self.bound: dict[str, ast.expr | tuple[Path, str]] = {}
        self.values: dict[str, object] = {}
        self.busy: set[str] = set()
        for stmt in self.tree.body:
            if _assigned(stmt):
                self.bound[_assigned(stmt)] = stmt.value
            elif isinstance(stmt, ast.ImportFrom) and (source := self._module(stmt)):
                for alias in stmt.names:
                    self.bound[alias.asname or alias.name] = (source, alias.name)

    def _module(self, stmt: ast.ImportFrom) -> Path | None:
        """The file of the twor_sim module ``stmt`` imports from, or None (another package)."""
        if stmt.level:  # from .x import y, inside twor_sim
            base = self.path.parents[stmt.level - 1]
        elif (stmt.module or "").split(".")[0] == "twor_sim":
            base = REPO
        else:
            return None
        base = base.joinpath(*(stmt.module or "").split(".")) if stmt.module else base
        source = base / "__init__.py" if base.is_dir() else base.with_suffix(".py")
        return source if source.is_file() and source.is_relative_to(REPO / "twor_sim") else None

    @staticmethod
    def of(path: Path, scopes: dict[Path, _Scope]) -> _Scope:
        path = path.resolve()
        if path not in scopes:
            scopes[path] = _Scope(path, scopes)
        return scopes[path]

    def lookup(self, name: str):
        if name in self.values:
            return self.values[name]
        if name not in self.bound or name in self.busy:
            raise Unresolved(f"the name {name!r}")
        where = self.bound[name]
        self.busy.add(name)
        try:
            if isinstance(where, tuple):  # from twor_sim.x import name
                value = _Scope.of(where[0], self.scopes).lookup(where[1])
            else:
                value = _evaluate(where, self, {})
        finally:
            self.busy.discard(name)
        self.values[name] = value
        return value


#: What the reader cannot evaluate: an expression it does not know, or one that fails.
_NOT_READ = (Unresolved, LookupError, TypeError, ValueError)


#: The calls the reader evaluates, by the name they are called by.
_CALLS = {
    "list": list, "tuple": tuple, "sorted": sorted, "str": str, "len": len,
    "os.path.join": os.path.join, "get_package_share_directory": share_directory,
}


def _dotted(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = _dotted(node.value)
        return base and f"{base}.{node.attr}"
    return None


def _evaluate(node: ast.expr, scope: _Scope, local: dict[str, object]):
    """The value of ``node`` in ``local`` (a function's names), then ``scope``; raises
    :class:`Unresolved` for what it does not evaluate."""
    def ev(n):
        return _evaluate(n, scope, local)

    def items(elts):
        out = []
        for e in elts:
            out.extend(ev(e.value) if isinstance(e, ast.Starred) else [ev(e)])
        return out

    match node:
        case ast.Constant(value=value):
            return value
        case ast.Name(id=name):
            return local[name] if name in local else scope.lookup(name)
        case ast.JoinedStr(values=parts):
            return "".join(ev(p) for p in parts)
        case ast.FormattedValue(value=value, conversion=conversion, format_spec=spec):
            v = ev(value)
            v = {-1: v, ord("s"): str(v), ord("r"): repr(v), ord("a"): ascii(v)}[conversion]
            return format(v, ev(spec) if spec else "")
        case ast.List(elts=elts):
            return items(elts)
        case ast.Tuple(elts=elts):
            return tuple(items(elts))
        case ast.Dict(keys=keys, values=values) if None not in keys:
            return {ev(k): ev(v) for k, v in zip(keys, values)}
        case ast.Subscript(value=value, slice=index) if not isinstance(index, ast.Slice):
            return ev(value)[ev(index)]
        case ast.BinOp(left=left, op=ast.Add(), right=right):
            return ev(left) + ev(right)
        case ast.Call(func=func, args=args, keywords=[]) if _dotted(func) in _CALLS:
            return _CALLS[_dotted(func)](*items(args))
    raise Unresolved(ast.unparse(node))


def _locals(function: ast.FunctionDef, before: ast.AST, scope: _Scope) -> dict[str, object]:
    """The names ``function`` assigns (simple ``name = expr`` statements of its body) before
    ``before``: their values, or :class:`Computed` for those known only at launch."""
    local: dict[str, object] = {}
    for stmt in function.body:
        if stmt.lineno >= before.lineno:
            break
        if _assigned(stmt):
            try:
                local[_assigned(stmt)] = _evaluate(stmt.value, scope, local)
            except _NOT_READ:  # known only at launch
                local[_assigned(stmt)] = Computed(ast.unparse(stmt.value))
    return local


def _functions(tree: ast.Module) -> dict[str, ast.FunctionDef]:
    return {s.name: s for s in tree.body if isinstance(s, ast.FunctionDef)}


def _default(node: ast.expr | None, scope: _Scope, local: dict[str, object]) -> str | Computed | None:
    if node is None or (isinstance(node, ast.Constant) and node.value is None):
        return None
    try:
        value = _evaluate(node, scope, local)
    except _NOT_READ:
        return Computed(ast.unparse(node))
    return value if isinstance(value, (str, Computed)) else Computed(ast.unparse(node))


def _argument(path: Path, line: int, name, default, description, choices) -> Argument:
    where = f"{_where(path)}:{line}"
    if not isinstance(description, str) or not description:
        raise ValueError(f"{where}: launch argument {name!r} has no description string")
    if choices is not None:
        if not all(isinstance(c, str) for c in choices):
            raise ValueError(f"{where}: launch argument {name!r}: its choices are not strings")
        choices = tuple(choices)
    return Argument(name, default, description, choices)


def _from_arguments_function(path: Path, scope: _Scope) -> list[Argument]:
    """The tuples ``_arguments(...)`` returns, its parameters bound as in the call
    ``generate_launch_description`` makes."""
    functions = _functions(scope.tree)
    if "_arguments" not in functions:
        return []
    make, entry = functions["_arguments"], functions.get("generate_launch_description")
    calls = [c for c in ast.walk(entry) if isinstance(c, ast.Call) and _dotted(c.func) == "_arguments"] \
        if entry else []
    if len(calls) != 1:
        raise ValueError(f"{_where(path)}: generate_launch_description calls _arguments "
                         f"{len(calls)} times (want once: the declared arguments)")
    call = calls[0]
    local = _locals(entry, call, scope)
    params = [a.arg for a in make.args.args]
    bound = {}
    for param, arg in zip(params, call.args):
        try:
            bound[param] = _evaluate(arg, scope, local)
        except _NOT_READ:
            bound[param] = Computed(ast.unparse(arg))
    returns = [s for s in make.body if isinstance(s, ast.Return)]
    if len(returns) != 1 or not isinstance(returns[0].value, ast.List):
        raise ValueError(f"{_where(path)}:{make.lineno}: _arguments must return one list "
                         "of (name, default, description, choices) tuples")
    out = []
    for row in returns[0].value.elts:
        if not (isinstance(row, ast.Tuple) and len(row.elts) == 4):
            raise ValueError(f"{_where(path)}:{row.lineno}: not a (name, default, "
                             "description, choices) tuple")
        name_node, default_node, text_node, choices_node = row.elts
        try:
            name, text, choices = (_evaluate(n, scope, bound) for n in (name_node, text_node, choices_node))
        except _NOT_READ as e:
            raise ValueError(f"{_where(path)}:{row.lineno}: cannot read {e}") from None
        out.append(_argument(path, row.lineno, name, _default(default_node, scope, bound), text, choices))
    return out


_DECLARE = ("DeclareLaunchArgument", "launch.actions.DeclareLaunchArgument")


def _from_declare_calls(path: Path, scope: _Scope) -> list[Argument]:
    """``DeclareLaunchArgument("name", ...)`` calls with a literal name, in the file's functions."""
    out = []
    for function in _functions(scope.tree).values():
        for call in ast.walk(function):
            declares = isinstance(call, ast.Call) and _dotted(call.func) in _DECLARE
            if not (declares and call.args and isinstance(call.args[0], ast.Constant)):
                continue
            local = _locals(function, call, scope)
            kw = {k.arg: k.value for k in call.keywords}
            try:
                text = _evaluate(kw["description"], scope, local) if "description" in kw else None
                choices = _evaluate(kw["choices"], scope, local) if "choices" in kw else None
            except _NOT_READ as e:
                raise ValueError(f"{_where(path)}:{call.lineno}: cannot read {e}") from None
            out.append(_argument(path, call.lineno, call.args[0].value,
                                 _default(kw.get("default_value"), scope, local), text, choices))
    return out


def arguments(launch_file: str | Path) -> list[Argument]:
    """Every argument ``launch_file`` declares, in its order (ValueError: one it cannot read)."""
    path = Path(launch_file)
    path = path if path.is_absolute() else REPO / path
    scope = _Scope.of(path, {})
    out = _from_arguments_function(path, scope) + _from_declare_calls(path, scope)
    if not out:
        raise ValueError(f"{_where(path)}: no launch arguments found (want _arguments() "
                         "returning (name, default, description, choices) tuples, or "
                         "DeclareLaunchArgument(\"name\", ...) calls)")
    names = [a.name for a in out]
    if len(set(names)) != len(names):
        raise ValueError(f"{_where(path)}: an argument declared twice: {names}")
    return out


def _cell(text: str) -> str:
    """Plain text in a table cell: ``|``, ``*`` (/**), ``~`` and ``<`` (<namespace>) taken literally."""
    return text.replace("\\", "\\\\").replace("|", "\\|").replace("*", "\\*").replace("~", "\\~") \
        .replace("<", "\\<")


def _code(text: str) -> str:
    return f"`{text}`" if text else "`''`"


def _default_cell(default: str | Computed | None) -> str:
    if default is None:
        return "(none: must be given)"
    if isinstance(default, Computed):
        return f"computed at launch: `{default.source}`"
    installed = _INSTALLED.fullmatch(default)
    if installed:
        return f"the installed `{installed[2]}` (in `ros2 pkg prefix --share {installed[1]}`)"
    return _code(default)


def table(launch_file: str) -> str:
    """The argument table of ``launch_file`` (a path under the repository)."""
    rows = [HEADER]
    for a in arguments(launch_file):
        choices = ", ".join(_code(c) for c in a.choices) if a.choices else ""
        rows.append(f"| `{a.name}` | {_default_cell(a.default)} | {choices} | {_cell(a.description)} |")
    return "\n".join(rows)


def table_name(launch_file: str) -> str:
    """The table's name in its markers: ``<file name> arguments``."""
    return f"{Path(launch_file).name} arguments"


#: Every launch table: its name in the markers -> the launch file it is read from.
TABLES = {table_name(f): f for f in LAUNCH_FILES}
