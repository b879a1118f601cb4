"""The simulated arm of :func:`twor_sim.testing.simulated_arm`: one rclpy context, one executor
thread, the ``simulator`` node, a helper node (``arm.node``) and the user's nodes.

Between runs the simulator holds at a run limit (time stands still); :meth:`Arm.run` moves the limit on
and returns once the sample there is recorded. In lockstep (the default) every sample on the way is
answered by the controller first: the exact zero-delay sampled-data loop. An exception raised in a
callback stops the executor and is raised again by the arm's next call.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from ..ros.process.runtime import DEFAULT_QOS
from ..ros.simulator_node import SimulatorNode
from .domain import DomainClaim, claim_domain_id, isolated_context
from .parameters import check_simulator_names, ros_parameter, simulator_overrides
from .recording import Recorder, Recording
from .spinner import Spinner

__all__ = ["Arm", "Recording", "NoAnswer", "HelperNode", "RECORD_QOS"]

#: Wall seconds to wait for the ROS graph to connect, or a service to answer.
CONNECT_TIMEOUT = 30.0
#: Wall seconds to wait for a simulator service to answer.
SERVICE_TIMEOUT = 10.0
#: Lockstep: wall seconds beyond lockstep_timeout without a sample before a run gives up
#: (the simulator goes on without an answer after lockstep_timeout: this is a hang guard).
STALL_TIMEOUT = 30.0
#: Without lockstep: wall seconds a run may take beyond seconds / real_time_factor.
FREE_RUN_SLACK = 30.0


#: The arm's QoS (the simulator's topics, the recorder's subscription): reliable, deep enough to drop none.
RECORD_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


class NoAnswer(RuntimeError):
    """``run()`` in lockstep: the controller did not answer a sample within ``lockstep_timeout``."""


class HelperNode(Node):
    """``arm.node``: records every sample the simulator publishes and its truth (never dropping
    one: :data:`RECORD_QOS`), counts the controller's answers in lockstep, calls the
    simulator's ``~/reset`` and ``~/set_paused``. The user may add publishers and subscriptions."""

    def __init__(self, recorder: Recorder, context, lockstep: bool, truth_topic: str) -> None:
        super().__init__("twor_sim_test", context=context, enable_rosout=False)
        self.samples = self.create_subscription(JointState, "joint_states", recorder.on_sample, RECORD_QOS)
        self.truth = self.create_subscription(JointState, truth_topic, recorder.on_truth, RECORD_QOS)
        if lockstep:
            self.create_subscription(Float64MultiArray, "effort_commands", recorder.on_command, DEFAULT_QOS)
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
        self._lockstep, self._names, self._overrides = simulator_overrides(parameters)
        self._cond = threading.Condition()
        self._recorder: Recorder | None = None
        self._limit_ns = 0
        self._paused = False
        self._error: BaseException | None = None
        self._claim: DomainClaim | None = None
        self._context = None
        self._spinner: Spinner | None = None
        self._sim: SimulatorNode | None = None
        self._helper: HelperNode | None = None
        self._nodes: list[Node] = []  # the user's

    # ------------------------------------------------------------------ life cycle
    def __enter__(self) -> Arm:
        """Start the arm (its context, simulator and executor); on a failed start, everything
        made is destroyed before the error propagates."""
        try:
            self._start()
        except BaseException:
            self._close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self._close()

    def _start(self) -> None:
        self._claim = claim_domain_id()
        self._context = isolated_context(self._claim.id)  # discovery on LOCALHOST, whatever the env says
        self._spinner = Spinner(self._context, self._on_executor_error, name="twor_sim_arm_executor")
        # Invalid values: ConfigurationError (a ValueError), the simulator's sentence.
        # (No /rosout: rcl's logging publisher is per process, and two arms' "simulator" would clash.)
        self._sim = SimulatorNode(context=self._context, autostart=False, parameter_overrides=self._overrides,
                                  qos=RECORD_QOS, enable_rosout=False)
        self._spinner.add_node(self._sim)
        check_simulator_names(self._sim, self._names)
        # Sample 0 went out when the simulator was built, before anyone listened: it is the
        # simulator's initial state, as published (with sensor noise, beside the truth).
        # (In lockstep it goes out again, until answered.)
        stamp, q, dq, tau = self._sim.published_sample()
        _, true_q, true_dq, _ = self._sim.state()
        self._recorder = Recorder(self._cond, (stamp, *q, *dq, *tau), (*true_q, *true_dq))
        truth = self._sim.get_fully_qualified_name().rstrip("/") + "/true_joint_states"
        self._helper = HelperNode(self._recorder, self._context, self._lockstep, truth)
        self._spinner.add_node(self._helper)
        self._spinner.start()
        h = self._helper
        self._wait(lambda: self._sim.count_subscribers("/joint_states") >= 1
                   and h.count_publishers("/joint_states") >= 1  # both ends of the recorder matched
                   and self._sim.count_subscribers(truth) >= 1 and h.count_publishers(truth) >= 1
                   and h.reset_client.service_is_ready() and h.pause_client.service_is_ready(),
                   CONNECT_TIMEOUT, "the arm's nodes to connect")
        self._limit_ns = self._sim.run_until(0)  # held at t = 0 until the first run()
        self._sim.start()

    def _on_executor_error(self, e: BaseException) -> None:  # the executor's thread
        with self._cond:
            self._error = e
            self._cond.notify_all()

    def _close(self) -> None:
        """Destroy everything made (also after a failed start); the first error is raised
        once all is cleaned up."""
        errors = self._spinner.close() if self._spinner is not None else []
        if self._context is not None and self._context.ok():
            try:
                rclpy.shutdown(context=self._context)
            except Exception as e:
                errors.append(e)
        if self._claim is not None:
            self._claim.release()
        if errors:
            raise errors[0]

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

    def _call(self, client, request, what: str) -> None:
        """Call a simulator service; ``RuntimeError`` with its message if it refuses."""
        future = client.call_async(request)
        self._wait(future.done, SERVICE_TIMEOUT, f"the simulator to answer {what}")
        response = future.result()
        if not response.success:
            raise RuntimeError(f"the simulator refused {what}: {response.message}")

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
        self._spinner.add_node(node)

    def run(self, seconds: float) -> None:
        """Advance ``seconds`` of simulated time (rounded up to a sample boundary) and
        return once the sample there is recorded. In lockstep: exactly that many samples,
        each answered by the controller (the answer to the last one, at the new
        :attr:`time`, may still be on its way: it drives the next run's first period);
        raises :class:`NoAnswer` if one was not answered within ``lockstep_timeout`` (wall s;
        the arm's default :data:`~twor_sim.testing.parameters.LOCKSTEP_TIMEOUT`). Without
        lockstep the simulator runs on its own clock (``real_time_factor``) to the same
        boundary. Raises ``ValueError`` for ``seconds`` not finite and >= 0, ``RuntimeError``
        while paused."""
        seconds = float(seconds)
        if not 0.0 <= seconds < float("inf"):
            raise ValueError(f"run(seconds): seconds must be finite and >= 0 (got {seconds!r})")
        self._check()
        if self._paused:
            raise RuntimeError("the arm is paused: arm.set_paused(False) resumes it")
        rec = self._recorder
        start_ns, timeouts, answers = self._limit_ns, self._sim.lockstep_timeouts, rec.answers
        rejected = rec.rejected[0]
        limit = self._sim.run_until(start_ns + round(seconds * 1e9))
        self._limit_ns = limit
        stamp = self._sim.start_time_ns + limit

        timeout = float(self._sim.get_parameter("lockstep_timeout").value)
        progress = [len(rec.rows), time.monotonic()]

        def no_answer() -> None:
            if self._sim.lockstep_timeouts > timeouts:
                raise NoAnswer(self._no_answer_message(seconds, start_ns, rec.answers - answers,
                                                       rec.rejected[0] - rejected))
            if len(rec.rows) != progress[0]:
                progress[:] = [len(rec.rows), time.monotonic()]
            elif timeout > 0.0 and time.monotonic() - progress[1] > STALL_TIMEOUT + timeout:
                raise RuntimeError(f"the simulator published no sample for {STALL_TIMEOUT + timeout:g} s "
                                   f"(wall) in run({seconds:g}) though lockstep_timeout is {timeout:g} s")

        truth = self._sim.publishes_truth  # with sensor noise: wait for the truth of the last sample too

        def arrived() -> bool:
            last = rec.last_stamp_ns
            return last >= stamp and (not truth or rec.has_truth(last))

        if self._lockstep:
            self._wait(arrived, None, "", check=no_answer)
            no_answer()  # (gone on without the controller, to the limit: still an error)
        else:
            rtf = float(self._sim.get_parameter("real_time_factor").value)
            wall = FREE_RUN_SLACK + (seconds / rtf if rtf else seconds)
            self._wait(arrived, wall, f"the sample at t = {limit * 1e-9:g} s")

    def _no_answer_message(self, seconds: float, start_ns: int, answers: int, count: int) -> str:
        timeout = float(self._sim.get_parameter("lockstep_timeout").value)  # (as it was when it timed out)
        reason = self._recorder.rejected[1]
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

    @property
    def trajectory(self) -> Recording:
        """Every sample so far (see :class:`~twor_sim.testing.recording.Recording`)."""
        return self._recorder.recording(self._sim.start_time_ns, self._sim.arm_params)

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
        self._call(self._helper.reset_client, Trigger.Request(), "~/reset")

    def set_paused(self, flag: bool) -> None:
        """The simulator's ``~/set_paused``; :meth:`run` refuses to run while paused."""
        self._check()
        self._call(self._helper.pause_client, SetBool.Request(data=bool(flag)), "~/set_paused")
        self._paused = bool(flag)

    def set_parameters(self, **values) -> None:
        """Change simulator parameters at run time, all at once or none: an unknown or
        invalid one raises ``ValueError`` with the simulator's sentence."""
        self._check()
        params = [ros_parameter(k, v) for k, v in values.items()]
        check_simulator_names(self._sim, [p.name for p in params])
        if params:
            result = self._sim.set_parameters_atomically(params)
            if not result.successful:
                raise ValueError(result.reason)
