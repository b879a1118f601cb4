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
TOP_LEVEL_CORE = ("validation", "stamps", "defaults", "names", "cli", "urdf", "launch_args")
#: The shared basics: the folders import them, so they import nothing of the folders (data
#: flows down; ``cli`` and ``urdf`` are entry points over the folders, not basics).
BASICS = ("validation", "stamps", "defaults", "names", "launch_args")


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
