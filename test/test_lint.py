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


CORE = ["dynamics", "integrators", "simulation", "pacing", "physics_thread", "control", "trajectory",
        "validation", "health", "stamps", "defaults", "urdf", "cli", "kinematics", "view", "plotting"]


def test_the_core_imports_no_ros():
    """The README's architecture: these modules are the ROS-free core."""
    code = ("import sys; " + "; ".join(f"import twor_sim.{m}" for m in CORE) +
            "; print(sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rcl_interfaces')))")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60,
                         check=True)
    assert out.stdout.strip() == "[]"
