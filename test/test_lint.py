"""The house rules a machine can check: the project's lint rules (ruff.toml: pycodestyle,
pyflakes, isort, bugbear, pyupgrade; 110 columns) hold over the whole tree (ruff is pinned
in requirements-test.txt), and the core imports no ROS."""

import ast
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def test_ruff_finds_nothing():
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise",
                          "."], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, f"`ruff check .` (`--fix` mends some):\n{out.stdout}{out.stderr}"


# The ROS-free core is a rule about folders: every module below these (and the shared basics
# at the package's top level) imports without rclpy.
CORE_FOLDERS = ("model", "sim", "control", "view")
TOP_LEVEL_CORE = ("validation", "stamps", "defaults", "names", "cli", "urdf", "launch_args", "discovery")
#: The shared basics: the folders import them, so they import nothing of the folders (data
#: flows down; ``cli`` and ``urdf`` are entry points over the folders, not basics).
BASICS = ("validation", "stamps", "defaults", "names", "launch_args", "discovery")


def core_modules() -> list[str]:
    pkg = REPO / "twor_sim"
    mods = [f"twor_sim.{m}" for m in TOP_LEVEL_CORE]
    for folder in CORE_FOLDERS:
        for f in sorted((pkg / folder).rglob("*.py")):
            rel = f.relative_to(pkg).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            mods.append("twor_sim." + ".".join(parts))
    return mods


def test_the_core_imports_no_ros():
    """model/, sim/, control/, view/ and the shared basics are the ROS-free core."""
    mods = core_modules()
    assert len(mods) > len(TOP_LEVEL_CORE) + len(CORE_FOLDERS)
    code = ("import sys; " + "; ".join(f"import {m}" for m in mods) +
            "; print(sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rcl_interfaces')))")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60,
                         check=True)
    assert out.stdout.strip() == "[]"


def _folder_imported(node, folders) -> str | None:
    """The package folder an import statement of a top-level module reaches into, or None."""
    if isinstance(node, ast.ImportFrom) and node.level == 1:  # from .x import y, from . import x
        names = [node.module.split(".")[0]] if node.module else [a.name for a in node.names]
    elif isinstance(node, ast.ImportFrom) and node.level == 0:  # from twor_sim.x import y
        parts = (node.module or "").split(".")
        names = parts[1:2] if parts[0] == "twor_sim" else []
    elif isinstance(node, ast.Import):  # import twor_sim.x
        names = [a.name.split(".")[1] for a in node.names if a.name.startswith("twor_sim.")]
    else:
        return None
    return next((n for n in names if n in folders), None)


def test_the_basics_import_nothing_from_the_folders():
    """The top-level basics sit below every folder: importing one of the folders from them
    would run up the layers."""
    pkg = REPO / "twor_sim"
    folders = {p.name for p in pkg.iterdir() if (p / "__init__.py").exists()}
    assert folders >= {"model", "sim", "control", "view", "ros", "testing"}
    upward = []
    for name in BASICS:
        path = pkg / f"{name}.py"
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            folder = _folder_imported(node, folders)
            if folder is not None:
                upward.append(f"twor_sim/{name}.py:{node.lineno} imports from {folder}/")
    assert upward == []


def test_test_modules_have_unique_names():
    """test/ mirrors the package in folders without __init__.py, so pytest imports each test
    module by its file name: two files of one name in different folders break collection."""
    names = [f.name for f in (REPO / "test").rglob("*.py")]
    assert sorted({n for n in names if names.count(n) > 1}) == []


#: The private attributes of other objects the package reads anyway, each for its reason.
PRIVATE_ALLOWED = {
    # the standard library's way to end a process at once, skipping clean-up (a second signal)
    "os._exit",
    # rclpy keeps the overrides a node was given only there: no public listing of them
    # (twor_sim/ros/params/overrides.py: a misspelled -p name is otherwise ignored silently)
    "node._parameter_overrides",
    # rclpy's list of a node's subscriptions, the one every executor reads: the EventsExecutor
    # ignores callback groups, so a subscription thread's subscriptions are kept out of it
    # (twor_sim/ros/process/subscription_thread.py); rclpy has no public way to do that
    "node._subscriptions",
}


def _private(name) -> bool:
    return isinstance(name, str) and name.startswith("_") and not name.startswith("__")


def _imported_module(path: Path, node: ast.ImportFrom, name: str) -> bool:
    """Whether ``from ... import name`` in ``path`` imports a module of the package (a private
    module is the package's own business, not another object's attribute)."""
    if node.level == 0:
        parts = (node.module or "").split(".")
        if parts[0] != "twor_sim":
            return False
        base = REPO.joinpath(*parts)
    else:
        base = path.parent
        for _ in range(node.level - 1):
            base = base.parent
        if node.module:
            base = base.joinpath(*node.module.split("."))
    return (base / f"{name}.py").exists() or (base / name / "__init__.py").exists()


def private_accesses(path: Path) -> list[str]:
    """Each ``x._name`` of ``path`` whose ``x`` is not ``self`` or ``cls`` (an attribute,
    ``getattr(x, "_name", ...)`` and its kin, or ``from m import _name`` of what is no module),
    as ``file:line: x._name``, unless :data:`PRIVATE_ALLOWED`."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        owner, names = None, []
        if isinstance(node, ast.Attribute) and _private(node.attr):
            owner, names = node.value, [node.attr]
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and len(node.args) >= 2
              and node.func.id in ("getattr", "hasattr", "setattr", "delattr")
              and isinstance(node.args[1], ast.Constant) and _private(node.args[1].value)):
            owner, names = node.args[0], [node.args[1].value]
        elif isinstance(node, ast.ImportFrom):
            names = [a.name for a in node.names
                     if _private(a.name) and not _imported_module(path, node, a.name)]
        if not names or isinstance(owner, ast.Name) and owner.id in ("self", "cls"):
            continue
        if owner is not None:
            where = ast.unparse(owner) + "."
        else:  # from m import _name: m._name
            where = "." * node.level + (f"{node.module}." if node.module else "")
        found += [(node.lineno, f"{path.relative_to(REPO)}:{node.lineno}: {where}{name}") for name in names
                  if where + name not in PRIVATE_ALLOWED]
    return [line for _, line in sorted(found)]


def test_no_module_reads_another_objects_private_attributes():
    """A leading underscore is private to its object, class or module: the package reads
    another's only through public names (a property, a public function), but for
    :data:`PRIVATE_ALLOWED`."""
    modules = sorted((REPO / "twor_sim").rglob("*.py"))
    assert len(modules) > 50
    found = [line for path in modules for line in private_accesses(path)]
    assert found == [], "private attributes of other objects read:\n" + "\n".join(found)
