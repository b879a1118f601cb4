"""The house rules a machine can check: the project's lint rules (ruff.toml: pycodestyle,
pyflakes, isort, bugbear, pyupgrade; 110 columns) hold over the whole tree (ruff is pinned
in requirements-test.txt), and the core imports no ROS."""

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


def test_test_modules_have_unique_names():
    """test/ mirrors the package in folders without __init__.py, so pytest imports each test
    module by its file name: two files of one name in different folders break collection."""
    names = [f.name for f in (REPO / "test").rglob("*.py")]
    assert sorted({n for n in names if names.count(n) > 1}) == []
