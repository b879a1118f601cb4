"""The console scripts' entry points (setup.py): the signal handling and faulthandler
first (:mod:`twor_sim.ros.signals`, standard library only), then the heavy imports (rclpy,
the messages, numpy, the node) and the node's ``main()``. A SIGINT or SIGTERM from the
first moment this module runs is a quiet stop with status 0, even during those imports.
"""

from __future__ import annotations

from . import signals


def _run(module: str, name: str):
    signals.install(name)
    if signals.requested():  # (the imports below take a while on a loaded machine)
        return 0
    from importlib import import_module

    return import_module(f"twor_sim.ros.{module}").main()


def simulator_node():
    return _run("simulator_node", "simulator")


def gravity_compensation_node():
    return _run("gravity_compensation_node", "gravity_compensation")


def computed_torque_node():
    return _run("computed_torque_node", "computed_torque")


def viewer_node():
    return _run("viewer_node", "viewer")
