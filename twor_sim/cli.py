"""``python -m twor_sim``: release the arm from a pose and print t, θ, θ̇ and energy.

No ROS needed: the Simulator alone; its options are the simulator's parameters of the same
names. With τ = 0 and no damping the total energy E = T + V (J; with stops, their spring
counts) stays constant (to ~1e-10 J with rk4 at 1 kHz; bounded with symplectic_euler).
For example::

    python -m twor_sim --pose 0.3 -0.5 --duration 3 --every 0.5
    python -m twor_sim --integrator symplectic_euler --duration 100 --every 10
    python -m twor_sim --plot release.png     # also save a figure (needs matplotlib)
    python -m twor_sim --coulomb-friction 0.5 0.5 --position-limits -1 1 -1 0.2
"""

from __future__ import annotations

import argparse
import math
import sys

from .defaults import RELEASE_POSE
from .model.dynamics import ArmParams
from .model.integrators import INTEGRATORS
from .model.joint_loads import limit_energy
from .sim.config import SimConfig
from .sim.simulation import Simulator

#: Simulated seconds between the samples of a --plot figure.
PLOT_INTERVAL = 0.01


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m twor_sim", description=__doc__.split("\n\n")[0])
    pose = " ".join(f"{x:g}" for x in RELEASE_POSE)
    ap.add_argument("--pose", nargs=2, type=float, default=RELEASE_POSE, metavar=("THETA1", "THETA2"),
                    help=f"initial joint angles (rad), released at rest (default: {pose})")
    ap.add_argument("--duration", type=float, default=3.0, help="simulated seconds (default: 3)")
    ap.add_argument("--every", type=float, default=0.25, help="print interval, simulated s (default: 0.25)")
    defaults = SimConfig()  # the simulator's defaults, written there once
    arm = defaults.params
    ap.add_argument("--rate", type=float, default=defaults.physics_rate,
                    help=f"physics_rate, steps per second (default: {defaults.physics_rate:g})")
    ap.add_argument("--integrator", choices=list(INTEGRATORS), default=defaults.integrator)
    ap.add_argument("--masses", nargs=2, type=float, default=(arm.m1, arm.m2), metavar=("M1", "M2"))
    ap.add_argument("--lengths", nargs=2, type=float, default=(arm.l1, arm.l2), metavar=("L1", "L2"))
    ap.add_argument("--gravity", type=float, default=arm.g)
    ap.add_argument("--damping", nargs=2, type=float, default=defaults.damping, metavar=("B1", "B2"))
    ap.add_argument("--coulomb-friction", nargs=2, type=float, default=defaults.coulomb_friction,
                    metavar=("FC1", "FC2"),
                    help="Coulomb friction (N*m): torque -Fc*tanh(velocity/friction_velocity)")
    ap.add_argument("--friction-velocity", type=float, default=defaults.friction_velocity,
                    help=f"rad/s (default: {defaults.friction_velocity:g})")
    ap.add_argument("--position-limits", nargs=4, type=float, default=defaults.position_limits,
                    metavar=("LO1", "HI1", "LO2", "HI2"), help="joint stops (rad; default: none)")
    ap.add_argument("--limit-stiffness", type=float, default=defaults.limit_stiffness,
                    help=f"N*m/rad (default: {defaults.limit_stiffness:g})")
    ap.add_argument("--limit-damping", type=float, default=defaults.limit_damping,
                    help=f"N*m*s/rad (default: {defaults.limit_damping:g})")
    ap.add_argument("--plot", default=None, metavar="PNG",
                    help="also save a figure of the run (theta, dtheta, tau, energy vs t, and a strobe "
                         "picture of the arm) to this file, sampled every 10 ms; needs matplotlib")
    args = ap.parse_args(argv)
    try:
        if not (args.duration >= 0 and args.every > 0):
            raise ValueError("--duration must be >= 0 and --every > 0")
        sim = Simulator(SimConfig(
            params=ArmParams(*args.masses, *args.lengths, args.gravity), physics_rate=args.rate,
            integrator=args.integrator, initial_positions=tuple(args.pose), damping=tuple(args.damping),
            command_timeout=0.0, coulomb_friction=tuple(args.coulomb_friction),
            friction_velocity=args.friction_velocity, position_limits=tuple(args.position_limits),
            limit_stiffness=args.limit_stiffness, limit_damping=args.limit_damping))
    except ValueError as e:
        ap.error(str(e))
    every = max(1, round(args.every * args.rate))
    total = round(args.duration * args.rate)
    # with --plot, samples every 10 ms as well (the step chunk divides both intervals)
    chunk = math.gcd(every, max(1, round(PLOT_INTERVAL * args.rate))) if args.plot else every
    samples = []
    print(f"{'t (s)':>8} {'theta1':>10} {'theta2':>10} {'dtheta1':>10} {'dtheta2':>10} {'E (J)':>16}")
    while True:
        (q1, q2), (v1, v2) = sim.positions, sim.velocities
        if args.plot:
            samples.append((sim.time, (q1, q2), (v1, v2), sim.applied_effort))
        if sim.steps % every == 0 or sim.steps >= total:
            e = sum(sim.energy()) + limit_energy(sim.positions, sim.config.joints)
            print(f"{sim.time:8.3f} {q1:10.6f} {q2:10.6f} {v1:10.6f} {v2:10.6f} {e:16.10f}")
        if sim.steps >= total:
            break
        sim.step(min(chunk, total - sim.steps))
    if args.plot:
        from .view.plotting import plot_trajectory

        try:
            import matplotlib  # noqa: F401
        except ImportError:
            print("--plot needs matplotlib: pip install matplotlib", file=sys.stderr)
            return 1
        t, q, dq, tau = zip(*samples)
        path = plot_trajectory(args.plot, t, q, dq, tau, sim.config.params, joints=sim.config.joints,
                               title=f"release from θ = ({args.pose[0]:g}, {args.pose[1]:g}) rad, "
                                     f"{args.integrator} at {args.rate:g} Hz")
        print(f"figure saved to {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
