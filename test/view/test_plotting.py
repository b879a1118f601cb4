"""Pictures of a run (twor_sim.view.plotting and ``python -m twor_sim --plot``)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from twor_sim.model.dynamics import ArmParams
from twor_sim.view.plotting import plot_trajectory

pytest.importorskip("matplotlib")
REPO = Path(__file__).resolve().parents[2]


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG file"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_plot_trajectory_writes_a_png(tmp_path):
    t = np.linspace(0.0, 2.0, 201)
    q = np.stack([np.sin(t), np.cos(t)], axis=1)
    path = plot_trajectory(tmp_path / "run.png", t, q, np.gradient(q, t, axis=0), np.zeros_like(q),
                           ArmParams(1.0, 1.0, 1.0, 1.0), title="a test")
    assert path == tmp_path / "run.png"
    width, height = _png_size(path)
    assert width > height > 300
    assert path.stat().st_size < 300_000


def test_a_single_sample_is_enough(tmp_path):
    plot_trajectory(tmp_path / "one.png", [0.0], [[0.1, 0.2]], [[0.0, 0.0]], [[0.0, 0.0]],
                    ArmParams(1.0, 1.0, 1.0, 1.0))
    assert _png_size(tmp_path / "one.png")[0] > 0


@pytest.mark.parametrize("bad, match", [
    ({"t": []}, r"t must have shape \(N,\)"),
    ({"positions": np.zeros((3, 2))}, r"positions must have shape \(5, 2\)"),
    ({"efforts": np.zeros((5, 3))}, r"efforts must have shape \(5, 2\)"),
])
def test_mismatched_series_are_refused(tmp_path, bad, match):
    args = {"t": np.arange(5.0), "positions": np.zeros((5, 2)), "velocities": np.zeros((5, 2)),
            "efforts": np.zeros((5, 2))}
    args.update(bad)
    with pytest.raises(ValueError, match=match):
        plot_trajectory(tmp_path / "x.png", params=ArmParams(1.0, 1.0, 1.0, 1.0), **args)
    assert not (tmp_path / "x.png").exists()


def test_cli_plot_saves_a_figure_and_keeps_the_table(tmp_path):
    out = subprocess.run([sys.executable, "-m", "twor_sim", "--duration", "1", "--every", "0.25",
                          "--plot", str(tmp_path / "release.png")],
                         cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert [float(line.split()[0]) for line in out.stdout.splitlines()[1:]] == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert _png_size(tmp_path / "release.png")[0] > 0
