"""Driving the simulator and the controller from another node, through their ROS interfaces
only: their parameters, the simulator's ``~/reset`` and ``~/set_paused``, pushes on
``feedforward_efforts`` and moves on ``joint_trajectory``.

Nothing here blocks: a request is sent, and :meth:`ArmControls.tick` (the node's executor
thread) hands each answer on, or says none came within :data:`ANSWER_TIMEOUT`. Every outcome
is one line for ``say``: a reply, a refusal with its reason, or "not available".
"""

from __future__ import annotations

import time
from collections.abc import Callable

from builtin_interfaces.msg import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

__all__ = ["ArmControls", "ANSWER_TIMEOUT", "PUSH_DURATION_WALL_S"]

#: Wall seconds a push's feed-forward lasts.
PUSH_DURATION_WALL_S = 0.2
#: Wall seconds to wait for a service's answer before saying there is none.
ANSWER_TIMEOUT = 5.0


class ArmControls:
    """The simulator ``simulator`` and the controller ``controller`` (node names relative to
    ``node``'s namespace, or absolute), driven from ``node``. ``say(text)`` reports every
    outcome; ``on_reset()`` runs after an accepted reset."""

    def __init__(self, node: Node, simulator: str, controller: str, qos: QoSProfile,
                 say: Callable[[str], None], on_reset: Callable[[], None] = lambda: None,
                 joint_names=("joint1", "joint2"), topics: str = "") -> None:
        self._say, self._on_reset = say, on_reset
        self._node, self._controller, self._joint_names = node, controller.rstrip("/"), list(joint_names)
        prefix = f"{topics.rstrip('/')}/" if topics else ""  # the arm's namespace (a fleet's), or the node's
        self._ff_pub = node.create_publisher(Float64MultiArray, f"{prefix}feedforward_efforts", qos)
        self._traj_pub = node.create_publisher(JointTrajectory, f"{prefix}joint_trajectory", qos)
        self._reset_client = node.create_client(Trigger, f"{simulator}/reset")
        self._pause_client = node.create_client(SetBool, f"{simulator}/set_paused")
        self._sim_params = AsyncParameterClient(node, simulator)
        self._ctrl_params = AsyncParameterClient(node, controller)
        self._pending: list = []  # (future, deadline, what, on_answer)
        self._push: tuple[float, tuple[float, float]] | None = None  # (until, tau)
        #: The remote settings have been asked for once both nodes answered (see :meth:`read_settings`);
        #: False again after a refusal, so that the values in force are shown again.
        self.synced = False

    @property
    def pushing(self) -> bool:
        """A push's feed-forward pulse is being sent (its closing zero not yet)."""
        return self._push is not None

    # ------------------------------------------------------------------- the controls
    def set_controller(self, name: str, value, hint: str = "") -> None:
        self._set_remote(self._ctrl_params, name, value, hint)

    def set_simulator(self, name: str, value) -> None:
        self._set_remote(self._sim_params, name, value)

    def reset(self) -> None:
        def answer(r):
            if r.success:
                self._on_reset()
            self._say(f"reset: {r.message or 'done'}" if r.success else f"**reset refused**: {r.message}")
        self._call(self._reset_client, Trigger.Request(), "the simulator's reset", answer)

    def set_paused(self, paused: bool) -> None:
        def answer(r):
            word = "paused" if paused else "resumed"
            self._say(word if r.success else f"**not {word}**: {r.message}")
        self._call(self._pause_client, SetBool.Request(data=bool(paused)), "pause / resume", answer)

    def push(self, tau: tuple[float, float]) -> None:
        """Send ``tau`` as the feed-forward for :data:`PUSH_DURATION_WALL_S`, then zero."""
        self._push = (time.monotonic() + PUSH_DURATION_WALL_S, tau)
        self._say(f"push: feed-forward {list(tau)} N·m for {PUSH_DURATION_WALL_S:g} s")

    def move(self, positions: list[float], seconds: float) -> None:
        """A JointTrajectory of one point, at rest at ``positions`` ``seconds`` from the next
        sample (a computed-torque controller moves there from its desired state)."""
        ns = round(seconds * 1e9)
        point = JointTrajectoryPoint(positions=[float(x) for x in positions], velocities=[0.0, 0.0],
                                     time_from_start=Duration(sec=ns // 1_000_000_000,
                                                              nanosec=ns % 1_000_000_000))
        self._traj_pub.publish(JointTrajectory(joint_names=self._joint_names, points=[point]))
        self._say(f"move: to {[round(x, 3) for x in positions]} rad over {seconds:g} s (joint_trajectory)")

    def controller_kind(self) -> str:
        """``computed_torque`` when the controller publishes ``~/desired`` (only that one
        does), else ``gravity_compensation``."""
        desired = self._node.count_publishers(f"{self._controller}/desired")
        return "computed_torque" if desired else "gravity_compensation"

    def say(self, text: str) -> None:
        self._say(text)

    def read_settings(self, show: Callable[[str, object], None]) -> None:
        """Once the controller and the simulator answer: ask for their ``kp``, ``kd``,
        ``target_positions``, ``real_time_factor`` and ``position_limits``, each handed to
        ``show(name, value)`` (None where the node has no such parameter) when it comes; sets
        :attr:`synced`."""
        if not (self._ctrl_params.services_are_ready() and self._sim_params.services_are_ready()):
            return
        self.synced = True
        deadline = time.monotonic() + ANSWER_TIMEOUT
        # One request per parameter: a controller without one (computed_torque has no
        # target_positions) answers with no value for the whole request.
        for params, name in ((self._ctrl_params, "kp"), (self._ctrl_params, "kd"),
                             (self._ctrl_params, "target_positions"), (self._sim_params, "real_time_factor"),
                             (self._sim_params, "position_limits")):
            what = f"{params.remote_node_name}'s {name}"
            self._pending.append((params.get_parameters([name]), deadline, what,
                                  lambda response, name=name: show(name, _value(response.values))))

    def read_simulator(self, name: str, show: Callable[[str, object], None]) -> None:
        """Ask the simulator for its parameter ``name`` (if it answers; at most one request
        of it at a time), handed to ``show(name, value)`` when it comes."""
        what = f"{self._sim_params.remote_node_name}'s {name}"
        if not self._sim_params.services_are_ready() or any(p[2] == what for p in self._pending):
            return
        self._pending.append((self._sim_params.get_parameters([name]), time.monotonic() + ANSWER_TIMEOUT,
                              what, lambda response: show(name, _value(response.values))))

    # -------------------------------------------------------------------- each tick
    def tick(self) -> None:
        """Hand on the answers that came, report those overdue, send the push's torque."""
        self._check_answers()
        self._run_push()

    def _call(self, client, request, what: str, on_answer: Callable) -> None:
        if not client.service_is_ready():
            self._say(f"**not available**: {what} ({client.srv_name}) — is that node running?")
            return
        self._pending.append((client.call_async(request), time.monotonic() + ANSWER_TIMEOUT, what, on_answer))

    def _check_answers(self) -> None:
        now = time.monotonic()
        still = []
        for future, deadline, what, on_answer in self._pending:
            if future.done():
                try:
                    on_answer(future.result())
                except Exception as e:  # a failed call: say so, keep running
                    self._say(f"**failed**: {what}: {e}")
            elif now > deadline:
                self._say(f"**no answer**: {what} within {ANSWER_TIMEOUT:g} s")
            else:
                still.append((future, deadline, what, on_answer))
        self._pending = still

    def _set_remote(self, params: AsyncParameterClient, name: str, value, hint: str = "") -> None:
        what = f"{params.remote_node_name}: {name} = {value}"
        if not params.services_are_ready():
            self._say(f"**not available**: {what} — is that node running?")
            return

        def answer(response):
            r = response.results[0]
            if r.successful:
                self._say(f"set {what}{hint}")
            else:
                self._say(f"**refused**: {r.reason or 'no reason given'}")
                self.synced = False  # show the values in force again
        self._pending.append((params.set_parameters([Parameter(name, value=value)]),
                              time.monotonic() + ANSWER_TIMEOUT, what, answer))

    def _run_push(self) -> None:
        if self._push is None:
            return
        until, tau = self._push
        if time.monotonic() < until:
            self._ff_pub.publish(Float64MultiArray(data=list(tau)))
        else:
            self._ff_pub.publish(Float64MultiArray(data=[0.0, 0.0]))
            self._push = None


def _value(values):
    """The first value of a GetParameters answer as Python, None if there is none."""
    return parameter_value_to_python(values[0]) if values else None
