"""docs/realistic.md's example, measured: one PD + G loop on the ideal arm and
with each imperfection alone (0.5 N·m Coulomb friction, a 3-sample command delay, 1e-3 rad
position noise), run in lockstep through the testing kit (so each run is exact and
replayable), with the figures of docs/realistic.md's table and docs/realistic.png.

    .venv/bin/python tools/realistic.py [--no-picture]

The arm starts at rest at θ = (0, 0) and the controller (gravity_compensation, Kp = (200,
100), Kd = (40, 15)) takes it to θ* = (0.3, −0.5). Physics at 4 kHz for every run (the
friction's tanh is made sharp, friction_velocity 1e-3 rad/s, so that it sticks; its slope
Fc / v_s needs that rate), samples at 100 Hz. Measured over the last second of 4 s: the
largest |θ − θ*| at the end, the peak-to-peak of θ − θ* (an oscillation), and the standard
deviation of the commanded torque (chatter).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from rclpy.parameter import Parameter  # noqa: E402

from twor_sim.ros.gravity_compensation_node import GravityCompensationNode  # noqa: E402
from twor_sim.testing import simulated_arm  # noqa: E402

KP, KD = (200.0, 100.0), (40.0, 15.0)
TARGET = (0.3, -0.5)
SECONDS = 4.0
COMMON = dict(physics_rate=4000.0, initial_positions=[0.0, 0.0], friction_velocity=1e-3)
CASES = {
    "ideal": {},
    "0.5 N·m Coulomb friction": {"coulomb_friction": [0.5, 0.5]},
    "3-sample command delay": {"command_delay": 3},
    "1e-3 rad position noise": {"position_noise": [1e-3, 1e-3], "noise_seed": 7},
}


def run_case(params: dict):
    with simulated_arm(**COMMON, **params) as arm:
        arm.add_node(GravityCompensationNode(context=arm.context, parameter_overrides=[
            Parameter("kp", value=list(KP)), Parameter("kd", value=list(KD)),
            Parameter("target_positions", value=list(TARGET))]))
        arm.run(SECONDS)
        return arm.trajectory


def measure(tr) -> dict:
    err = tr.positions - np.array(TARGET)
    last = tr.t >= SECONDS - 1.0
    return {"final error (rad)": float(np.abs(err[-1]).max()),
            "peak-to-peak, last s (rad)": float(np.ptp(err[last], axis=0).max()),
            "torque std, last s (N·m)": float(tr.efforts[last].std(axis=0).max())}


def picture(runs: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
    for name, tr in runs.items():
        err = np.abs(tr.positions - np.array(TARGET)).max(axis=1)
        ax1.semilogy(tr.t, np.maximum(err, 1e-12), label=name)
        ax2.plot(tr.t, tr.efforts[:, 1], label=name, lw=0.8)
    ax1.set_ylabel("max |θ − θ*| (rad)")
    ax1.set_ylim(1e-9, 3.0)
    ax1.legend(loc="lower left", fontsize=8)
    ax2.set_ylabel("τ2 applied (N·m)")
    ax2.set_xlabel("t (s)")
    hold = float(runs["ideal"].efforts[-1, 1])
    ax2.set_ylim(hold - 1.5, hold + 1.5)  # the chatter; the delayed loop swings off the scale (±100)
    fig.suptitle("PD + G from θ = (0, 0) to θ* = (0.3, −0.5): the ideal arm and one imperfection at a time")
    fig.savefig(path, dpi=90)
    print(f"{path.relative_to(REPO)}: {path.stat().st_size / 1000:.0f} kB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--no-picture", action="store_true")
    args = ap.parse_args()
    runs = {name: run_case(params) for name, params in CASES.items()}
    rows = {name: measure(tr) for name, tr in runs.items()}
    keys = list(next(iter(rows.values())))
    print("| run | " + " | ".join(keys) + " |")
    print("|---|" + "---|" * len(keys))
    for name, row in rows.items():
        print(f"| {name} | " + " | ".join(f"{row[k]:.2g}" for k in keys) + " |")
    if not args.no_picture:
        picture(runs, REPO / "docs" / "realistic.png")


if __name__ == "__main__":
    main()
