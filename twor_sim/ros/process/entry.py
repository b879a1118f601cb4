"""The executables' entry points (scripts/): the signal handling first, then the heavy imports
and the node's ``main()``, so that a SIGINT or SIGTERM from the first moment is a quiet stop
(status 0), even during the imports. Once the node has stopped in order, the process ends at
once, without the interpreter's finalization.

The executables start through setup.py's sh header (``-S``, SIGINT and SIGTERM held where env can); the
scripts hold them as their first statement in any case. :func:`run` sets the handlers, runs the site
module that ``-S`` skipped (the ROS wheels' .pth re-executes the interpreter there; held signals stay
pending across the ``exec``), and only then lets them through (:func:`signals.release`): one that came in
between reaches the handler, a quiet exit 0. Then the project's discovery profile
(:func:`twor_sim.discovery.apply`, never over the user's) and the node.
"""

from __future__ import annotations

import os
import sys

from . import signals

#: Each executable (scripts/): (the module whose ``main()`` it runs, the node's name).
EXECUTABLES = {
    "simulator_node": ("simulator_node", "simulator"),
    "gravity_compensation_node": ("gravity_compensation_node", "gravity_compensation"),
    "computed_torque_node": ("computed_torque_node", "computed_torque"),
    "viewer_node": ("viewer_node", "viewer"),
    "fleet_node": ("fleet_node", "fleet"),
}


def run(executable: str):
    """Run ``executable`` (a key of :data:`EXECUTABLES`) as its script does, and end the
    process; SIGINT and SIGTERM may be held (the script holds them) and are let through
    once its handling is set."""
    return _run(*EXECUTABLES[executable])


def _run(module: str, name: str):
    try:
        signals.install(name)
        signals.exit_at_once(True)  # until the runtime starts ROS (runtime.run_nodes turns it off)
        if sys.flags.no_site and "site" not in sys.modules:  # the scripts run python -S: site now
            import site

            site.main()  # (may re-execute the interpreter: the signals held, and pending, go along)
    finally:
        signals.release()  # a signal that came during the start-up reaches the handler now: exit 0
    if signals.requested():  # (the imports below take a while on a loaded machine)
        _exit(0)
    from importlib import import_module

    from ... import discovery

    discovery.apply()  # before rclpy makes the participant: the 0.5 s profile, unless the user chose one

    try:
        status = import_module(f"twor_sim.ros.{module}").main()
    except SystemExit as e:
        status = e.code
    _exit(status)


def _exit(status) -> None:
    """End the process now that the node has stopped in order (its context shut down):
    output flushed, without the interpreter's finalization, which is slow on a loaded machine
    and runs the leftovers' ``__del__`` (where rclpy can print "Exception ignored")."""
    if status is not None and not isinstance(status, int):
        print(status, file=sys.stderr)
        status = 1
    if "logging" in sys.modules:
        sys.modules["logging"].shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # a closed pipe: nothing more to say
            pass
    signals.trace(f"exit {status or 0}")
    os._exit(status or 0)


def simulator_node():
    return _run("simulator_node", "simulator")


def gravity_compensation_node():
    return _run("gravity_compensation_node", "gravity_compensation")


def computed_torque_node():
    return _run("computed_torque_node", "computed_torque")


def viewer_node():
    return _run("viewer_node", "viewer")


def fleet_node():
    return _run("fleet_node", "fleet")
