"""ROS 2 node ``simulator``: the simulated 2R arm (``ros2 run twor_sim simulator_node``).

A thin shell over :class:`twor_sim.sim.simulation.Simulator` (physics, commands, limits), the
time modes of :mod:`twor_sim.sim.pacing` (when to step, publish and take commands) and
:class:`twor_sim.sim.health.HealthMonitor` (what ``/diagnostics`` says, and when); parameters
in :mod:`twor_sim.ros.simulator_params`; what an in-process driver reads, and its run limit, in
:mod:`twor_sim.ros.simulator_extras`; its services and its status (``/diagnostics``, the
command status log) in :mod:`twor_sim.ros.simulator_services`. Topics and services:
docs/interface.md.

Threads: physics runs on a :class:`~twor_sim.sim.physics_thread.PhysicsThread` (steady clock):
at each look (:meth:`SimulatorNode._tick`) the node carries out the time mode's
:class:`~twor_sim.sim.pacing.Plan`; a change (parameters, pause, reset) wakes it. Commands
come in on the node's :class:`~twor_sim.ros.answer_path.AnswerPath` (a thread waiting on the
command subscriptions alone, or shared by a fleet's nodes; in lockstep it steps and publishes
the next sample at once, so the round trip touches nothing else of the node); the executor
handles services, parameters and the 1 Hz diagnostics. One lock guards the Simulator and the mode, held for
one plan (or one command) at a time, so commands act at sample boundaries. A diverged
state (StateDiverged) pauses the node until ``~/reset``; if the physics or the command
thread dies otherwise, the node logs it (FATAL) and shuts its context down (exit status 1).
"""

from __future__ import annotations

import threading
import time
import traceback

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from ..names import SIMULATOR
from ..sim.health import HealthMonitor, plan_warnings
from ..sim.joint_commands import efforts_by_name
from ..sim.physics_thread import STOP_WAIT, PhysicsThread
from ..sim.sensors import Sensors
from ..sim.simulation import CommandRejected, Simulator, StateDiverged
from ..sim.time_modes import Plan
from . import signals
from .answer_path import NO_PUBLISHER_EVENTS, AnswerPath, AnswerThread
from .binding import ConfigurationError, ParameterBinding
from .runtime import DEFAULT_QOS, CountedLock, register_stop, run_node
from .sample_output import SampleOutput
from .simulator_extras import SimulatorExtras
from .simulator_params import SPECS, NodeConfig, build_config
from .simulator_services import SimulatorServices

__all__ = ["SimulatorNode", "main", "SPECS", "build_config"]

#: Most steps run between checks for a stop request (long samples must not delay shutdown).
STOP_CHECK_STEPS = 10_000
#: At most one warning of the physics thread's plans (fell behind, no answer) this often.
WARN_EVERY_NS = 5_000_000_000


