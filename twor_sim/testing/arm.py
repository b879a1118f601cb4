"""The simulated arm of :func:`twor_sim.testing.simulated_arm`: one rclpy context, one
executor thread, the ``simulator`` node, a helper node (``arm.node``) and the user's nodes.

How ``run(seconds)`` is exact. Between runs the simulator holds at a run limit
(:meth:`SimulatorNode.run_until <twor_sim.ros.simulator_node.SimulatorNode.run_until>`): time
stands still, nothing is republished, and in lockstep a pending answer waits there. A run
moves the limit ``seconds`` on (rounded up to a sample boundary) and returns once the
sample at the limit has been recorded. In lockstep (the default) every sample on the way
is answered by the controller before the simulator integrates past it, so the run is the
exact zero-delay sampled-data loop, as fast as the controller answers; without lockstep
the simulator runs on its own clock during the run (``real_time_factor``) and stops at the
same boundary, the controller's answers landing when they land.

``run()`` raises :class:`NoAnswer` when the simulator's ``lockstep_timeout`` (the arm's
default: 10 s of wall time, :data:`LOCKSTEP_TIMEOUT`) passes without an answer, instead of
hanging (the simulator itself goes on without the controller then; the test has failed).

The helper node records every sample the simulator publishes (a reliable subscription
deep enough never to drop one; the simulator publishes with the same depth), the copies
lockstep republishes while waiting for a first answer counted once. Everything runs in one
``SingleThreadedExecutor`` spun by a background thread (the simulator steps physics in its
own thread, as always); an exception raised in a callback stops it and is raised again by
the arm's next call.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from ..model.dynamics import ArmParams
from ..ros.runtime import DEFAULT_QOS, stop_threads
from ..ros.simulator_node import SimulatorNode
from ..stamps import stamp_to_ns
from ..validation import parameter_message, torque_pair
from . import DomainClaim, claim_domain_id

__all__ = ["Arm", "Trajectory", "NoAnswer"]

#: The simulator's topics, and the recorder's subscription: reliable and deep enough never
#: to drop a sample, also as fast as possible (the simulator stops at each run's limit).
RECORD_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
#: The arm's default lockstep_timeout (the simulator's is 1 s): a test's controller may need
#: longer than 1 s to hear its first sample on a loaded machine (discovery); a silent one
#: fails the run after this long.
LOCKSTEP_TIMEOUT = 10.0
#: Wall seconds to wait for the ROS graph to connect, or a service to answer.
CONNECT_TIMEOUT = 30.0
SERVICE_TIMEOUT = 10.0
#: Lockstep: wall seconds beyond lockstep_timeout without a sample before a run gives up
#: (the simulator goes on without an answer after lockstep_timeout: this is a hang guard).
STALL_TIMEOUT = 30.0
#: Without lockstep: wall seconds a run may take beyond seconds / real_time_factor.
FREE_RUN_SLACK = 30.0
#: Parameters every rclpy node has, not the simulator's own.
_NOT_SIMULATOR = {"use_sim_time", "start_type_description_service"}
_DISCOVERY = "ROS_AUTOMATIC_DISCOVERY_RANGE"
_ENV_LOCK = threading.Lock()


class NoAnswer(RuntimeError):
    """``run()`` in lockstep: the controller did not answer a sample within ``lockstep_timeout``."""


@dataclass(frozen=True)
class Trajectory:
    """Every sample recorded so far, in order (a snapshot: later runs do not change it).

    ``t`` (N,): simulated seconds since the start (0 for the first sample);
    ``positions``, ``velocities`` (N, 2): θ, θ̇; ``efforts`` (N, 2): the torque the
    simulator applied over the period that *ended* at each sample (JointState's
    ``effort``; 0 at the first), so in lockstep ``efforts[k + 1]`` is the answer to sample
    k, clamped to ``effort_limits``. ``params``: the arm's model (for energies); ``t_ns``:
    ``t`` in integer nanoseconds, exact (to compare times with ``==``).
    After :meth:`Arm.reset` in lockstep the reset state is a sample of its own, at the
    same ``t`` as the one before it.
    """

    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    efforts: np.ndarray
    params: ArmParams
    t_ns: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    def plot(self, path, title: str | None = None):
        """Save θ, θ̇, τ and the energy against t to ``path`` (matplotlib, imported now):
        :func:`twor_sim.view.plotting.plot_trajectory`."""
        from ..view.plotting import plot_trajectory

        return plot_trajectory(path, self.t, self.positions, self.velocities, self.efforts, self.params,
                               title=title)


def _ros_value(name: str, value: Any) -> Parameter:
    """A keyword argument as a ROS parameter: numpy arrays and tuples as lists, a list of
    ints and floats as floats (ROS wants one element type)."""
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, tuple):
        value = list(value)
    if (isinstance(value, list) and any(isinstance(x, float) for x in value)
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)):
        value = [float(x) for x in value]
    try:
        return Parameter(name, value=value)
    except TypeError:
        raise ValueError(parameter_message(name, f"cannot be given as {value!r} (not a ROS parameter value)")
                         ) from None


def _row(msg: JointState) -> tuple:
    return (stamp_to_ns(msg.header.stamp), *msg.position, *msg.velocity, *msg.effort)


class _Helper(Node):
    """``arm.node``: records the samples, counts the answers (lockstep), calls the
    simulator's services. The user may add publishers and subscriptions."""

    def __init__(self, arm: Arm, context, lockstep: bool) -> None:
        super().__init__("twor_sim_test", context=context, enable_rosout=False)
        self.samples = self.create_subscription(JointState, "joint_states", arm._on_sample, RECORD_QOS)
        if lockstep:
            self.create_subscription(Float64MultiArray, "effort_commands", arm._on_command, DEFAULT_QOS)
        self.reset_client = self.create_client(Trigger, "/simulator/reset")
        self.pause_client = self.create_client(SetBool, "/simulator/set_paused")


