"""``python -m twor_sim`` (no ROS): the release table, checked against an independent
reference and energy conservation."""

import subprocess
import sys
from pathlib import Path

import numpy as np

from oracles import PinocchioArm, rk4_reference

REPO = Path(__file__).resolve().parent.parent


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "twor_sim", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=60)


def test_release_table_matches_reference_and_conserves_energy():
    out = run_cli("--pose", "0.3", "-0.5", "--duration", "1", "--every", "0.5")
    assert out.returncode == 0, out.stderr
    rows = [list(map(float, line.split())) for line in out.stdout.splitlines()[1:]]
    assert [r[0] for r in rows] == [0.0, 0.5, 1.0]
    from twor_sim.model.dynamics import ArmParams  # only for the parameter values
    arm = PinocchioArm(ArmParams(1.0, 1.0, 1.0, 1.0, 9.81))
    ref = rk4_reference(arm.accel(), (0.3, -0.5, 0.0, 0.0), 1e-3, 1000)
    for row, k in zip(rows, (0, 500, 1000)):
        np.testing.assert_allclose(row[1:5], ref[k], atol=2e-6)  # the table prints 6 decimals
    energies = [r[5] for r in rows]
    assert max(energies) - min(energies) < 1e-9
    assert abs(rows[1][1] - 0.3) > 0.5  # it really fell


def test_bad_arguments_exit_2_with_a_reason():
    out = run_cli("--masses", "0", "1")
    assert out.returncode == 2
    assert "m1 must be finite and > 0" in out.stderr and "Traceback" not in out.stderr


def test_friction_and_stops_in_the_release_table():
    """With friction and (damped) stops the printed energy (T + V + the stops' spring) never
    rises and ends lower; the arm stays near its stops; bad stops exit 2 naming them."""
    out = run_cli("--coulomb-friction", "0.5", "0.5", "--position-limits", "-1", "1", "-1", "0.2",
                  "--duration", "2", "--every", "0.05")
    assert out.returncode == 0, out.stderr
    rows = np.array([list(map(float, line.split())) for line in out.stdout.splitlines()[1:]])
    assert np.diff(rows[:, 5]).max() <= 1e-9 and rows[-1, 5] < rows[0, 5] - 1.0
    assert rows[:, 1].min() > -1.1 and rows[:, 2].max() < 0.3  # held by the stops (k = 1e4: < 0.1 rad in)
    out = run_cli("--position-limits", "1", "-1", "-1", "1")
    assert out.returncode == 2 and "position_limits must have lo < hi" in out.stderr