class SimulatorNode(SimulatorServices, SimulatorExtras, Node):
    """The ``simulator`` node. ``kwargs`` go to :class:`rclpy.node.Node` (context,
    parameter_overrides, namespace, ...). Raises :class:`ConfigurationError` for invalid
    parameters, before creating any topic. ``physics``: a
    :class:`~twor_sim.sim.physics_thread.PhysicsThread` shared with other simulators (its owner
    starts and stops it); by default the node runs its own. ``answers``: an
    :class:`~twor_sim.ros.answer_path.AnswerThread` taking the command topics, shared with
    other nodes (its owner starts and stops it); by default a thread of the node's own."""

    def __init__(self, *, node_name: str = SIMULATOR, autostart: bool = True,
                 qos: QoSProfile | None = None, physics: PhysicsThread | None = None,
                 answers: AnswerThread | None = None, **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self._stop = threading.Event()
        self._failed = False
        self._physics = self._member = self._answers = None
        try:
            self._binding = ParameterBinding(self, SPECS, build_config, apply=self._apply)
        except ConfigurationError:
            super().destroy_node()  # never half-start: leave nothing in the ROS graph
            raise
        cfg: NodeConfig = self._binding.config
        self._cfg = cfg
        self._lock = CountedLock()  # executor callbacks take it counted: fast mode lets them in
        self._sim = Simulator(cfg.sim)
        self._sim.schedule = cfg.timing.schedule  # the sample boundaries command_delay counts
        self._sensors = Sensors(cfg.sim.sensors)  # what joint_states carries (noise, resolution)
        self._paused = False
        self._limit_step: int | None = None  # run_until: halt at this step
        self._schedule = cfg.timing.schedule
        self._start_ns = 0 if cfg.publish_clock else self.get_clock().now().nanoseconds
        self._last_status = self._sim.command_status
        self._health = HealthMonitor()
        self._quiet_until_ns = 0  # the plan's warnings (fell behind, no answer): not before this

        qos = qos or DEFAULT_QOS
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", qos,
                                               event_callbacks=NO_PUBLISHER_EVENTS)
        self._out = SampleOutput(self, qos, cfg.joint_names, cfg.publish_clock)
        self._describe(cfg)
        # Every command input goes on the answer path (same lockstep answer rules for each).
        self._answers = AnswerPath(self, "twor_sim_commands", thread=answers,
                                   on_error=lambda e: self._fail(e, "command thread"))
        self._answers.subscribe(Float64MultiArray, "effort_commands", self._on_command, qos)
        self._answers.subscribe(JointState, "joint_commands", self._on_joint_command, qos)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/set_paused", self._on_set_paused)
        self.create_timer(1.0, self._on_diagnostics_timer)

        self._own_physics = physics is None
        self._physics = PhysicsThread() if physics is None else physics
        register_stop(self, self.stop_physics, ask=self._ask_stop)  # the runtime's stop order: first
        # A shared physics thread: every arm on one wall-time grid, so it wakes once per sample.
        self._mode = cfg.timing.mode(time.monotonic_ns(), aligned=not self._own_physics)
        self._publish_sample()  # the initial state, at t = 0
        self.get_logger().info(f"simulating 2R arm: {cfg.summary()}")
        self._answers.start()  # commands are taken from now on, started or not (as on an executor)
        if autostart:
            self.start()

    # ---------------------------------------------------------------------- callbacks
    def _on_command(self, msg: Float64MultiArray) -> None:
        self._take_command(msg.data)

    def _take_command(self, data) -> None:
        """A command from either input (``effort_commands``, ``joint_commands``), on the answer path."""
        with self._lock.counted():
            now = time.monotonic_ns()
            if not self._mode.takes_command(now):
                return  # lockstep: not an answer (e.g. to a copy of the waiting sample)
            try:
                self._sim.set_command(data)
            except CommandRejected as e:
                self.get_logger().warning(f"rejected effort command: {e}; keeping the previous command",
                                          throttle_duration_sec=1.0)
                return
            n = self._mode.answered(now, self._sim.steps, self._halted())
            if n:
                self._advance(n)
            self._report_status()
        if n == 0:
            self._wake()

    def _on_joint_command(self, msg: JointState) -> None:
        """``joint_commands``: efforts by joint name (ros2_control's topic hardware interface),
        handed to the ``effort_commands`` path: the same validation, limits, timeout and
        lockstep answers."""
        try:
            effort = efforts_by_name(self._cfg.joint_names, msg.name, msg.position, msg.velocity, msg.effort)
        except CommandRejected as e:
            self.get_logger().warning(f"rejected joint command: {e}; keeping the previous command",
                                      throttle_duration_sec=1.0)
            return
        if effort is None:  # every effort NaN: ros2_control's "no command", nothing taken (joint_commands.py)
            return
        self._take_command(effort)

    def _describe(self, cfg: NodeConfig) -> None:
        sim = cfg.sim
        self._out.describe(sim.params, cfg.joint_names, sim.effort_limits, sim.position_limits)

    def _apply(self, cfg: NodeConfig) -> None:
        """A run-time parameter change, already validated as a whole."""
        with self._lock.counted():
            self._sim.reconfigure(cfg.sim)
            self._sensors.reconfigure(cfg.sim.sensors)
            if cfg.timing != self._cfg.timing:
                self._schedule = cfg.timing.schedule
                self._sim.schedule = self._schedule
                self._mode.retime(cfg.timing)
            self._out.rename(cfg.joint_names)
            self._cfg = cfg
        self._describe(cfg)
        self._wake()

    # ------------------------------------------------------------------ physics thread
    def _republish(self) -> None:
        """The last sample again, unchanged (lock held)."""
        self._out.republish()

    def _publish_sample(self) -> None:
        """Publish the state and the torque of the step that led to it (lock held, or before start)."""
        self._out.publish(self._sim, self._sensors, self._start_ns + self._sim.time_ns)
        self._mode.published(time.monotonic_ns())

    def _advance(self, n: int) -> None:
        """Run ``n`` steps (not past the run limit), publishing each sample boundary (lock held)."""
        sim, schedule = self._sim, self._schedule
        if self._limit_step is not None:
            n = min(n, self._limit_step - sim.steps)
        while n > 0:
            k = min(n, schedule.next_publish_step(sim.steps) - sim.steps)
            n -= k
            chunked = k > STOP_CHECK_STEPS  # (else one step() call: all or nothing by itself)
            if chunked:
                sim.mark()  # a fault in a later chunk goes back to this sample boundary
            while k > 0:  # in chunks, so that a stop request is seen within a long sample
                if self._stop.is_set():
                    return
                chunk = min(k, STOP_CHECK_STEPS)
                try:
                    sim.step(chunk)
                except StateDiverged as e:  # nothing of the sample kept; held (paused) until ~/reset
                    self.get_logger().error(f"{e}; paused until ~/reset")
                    self._diagnose()
                    return
                k -= chunk
            if chunked:
                sim.unmark()
            if schedule.is_publish_step(sim.steps):
                self._publish_sample()

    def _fail(self, error: BaseException, what: str = "physics thread") -> None:
        if self._stop.is_set() or not self.context.ok():
            return  # shutting down: a consequence of that (e.g. publishing on a closed context)
        self._failed = True
        self.get_logger().fatal(f"{what} failed: {error!r}; shutting down\n{traceback.format_exc()}")
        self.context.try_shutdown()

    def _tick(self) -> int | None:
        """One look: carry out the mode's plan; the wall time (monotonic ns) of the next, None: when woken."""
        if self._stop.is_set():
            return None  # stopping: no more looks (not one at once after another, in fast mode)
        with self._lock:
            plan: Plan = self._mode.plan(time.monotonic_ns(), self._sim.steps, self._halted())
            if plan.republish:
                self._republish()
            if plan.publish:
                self._publish_sample()
            if plan.steps:
                self._advance(plan.steps)
            self._report_status()
            trouble = plan.dropped or plan.timed_out  # (healthy: this one test per look)
            if trouble:
                self._health.dropped(time.monotonic_ns(), plan.dropped)  # (0: none)
                self._diagnose()
        if trouble and time.monotonic_ns() >= self._quiet_until_ns:
            # Throttled here, not by rclpy's throttle, which inspects the caller's frame and
            # source on every call: ~0.1 ms a look, on a physics thread already behind.
            self._quiet_until_ns = time.monotonic_ns() + WARN_EVERY_NS
            for warning in plan_warnings(plan, self._cfg.sim.physics_rate, self._cfg.timing.lockstep_timeout):
                self.get_logger().warning(warning)
        return plan.wake_ns

    def start(self) -> None:
        """Start simulating (when built with ``autostart=False``)."""
        if self._member is None:
            self._member = self._physics.add(self._tick, self._fail, lambda: self._lock.waiting > 0)
        if self._own_physics:
            self._physics.start()

    def _wake(self) -> None:
        """Something changed: the physics thread looks again at once."""
        if self._member is not None:
            self._physics.wake(self._member)

    def _ask_stop(self) -> None:
        """Ask this node's threads to stop, without waiting (:meth:`stop_physics` waits)."""
        self._stop.set()  # a tick in flight ends at its next chunk of steps
        if self._answers is not None:
            self._answers.ask_stop()
        if self._own_physics and self._physics is not None:
            self._physics.ask_stop()

    def stop_physics(self) -> None:
        """Stop simulating; returns once no tick of this node runs (its own physics thread
        joined), so nothing of it publishes after this: every thread asked at once, then
        waited for, all within one :data:`~twor_sim.sim.physics_thread.STOP_WAIT`. Idempotent."""
        self._ask_stop()
        deadline = time.monotonic() + STOP_WAIT
        if self._answers is not None:
            self._answers.stop(max(0.0, deadline - time.monotonic()))
            signals.trace("answer path joined")
        if self._member is not None:
            self._physics.remove(self._member, max(0.0, deadline - time.monotonic()))  # a tick in flight
            signals.trace("removed from the physics thread")
        if self._own_physics and self._physics is not None:
            self._physics.stop(max(0.0, deadline - time.monotonic()))
            signals.trace("physics thread joined")

    def destroy_node(self) -> None:
        self.stop_physics()
        super().destroy_node()


def main(args=None) -> None:
    run_node(SimulatorNode, SIMULATOR, args)


if __name__ == "__main__":
    main()