class Arm:
    """A simulated arm for a test (made by :func:`twor_sim.testing.simulated_arm`).

    ``context``: build your nodes on it and :meth:`add_node` them; ``node``: a helper node
    for your own publishers and subscriptions; :meth:`run` advances simulated time;
    :attr:`trajectory`, :attr:`positions`, :attr:`velocities`, :attr:`time` read it;
    :meth:`reset`, :meth:`set_paused`, :meth:`set_parameters` act on the simulator and
    return once done.
    """

    def __init__(self, parameters: dict) -> None:
        params = dict(parameters)
        self._names = [k for k in params if k != "lockstep"]  # each must be a simulator parameter
        lockstep = params.setdefault("lockstep", True)
        if not isinstance(lockstep, bool):
            problem = f"must be a bool (true or false) (got {lockstep!r})"
            raise ValueError(parameter_message("lockstep", problem))
        if lockstep:
            params.setdefault("real_time_factor", 0.0)  # as fast as the loop goes
            params.setdefault("lockstep_timeout", LOCKSTEP_TIMEOUT)
        self._lockstep = lockstep
        self._overrides = [_ros_value(k, v) for k, v in params.items()]
        self._cond = threading.Condition()
        self._rows: list[tuple] = []
        self._limit_ns = 0
        self._answers = 0  # lockstep: valid commands seen
        self._rejected = (0, "")  # lockstep: commands seen that the simulator rejects, the last reason
        self._paused = False
        self._error: BaseException | None = None
        self._stop = threading.Event()
        self._claim: DomainClaim | None = None
        self._context = None
        self._executor: SingleThreadedExecutor | None = None
        self._thread: threading.Thread | None = None
        self._sim: SimulatorNode | None = None
        self._helper: _Helper | None = None
        self._nodes: list[Node] = []

    # ------------------------------------------------------------------ life cycle
    def _start(self) -> None:
        self._claim = claim_domain_id()
        self._context = rclpy.Context()
        with _ENV_LOCK:  # discovery on LOCALHOST for this context (read by rcl_init), whatever the env says
            before = os.environ.get(_DISCOVERY)
            os.environ[_DISCOVERY] = "LOCALHOST"
            try:
                rclpy.init(context=self._context, domain_id=self._claim.id)
            finally:
                if before is None:
                    del os.environ[_DISCOVERY]
                else:
                    os.environ[_DISCOVERY] = before
        # Invalid values: ConfigurationError (a ValueError), the simulator's sentence.
        # (No /rosout: rcl's logging publisher is per process, and two arms' "simulator" would clash.)
        self._sim = SimulatorNode(context=self._context, autostart=False, parameter_overrides=self._overrides,
                                  qos=RECORD_QOS, enable_rosout=False)
        if self._lockstep and not self._sim.has_parameter("lockstep"):
            raise RuntimeError("this twor_sim's simulator has no 'lockstep' parameter: "
                               "pass lockstep=False to simulated_arm() / twor_arm()")
        self._check_names(self._names)
        # Sample 0 went out when the simulator was built, before anyone listened: it is the
        # simulator's initial state. (In lockstep it goes out again, until answered.)
        t_ns, q, dq, tau = self._sim.state()
        self._rows.append((self._sim.start_time_ns + t_ns, *q, *dq, *tau))
        self._helper = _Helper(self, self._context, self._lockstep)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._sim)
        self._executor.add_node(self._helper)
        self._thread = threading.Thread(target=self._spin, name="twor_sim_arm_executor", daemon=True)
        self._thread.start()
        h = self._helper
        self._wait(lambda: self._sim.count_subscribers("/joint_states") >= 1
                   and h.count_publishers("/joint_states") >= 1  # both ends of the recorder matched
                   and h.reset_client.service_is_ready() and h.pause_client.service_is_ready(),
                   CONNECT_TIMEOUT, "the arm's nodes to connect")
        self._limit_ns = self._sim.run_until(0)  # held at t = 0 until the first run()
        self._sim.start()

    def _check_names(self, names) -> None:
        for name in names:
            if not self._sim.has_parameter(name) or name in _NOT_SIMULATOR:
                declared = self._sim.list_parameters([], 0).names
                known = ", ".join(sorted(p for p in declared if p not in _NOT_SIMULATOR))
                raise ValueError(f"unknown simulator parameter '{name}' "
                                 f"(the simulator's parameters: {known})")

    def _spin(self) -> None:
        while not self._stop.is_set():
            try:
                self._executor.spin_once(timeout_sec=0.05)
            except ExternalShutdownException:
                break
            except BaseException as e:  # a user's callback: stop, and raise it in the test's thread
                if not self._stop.is_set() and self._context.ok():
                    with self._cond:
                        self._error = e
                        self._cond.notify_all()
                break

    def _close(self) -> None:
        """Destroy everything made (also after a failed start); the first error is raised
        once all is cleaned up."""
        errors = []

        def attempt(fn: Callable, *args) -> None:
            try:
                fn(*args)
            except Exception as e:  # go on cleaning up
                errors.append(e)

        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10.0)
            if self._thread.is_alive():
                errors.append(RuntimeError("the arm's executor thread did not stop within 10 s"))
        nodes = [n for n in (*self._nodes, self._helper, self._sim) if n is not None]
        attempt(stop_threads, nodes)  # the runtime's stop order: the physics thread first
        for node in nodes:
            if self._executor is not None:
                attempt(self._executor.remove_node, node)
            attempt(node.destroy_node)
        if self._executor is not None:
            attempt(self._executor.shutdown)
        if self._context is not None and self._context.ok():
            attempt(lambda: rclpy.shutdown(context=self._context))
        if self._claim is not None:
            self._claim.release()
        if errors:
            raise errors[0]

    # ------------------------------------------------------------- executor callbacks
    def _on_sample(self, msg: JointState) -> None:
        row = _row(msg)
        with self._cond:
            # Not a copy (lockstep republishes a sample until answered, a pause once a second):
            if row != self._rows[-1]:
                self._rows.append(row)
                self._cond.notify_all()

    def _on_command(self, msg: Float64MultiArray) -> None:
        try:
            torque_pair(msg.data, what="effort command", error=ValueError)  # the simulator's rule
        except ValueError as e:
            with self._cond:
                self._rejected = (self._rejected[0] + 1, str(e))
            return
        with self._cond:
            self._answers += 1

    # --------------------------------------------------------------------- waiting
    def _check(self) -> None:
        if self._error is not None:
            raise RuntimeError(f"a callback in the arm's executor raised {self._error!r}; "
                               "the arm has stopped") from self._error
        if self._sim.failed or not self._context.ok():
            raise RuntimeError("the simulator's physics thread failed (see its log); the arm has stopped")

    def _wait(self, predicate: Callable[[], bool], timeout: float | None, what: str,
              check: Callable[[], None] = lambda: None) -> None:
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while not predicate():
                self._check()
                check()
                if deadline is not None and time.monotonic() > deadline:
                    raise RuntimeError(f"timed out after {timeout:g} s (wall) waiting for {what}")
                self._cond.wait(0.05)

    def _call(self, client, request, what: str):
        future = client.call_async(request)
        self._wait(future.done, SERVICE_TIMEOUT, f"the simulator to answer {what}")
        return future.result()

    # ------------------------------------------------------------------------ API
    @property
    def context(self):
        """The rclpy context to build your nodes on."""
        return self._context

    @property
    def node(self) -> Node:
        """A helper node in the arm's executor, for your own publishers and subscriptions."""
        return self._helper

    @property
    def domain_id(self) -> int:
        """The ROS domain this arm holds (no other arm on the machine has it)."""
        return self._claim.id

    @property
    def lockstep(self) -> bool:
        return self._lockstep

    def add_node(self, node: Node) -> None:
        """Run ``node`` (built on :attr:`context`) in the arm's executor; it is destroyed
        with the arm."""
        if node.context is not self._context:
            raise ValueError(f"node '{node.get_name()}' was built on another rclpy context; build it on "
                             f"the arm's: {type(node).__name__}(..., context=arm.context)")
        self._check()
        self._nodes.append(node)
        self._executor.add_node(node)

    def run(self, seconds: float) -> None:
        """Advance ``seconds`` of simulated time (rounded up to a sample boundary) and
        return once the sample there is recorded. In lockstep: exactly that many samples,
        each answered by the controller (the answer to the last one, at the new
        :attr:`time`, may still be on its way: it drives the next run's first period);
        raises :class:`NoAnswer` if one was not answered within ``lockstep_timeout`` (wall)."""
        seconds = float(seconds)
        if not 0.0 <= seconds < float("inf"):
            raise ValueError(f"run(seconds): seconds must be finite and >= 0 (got {seconds!r})")
        self._check()
        if self._paused:
            raise RuntimeError("the arm is paused: arm.set_paused(False) resumes it")
        start_ns, timeouts, answers = self._limit_ns, self._sim.lockstep_timeouts, self._answers
        rejected = self._rejected[0]
        limit = self._sim.run_until(start_ns + round(seconds * 1e9))
        self._limit_ns = limit
        stamp = self._sim.start_time_ns + limit

        timeout = float(self._sim.get_parameter("lockstep_timeout").value)
        progress = [len(self._rows), time.monotonic()]

        def no_answer() -> None:
            if self._sim.lockstep_timeouts > timeouts:
                raise NoAnswer(self._no_answer_message(seconds, start_ns, self._answers - answers,
                                                       self._rejected[0] - rejected))
            if len(self._rows) != progress[0]:
                progress[:] = [len(self._rows), time.monotonic()]
            elif timeout > 0.0 and time.monotonic() - progress[1] > STALL_TIMEOUT + timeout:
                raise RuntimeError(f"the simulator published no sample for {STALL_TIMEOUT + timeout:g} s "
                                   f"(wall) in run({seconds:g}) though lockstep_timeout is {timeout:g} s")

        if self._lockstep:
            self._wait(lambda: self._rows[-1][0] >= stamp, None, "", check=no_answer)
            no_answer()  # (gone on without the controller, to the limit: still an error)
        else:
            rtf = float(self._sim.get_parameter("real_time_factor").value)
            wall = FREE_RUN_SLACK + (seconds / rtf if rtf else seconds)
            self._wait(lambda: self._rows[-1][0] >= stamp, wall, f"the sample at t = {limit * 1e-9:g} s")

    def _no_answer_message(self, seconds: float, start_ns: int, answers: int, count: int) -> str:
        timeout = float(self._sim.get_parameter("lockstep_timeout").value)  # (as it was when it timed out)
        reason = self._rejected[1]
        if count:
            hint = f"{count} command(s) were rejected, the last because {reason}"
        elif not self._nodes:
            hint = "no node was added with arm.add_node()"
        elif answers == 0:
            hint = ("no command came at all: is your controller subscribed to joint_states and publishing "
                    "std_msgs/Float64MultiArray on effort_commands, one per sample?")
        else:
            hint = f"it answered {answers} sample(s) of this run, then stopped"
        return (f"no answer from the controller for {timeout:g} s (wall) in run({seconds:g}) from "
                f"t = {start_ns * 1e-9:g} s: in lockstep every joint_states sample needs a valid command "
                f"on effort_commands ({hint})")

    def _set_paused(self, flag: bool) -> None:
        response = self._call(self._helper.pause_client, SetBool.Request(data=flag), "~/set_paused")
        if not response.success:
            raise RuntimeError(f"the simulator refused ~/set_paused: {response.message}")

    @property
    def trajectory(self) -> Trajectory:
        """Every sample so far (see :class:`Trajectory`)."""
        with self._cond:
            rows = list(self._rows)
        stamps = np.array([r[0] for r in rows], dtype=np.int64) - self._sim.start_time_ns
        a = np.array([r[1:7] for r in rows], dtype=float).reshape(-1, 6)
        params = self._sim.arm_params
        return Trajectory(stamps * 1e-9, a[:, 0:2], a[:, 2:4], a[:, 4:6], params, stamps)

    def _state(self):
        t_ns, q, dq, _ = self._sim.state()
        return t_ns, np.array(q), np.array(dq)

    @property
    def positions(self) -> np.ndarray:
        """θ (rad) now: the last sample's (after :meth:`reset`, the initial ones)."""
        return self._state()[1]

    @property
    def velocities(self) -> np.ndarray:
        """θ̇ (rad/s) now."""
        return self._state()[2]

    @property
    def time(self) -> float:
        """Simulated seconds since the start."""
        return self._state()[0] * 1e-9

    def reset(self) -> None:
        """The simulator's ``~/reset``: back to the initial state, commands cleared (time
        runs on). Returns with :attr:`positions` the initial ones; in lockstep the reset
        state is the sample the next run starts from (published, and answered, then)."""
        self._check()
        response = self._call(self._helper.reset_client, Trigger.Request(), "~/reset")
        if not response.success:
            raise RuntimeError(f"the simulator refused ~/reset: {response.message}")

    def set_paused(self, flag: bool) -> None:
        """The simulator's ``~/set_paused``; :meth:`run` refuses to run while paused."""
        self._check()
        self._set_paused(bool(flag))
        self._paused = bool(flag)

    def set_parameters(self, **values) -> None:
        """Change simulator parameters at run time, all at once or none: an unknown or
        invalid one raises ``ValueError`` with the simulator's sentence."""
        self._check()
        params = [_ros_value(k, v) for k, v in values.items()]
        self._check_names([p.name for p in params])
        if params:
            result = self._sim.set_parameters_atomically(params)
            if not result.successful:
                raise ValueError(result.reason)
