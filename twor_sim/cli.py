"""``python -m twor_sim``: release the arm from a pose and print t, θ, θ̇ and energy.

No ROS needed: the Simulator alone. For example::

    python -m twor_sim --pose 0.3 -0.5 --duration 3 --every 0.5
    python -m twor_sim --integrator symplectic_euler --duration 100 --every 10

With τ = 0 and no damping the total energy E = T + V stays constant (to ~1e-10 J with
rk4 at 1 kHz; bounded with symplectic_euler), which the last column shows.
"""

from __future__ import annotations

import argparse
import sys

from .defaults import RELEASE_POSE
from .dynamics import ArmParams
from .integrators import INTEGRATORS
from .simulation import SimConfig, Simulator


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m twor_sim", description=__doc__.split("\n\n")[0])
    pose = " ".join(f"{x:g}" for x in RELEASE_POSE)
    ap.add_argument("--pose", nargs=2, type=float, default=RELEASE_POSE, metavar=("THETA1", "THETA2"),
                    help=f"initial joint angles (rad), released at rest (default: {pose})")
    ap.add_argument("--duration", type=float, default=3.0, help="simulated seconds (default: 3)")
    ap.add_argument("--every", type=float, default=0.25, help="print interval, simulated s (default: 0.25)")
    ap.add_argument("--rate", type=float, default=1000.0,
                    help="physics_rate, steps per second (default: 1000)")
    ap.add_argument("--integrator", choices=list(INTEGRATORS), default="rk4")
    ap.add_argument("--masses", nargs=2, type=float, default=(1.0, 1.0), metavar=("M1", "M2"))
    ap.add_argument("--lengths", nargs=2, type=float, default=(1.0, 1.0), metavar=("L1", "L2"))
    ap.add_argument("--gravity", type=float, default=9.81)
    ap.add_argument("--damping", nargs=2, type=float, default=(0.0, 0.0), metavar=("B1", "B2"))
    args = ap.parse_args(argv)
    try:
        if not (args.duration >= 0 and args.every > 0):
            raise ValueError("--duration must be >= 0 and --every > 0")
        sim = Simulator(SimConfig(
            params=ArmParams(*args.masses, *args.lengths, args.gravity), physics_rate=args.rate,
            integrator=args.integrator, initial_positions=tuple(args.pose), damping=tuple(args.damping),
            command_timeout=0.0))
    except ValueError as e:
        ap.error(str(e))
    every = max(1, round(args.every * args.rate))
    total = round(args.duration * args.rate)
    print(f"{'t (s)':>8} {'theta1':>10} {'theta2':>10} {'dtheta1':>10} {'dtheta2':>10} {'E (J)':>16}")
    while True:
        (q1, q2), (v1, v2), e = sim.positions, sim.velocities, sum(sim.energy())
        print(f"{sim.time:8.3f} {q1:10.6f} {q2:10.6f} {v1:10.6f} {v2:10.6f} {e:16.10f}")
        if sim.steps >= total:
            return 0
        sim.step(min(every, total - sim.steps))


if __name__ == "__main__":
    sys.exit(main())
