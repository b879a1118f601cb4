"""The project's lint rules (ruff.toml: pycodestyle, pyflakes, isort, bugbear, pyupgrade;
110 columns) hold over the whole tree. ruff is pinned in requirements-test.txt."""

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def test_ruff_finds_nothing():
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise",
                          "."], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, f"`ruff check .` (`--fix` mends some):\n{out.stdout}{out.stderr}"
