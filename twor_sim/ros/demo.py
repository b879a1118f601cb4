"""The main job (``make run``, ``python -m twor_sim.ros.demo``): the simulated arm held up by
the gravity-compensation controller, shown live in the terminal and in a browser.

One process, one executor: ``simulator`` (``wait_for_command``: brakes on until the first
command), its controller (with ``computed_torque``, the demo trajectory too), ``viewer``
(unless ``--no-viewer``) and ``twor_sim_monitor``; with ``--arms N``, N arms hosted by a
``fleet`` node. All read ``config/twor_sim.yaml`` (or ``--config``). Ctrl-C or SIGTERM stops
cleanly (status 0); invalid parameters exit with status 2 and the reason.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

from ..defaults import VIEWER_PORT
from ..names import COMPUTED_TORQUE, CONTROLLERS, GRAVITY_COMPENSATION, arm_namespaces

__all__ = ["main", "find_config"]


def find_config() -> Path | None:
    """config/twor_sim.yaml next to this package (source tree), else the installed one."""
    here = Path(__file__).resolve().parents[2] / "config" / "twor_sim.yaml"
    if here.is_file():
        return here
    try:
        from ament_index_python.packages import get_package_share_directory

        installed = Path(get_package_share_directory("twor_sim")) / "config" / "twor_sim.yaml"
        return installed if installed.is_file() else None
    except Exception:  # not installed with an ament index: run on defaults
        return None


def _parse_args(argv):
    ap = argparse.ArgumentParser(
        prog="python -m twor_sim.ros.demo",
        description="Simulate the 2R arm with gravity compensation and show its state live. "
                    "Ctrl-C stops.")
    ap.add_argument("--duration", type=float, default=None, metavar="SECONDS",
                    help="stop after this many (wall-clock) seconds; default (or 0): run until Ctrl-C")
    ap.add_argument("--rate", type=float, default=4.0, metavar="HZ",
                    help="display refreshes per second (default: 4)")
    ap.add_argument("--config", type=Path, default=None, metavar="YAML",
                    help="parameter file (default: config/twor_sim.yaml)")
    ap.add_argument("--controller", choices=CONTROLLERS, default=GRAVITY_COMPENSATION,
                    help="gravity_compensation (default: holds the arm) or computed_torque (plays a built-in "
                         "trajectory: a quintic move out and back, repeated)")
    ap.add_argument("--push", type=float, nargs=2, default=None, metavar=("TAU1", "TAU2"),
                    help="at t = 1 s, push the weightless arm: feed-forward torques (N*m) for 0.2 s")
    ap.add_argument("--arms", type=int, default=1, metavar="N",
                    help="simulate N arms, each with its controller, in namespaces /arm0 ... /arm{N-1} "
                         "(default 1: one arm in the root namespace); the browser page shows every arm, "
                         "the terminal /arm0")
    ap.add_argument("--no-viewer", dest="viewer", action="store_false",
                    help="no browser view (by default the viewer node serves it on http://127.0.0.1:PORT/)")
    ap.add_argument("--port", type=int, default=VIEWER_PORT,
                    help=f"the browser view's port (default: {VIEWER_PORT}; if taken, the next free one)")
    ap.add_argument("--lockstep", action="store_true",
                    help="run the simulator in lockstep: it waits for the controller's answer to every "
                         "sample")
    args = ap.parse_args(argv)
    if args.arms < 1:
        ap.error("--arms must be >= 1")
    if args.push is not None and not all(math.isfinite(v) for v in args.push):
        ap.error("--push torques must be finite")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration >= 0):
        ap.error("--duration must be a number of seconds >= 0")
    if not (math.isfinite(args.rate) and args.rate > 0):
        ap.error("--rate must be > 0")
    if not 0 <= args.port <= 65535:
        ap.error("--port must be between 0 and 65535")
    if args.config is not None and not args.config.is_file():
        ap.error(f"--config: no such file: {args.config}")
    return args


def _viewer(port: int, controller: str, namespace: str = ""):
    """The browser view (node ``viewer``), its URL printed; None (said why) without viser."""
    from rclpy.parameter import Parameter

    try:
        import viser  # noqa: F401
    except ImportError:
        print("(no browser view: the viewer needs viser, `pip install viser`)", flush=True)
        return None
    from .viewer_node import ViewerNode

    viewer = ViewerNode(namespace=namespace,
                        parameter_overrides=[Parameter("port", value=port),
                                             Parameter("controller_node_name", value=controller)])
    print(f"See the arm in a browser: {viewer.url} (push it, move its target, reset or pause it there)",
          flush=True)
    return viewer


def main(argv=None) -> int:
    args = _parse_args(sys.argv[1:] if argv is None else argv)
    from .process import signals
    kept = signals.installed()
    signals.install("twor_sim demo")  # before the heavy imports: a Ctrl-C during them is a quiet stop
    try:
        return 0 if signals.requested() else _main(args)
    finally:
        if not kept:
            signals.uninstall()


def _main(args) -> int:
    from .. import discovery

    discovery.apply()  # before the first participant: the 0.5 s announcements (unless a profile is set)
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from ..defaults import RELEASE_POSE
    from .fleet_node import FleetNode
    from .gravity_compensation_node import GravityCompensationNode
    from .monitor_node import PUSH_DURATION_SIM_S, PUSH_START_SIM_S, MonitorNode
    from .params.binding import ConfigurationError
    from .process import signals
    from .process.runtime import close, init_or_exit, spin_until_shutdown
    from .simulator_node import SimulatorNode

    config = args.config or find_config()
    ros_args = ["--ros-args", "--params-file", str(config)] if config else []
    sim_overrides = [Parameter("wait_for_command", value=True)]
    if args.lockstep:
        sim_overrides.append(Parameter("lockstep", value=True))
    if config is None:
        sim_overrides.append(Parameter("initial_positions", value=list(RELEASE_POSE)))
    out = sys.stdout
    print(f"twor_sim demo: simulator + {args.controller.replace('_', ' ')} "
          f"({'config ' + str(config) if config else 'no config file found: defaults'}; "
          f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}, "
          f"discovery {os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET (ROS default)')}). "
          "Ctrl-C stops.", file=out, flush=True)
    if args.controller == COMPUTED_TORQUE:
        print("The computed-torque controller follows a quintic move out and back, repeated "
              "(joint_trajectory from twor_sim_demo_trajectory; ~/desired has theta_d).",
              file=out, flush=True)
    elif args.push:
        print(f"At t = {PUSH_START_SIM_S:g} s a feed-forward push of {list(args.push)} N*m for "
              f"{PUSH_DURATION_SIM_S:g} s sets the weightless arm moving; it then coasts (no gravity, "
              "no damping).",
              file=out, flush=True)
    else:
        print("The controller holds the arm where it is released (tau = G(theta)). Push it with --push 2 0, "
              "or publish torques on feedforward_efforts.", file=out, flush=True)

    spaces = arm_namespaces(args.arms)
    if args.arms > 1:
        print(f"{args.arms} arms, each with its controller, in /arm0 ... /arm{args.arms - 1} "
              "(the fleet node: one executor, one physics thread); this terminal shows /arm0, the page "
              "every arm.", file=out, flush=True)

    init_or_exit("twor_sim demo", ros_args, own_signals=signals.installed())
    nodes = []
    monitor = fleet = executor = None
    status = 0
    try:
        if args.arms > 1:  # the fleet_node code, hosting every arm
            fleet = FleetNode(parameter_overrides=[Parameter("arms", value=args.arms),
                                                   Parameter("controller", value=args.controller)],
                              simulator_overrides=sim_overrides, autostart=False)
            nodes += [*fleet.nodes, fleet]
        else:
            nodes.append(SimulatorNode(parameter_overrides=sim_overrides))
            if args.controller == GRAVITY_COMPENSATION:
                nodes.append(GravityCompensationNode())
        if args.controller == COMPUTED_TORQUE:
            from .computed_torque_node import ComputedTorqueNode
            from .demo_trajectory import DemoTrajectoryNode

            if fleet is None:
                nodes.append(ComputedTorqueNode())
            nodes += [DemoTrajectoryNode(namespace=ns) for ns in spaces]
        monitor = MonitorNode(args.rate, out, args.push, namespace=spaces[0])
        nodes.append(monitor)
        if args.viewer:
            # a fleet: one viewer above the arms' namespaces shows them all (one page)
            viewer = _viewer(args.port, args.controller, "" if args.arms > 1 else spaces[0])
            if viewer is not None:
                nodes.append(viewer)
        executor = SingleThreadedExecutor()
        for n in nodes:
            executor.add_node(n)
        if fleet is not None:
            fleet.start()  # (once everything is built: the controllers answer from the first sample)
        deadline = None if not args.duration else time.monotonic() + args.duration
        spin_until_shutdown(executor, 0.05,
                            until=lambda: deadline is not None and time.monotonic() >= deadline)
    except ConfigurationError as e:
        print(f"[twor_sim demo] invalid configuration: {e}", file=sys.stderr)
        status = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if monitor is not None:
            monitor.finish()
        # The runtime's stop order: every physics thread stopped, the executor shut down (before
        # the context goes: else its __del__ prints a traceback at exit), the nodes, the context.
        for error in close(nodes, [executor] if executor is not None else []):
            print(f"[twor_sim demo] while stopping: {error!r}", file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
