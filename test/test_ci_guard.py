"""test/ci_guard.py: under CI=true a skip is a failure (at collection and at run time),
except one that says where the test runs; without CI=true a skip stays a skip. In a pytest
of its own (a subprocess), on a file of such tests."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent

TESTS = '''
import pytest
from ci_guard import honest_skip

def test_a_missing_module():
    pytest.importorskip("no_such_module_twor_sim_ci_guard")

@pytest.fixture
def needs_a_tool():
    pytest.skip("the `frobnicate` tool is not installed")

def test_a_missing_tool(needs_a_tool):
    pass

@pytest.mark.skipif(True, reason="no numba")
def test_a_skipif_mark():
    pass

def test_tested_elsewhere():
    honest_skip("runs under the ROS overlay's python: test_the_standard_under_the_ros_overlay")

@pytest.mark.xfail(reason="known")
def test_an_xfail():
    assert False

def test_passes():
    pass
'''
MODULE = '''
import pytest
pytest.importorskip("no_such_module_twor_sim_ci_guard")

def test_never_collected():
    pass
'''


@pytest.mark.parametrize("ci", [True, False], ids=["CI=true", "no CI"])
def test_a_skip_under_ci_is_a_failure_unless_it_says_where_the_test_runs(tmp_path, ci):
    (tmp_path / "test_some.py").write_text(TESTS)
    (tmp_path / "test_module_skip.py").write_text(MODULE)
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    if ci:
        env["CI"] = "true"
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), env.get("PYTHONPATH", "")])
    proc = subprocess.run([sys.executable, "-m", "pytest", "-p", "ci_guard", "-p", "no:cacheprovider", "-rA",
                           "--continue-on-collection-errors",
                           "-q", str(tmp_path)], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=120)
    out = proc.stdout
    last = out.strip().splitlines()[-1]
    if ci:
        assert "FAILED test_some.py::test_a_missing_module" in out, out
        for name in ("test_a_missing_tool", "test_a_skipif_mark"):  # at set-up: an error
            assert f"ERROR test_some.py::{name}" in out, out
        assert "ERROR test_module_skip.py" in out and "no_such_module_twor_sim_ci_guard" in out, out
        assert "frobnicate" in out and "no numba" in out, out  # the reason, named
        assert "1 failed, 1 passed, 1 skipped, 1 xfailed, 3 errors" in last, last
    else:
        assert proc.returncode == 0, out
        assert "1 passed, 5 skipped, 1 xfailed" in last, last
    assert "SKIPPED" in out and "test_the_standard_under_the_ros_overlay" in out  # the honest one
