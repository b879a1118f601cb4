"""What both executables share: the interface's QoS, and ``main()``: start one node, spin it,
exit cleanly.

* invalid parameters: the reason on one line, exit status 2, no traceback;
* Ctrl-C (SIGINT) and SIGTERM: status 0, no traceback;
* a node that reports ``failed`` (e.g. the simulator's physics thread died; it shuts the
  context down itself): status 1.

Spins with a bounded ``spin_once`` instead of ``executor.spin()``, whose wait has no
timeout: on SIGTERM rclpy wakes the executor and shuts the context down from another
thread, and when the wake-up is consumed before the shutdown lands ``spin()`` waits
forever (seen about 1 run in 20). A bounded wait re-checks ``rclpy.ok()``.
"""

from __future__ import annotations

import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from .ros_params import ConfigurationError, exit_on_configuration_error

#: interface.md: every topic of both nodes is reliable, depth 10 (their constructors take
#: ``qos=`` to use another profile, e.g. in tests or for a lossy link).
DEFAULT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def spin_until_shutdown(executor, poll: float = 0.2, *, until: Callable[[], bool] = lambda: False) -> None:
    """Spin ``executor`` until the default context shuts down (or ``until()`` is true)."""
    while rclpy.ok() and not until():
        try:
            executor.spin_once(timeout_sec=poll)
        except Exception:
            if rclpy.ok():
                raise
            break  # the context went down mid-wait (signal): a normal exit


def init_or_exit(name: str, args=None) -> None:
    """``rclpy.init``; malformed ROS arguments (a bad ``-p`` rule, an unreadable params
    file) end the process with the reason on one line and status 2, not a traceback."""
    try:
        rclpy.init(args=args)
    except RuntimeError as e:  # rclpy's RCLError: "failed to initialize rcl: Couldn't parse ..."
        reason = str(e).split(", at /")[0].removeprefix("failed to initialize rcl: ")
        print(f"[{name}] invalid ROS arguments: {reason}", file=sys.stderr)
        raise SystemExit(2) from None


def run_node(make_node: Callable[[], Node], name: str, args=None) -> None:
    init_or_exit(name, args)
    node = executor = None
    failed = False
    try:
        executor = SingleThreadedExecutor()
        node = make_node()
        executor.add_node(node)
        spin_until_shutdown(executor)
    except ConfigurationError as e:
        exit_on_configuration_error(name, e)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # A signal during start-up shut the context down under us (e.g. between creating
        # the node and the executor, rclpy raises RCLError "context is not valid"): a
        # normal exit.
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            failed = bool(getattr(node, "failed", False))
            node.destroy_node()
        rclpy.try_shutdown()
    if failed:
        sys.exit(1)
