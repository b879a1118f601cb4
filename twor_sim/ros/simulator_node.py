"""ROS 2 node ``simulator``: the simulated 2R arm (``ros2 run twor_sim simulator_node``).

A thin shell over :class:`twor_sim.sim.simulation.Simulator` (physics, commands, limits), the
time modes of :mod:`twor_sim.sim.pacing` (when to step, publish and take commands) and
:class:`twor_sim.sim.health.HealthMonitor` (what ``/diagnostics`` says, and when); parameters
in :mod:`twor_sim.ros.simulator_params`. Topics and services: interface.md.

Threads: physics runs on a :class:`~twor_sim.sim.physics_thread.PhysicsThread` (steady clock):
at each look (:meth:`SimulatorNode._tick`) the node carries out the time mode's
:class:`~twor_sim.sim.pacing.Plan`; a change (parameters, pause, reset) wakes it. The executor
handles commands, services, parameters and the 1 Hz diagnostics. One lock guards the
Simulator and the mode, held for one plan at a time, so commands act at sample boundaries.
A diverged state (StateDiverged) pauses the node until ``~/reset``; if the physics thread
dies otherwise, the node logs it (FATAL) and shuts its context down (exit status 1).
"""

from __future__ import annotations

import threading
import time
import traceback

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from ..model.dynamics import ArmParams
from ..sim.health import HealthMonitor, command_status_log, plan_warnings
from ..sim.pacing import Hold, Plan
from ..sim.physics_thread import PhysicsThread
from ..sim.simulation import CommandRejected, Simulator, StateDiverged
from ..stamps import ns_to_sec_nanosec
from .diagnostics import diagnostic_array
from .params import ConfigurationError, ParameterBinding
from .runtime import DEFAULT_QOS, CountedLock, register_stop, run_node
from .simulator_params import SPECS, NodeConfig, build_config

__all__ = ["SimulatorNode", "main", "SPECS", "build_config"]

#: Most steps run between checks for a stop request (long samples must not delay shutdown).
STOP_CHECK_STEPS = 10_000


class SimulatorNode(Node):
    """The ``simulator`` node. ``kwargs`` go to :class:`rclpy.node.Node` (context,
    parameter_overrides, namespace, ...). Raises :class:`ConfigurationError` for invalid
    parameters, before creating any topic. ``physics``: a
    :class:`~twor_sim.sim.physics_thread.PhysicsThread` shared with other simulators (its owner
    starts and stops it); by default the node runs its own."""

    def __init__(self, *, node_name: str = "simulator", autostart: bool = True,
                 qos: QoSProfile | None = None, physics: PhysicsThread | None = None, **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self._stop = threading.Event()
        self._failed = False
        self._physics = self._member = None
        try:
            self._binding = ParameterBinding(self, SPECS, build_config, apply=self._apply)
        except ConfigurationError:
            super().destroy_node()  # never half-start: leave nothing in the ROS graph
            raise
        cfg: NodeConfig = self._binding.config
        self._cfg = cfg
        self._lock = CountedLock()  # executor callbacks take it counted: fast mode lets them in
        self._sim = Simulator(cfg.sim)
        self._paused = False
        self._limit_step: int | None = None  # run_until: hold at this step
        self._schedule = cfg.timing.schedule
        self._start_ns = 0 if cfg.publish_clock else self.get_clock().now().nanoseconds
        self._last_status = self._sim.command_status
        self._health = HealthMonitor()

        qos = qos or DEFAULT_QOS
        self._js_pub = self.create_publisher(JointState, "joint_states", qos)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", qos)
        self._clock_pub = self.create_publisher(Clock, "/clock", qos) if cfg.publish_clock else None
        self.create_subscription(Float64MultiArray, "effort_commands", self._on_command, qos)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/set_paused", self._on_set_paused)
        self.create_timer(1.0, self._on_diagnostics_timer)

        self._msg = JointState()
        self._msg.name = list(cfg.joint_names)
        self._clock_msg = Clock()
        self._own_physics = physics is None
        self._physics = PhysicsThread() if physics is None else physics
        register_stop(self, self.stop_physics)  # the runtime's stop order: before any node is destroyed
        self._mode = cfg.timing.mode(time.monotonic_ns())
        self._publish_sample()  # the initial state, at t = 0
        self.get_logger().info(f"simulating 2R arm: {cfg.summary()}")
        if autostart:
            self.start()

    # ----------------------------------------------------------------- read-only view
    def state(self) -> tuple[int, tuple[float, float], tuple[float, float], tuple[float, float]]:
        """(simulated time ns, θ, θ̇, torque of the last step) now, read consistently."""
        with self._lock:
            s = self._sim
            return s.time_ns, s.positions, s.velocities, s.last_applied_effort

    @property
    def arm_params(self) -> ArmParams:
        """The arm simulated now (``masses``, ``lengths``, ``gravity``)."""
        return self._cfg.sim.params

    @property
    def failed(self) -> bool:
        """True once the physics thread has died of an unexpected error (context shut down)."""
        return self._failed

    @property
    def start_time_ns(self) -> int:
        """Stamp of simulated time 0 (0 with ``publish_clock``, else the start wall time)."""
        return self._start_ns

    @property
    def time_ns(self) -> int:
        """Simulated time now (integer ns since the start)."""
        with self._lock:
            return self._sim.time_ns

    @property
    def lockstep_timeouts(self) -> int:
        """How often lockstep went on without an answer (lockstep_timeout)."""
        return self._mode.timeouts

    # --------------------------------------------------------------------- run limit
    def run_until(self, time_ns: int | None) -> int | None:
        """Simulate up to simulated time ``time_ns`` (rounded up to a sample boundary) and
        hold there, as if paused but republishing nothing; None lifts the limit. Returns the
        simulated time (ns) of the boundary. For in-process drivers (``twor_sim.testing``)."""
        with self._lock.counted():
            was_held = self._held()
            if time_ns is None:
                self._limit_step = None
            else:
                step = self._sim.first_step_at(time_ns)
                self._limit_step = self._schedule.first_publish_step_at_or_after(step)
            if was_held and self._held() is None:
                self._mode.resume(time.monotonic_ns(), self._sim.steps)
            limit = None if self._limit_step is None else self._sim.steps_to_ns(self._limit_step)
        self._wake()
        return limit

    def _held(self) -> str | None:
        if self._paused or self._sim.fault is not None:  # a fault pauses until ~/reset
            return Hold.PAUSED
        if self._limit_step is not None and self._sim.steps >= self._limit_step:
            return Hold.LIMIT
        return None

    # ---------------------------------------------------------------------- callbacks
    def _on_command(self, msg: Float64MultiArray) -> None:
        with self._lock.counted():
            now = time.monotonic_ns()
            if not self._mode.takes_command(now):
                return  # lockstep: not an answer (e.g. to a copy of the waiting sample)
            try:
                self._sim.set_command(msg.data)
            except CommandRejected as e:
                self.get_logger().warning(f"rejected effort command: {e}; keeping the previous command",
                                          throttle_duration_sec=1.0)
                return
            n = self._mode.answered(now, self._sim.steps, self._held())
            if n:
                self._advance(n)
            self._report_status()
        if n == 0:
            self._wake()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._lock.counted():
            was, now = self._held(), time.monotonic_ns()
            self._sim.reset()
            self._mode.reset(now)
            if was is not None and self._held() is None:  # it was the fault: running again
                self._mode.resume(now, self._sim.steps)
            self._last_status = self._sim.command_status
            self._diagnose()
        self._wake()
        response.success = True
        response.message = "state reset to initial_positions / initial_velocities; commands cleared"
        self.get_logger().info(response.message)
        return response

    def _on_set_paused(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        with self._lock.counted():
            was = self._held()
            self._paused = bool(request.data)
            if was is not None and self._held() is None:
                self._mode.resume(time.monotonic_ns(), self._sim.steps)
            self._diagnose()
        self._wake()
        response.success = True
        response.message = "paused" if self._paused else "running"
        return response

    def _apply(self, cfg: NodeConfig) -> None:
        """A run-time parameter change, already validated as a whole."""
        with self._lock.counted():
            self._sim.reconfigure(cfg.sim)
            if cfg.timing != self._cfg.timing:
                self._schedule = cfg.timing.schedule
                self._mode.retime(cfg.timing)
            self._msg.name = list(cfg.joint_names)
            self._cfg = cfg
        self._wake()

    def _report_status(self) -> None:
        status = self._sim.command_status
        if status == self._last_status:
            return
        line = command_status_log(self._last_status, status, self._cfg.sim.command_timeout)
        self._last_status = status
        if line is not None and line[0] == "warning":  # throttled: a wall-clock controller in fast mode
            self.get_logger().warning(line[1], throttle_duration_sec=5.0)
        elif line is not None:
            self.get_logger().info(line[1], throttle_duration_sec=5.0)
        self._diagnose()

    def _diagnose(self, periodic: bool = False) -> None:
        """Publish the status on /diagnostics if it changed, or ``periodic`` (lock held)."""
        status = self._health.check(time.monotonic_ns(), self._sim, self._mode, self._cfg.timing,
                                    self._paused, periodic)
        if status is not None:
            self._diag_pub.publish(diagnostic_array(status, self.get_fully_qualified_name(),
                                                    self.get_clock().now().to_msg()))

    def _on_diagnostics_timer(self) -> None:
        with self._lock.counted():
            self._diagnose(periodic=True)

    # ------------------------------------------------------------------ physics thread
    def _republish(self) -> None:
        """The last sample again, unchanged (lock held)."""
        self._js_pub.publish(self._msg)
        if self._clock_pub is not None:
            self._clock_pub.publish(self._clock_msg)

    def _publish_sample(self) -> None:
        """Publish the state and the torque of the step that led to it (lock held, or before start)."""
        sim, msg = self._sim, self._msg
        ns = self._start_ns + sim.time_ns
        sec, nanosec = ns_to_sec_nanosec(ns)
        stamp = Time(sec=sec, nanosec=nanosec)  # 0.8 µs, not 5 µs via rclpy.time
        msg.header.stamp = stamp
        msg.position = list(sim.positions)
        msg.velocity = list(sim.velocities)
        msg.effort = list(sim.last_applied_effort)
        self._clock_msg.clock = stamp
        self._republish()
        self._mode.published(time.monotonic_ns())

    def _advance(self, n: int) -> None:
        """Run ``n`` steps (not past the run limit), publishing each sample boundary (lock held)."""
        sim, schedule = self._sim, self._schedule
        if self._limit_step is not None:
            n = min(n, self._limit_step - sim.steps)
        while n > 0:
            k = min(n, schedule.next_publish_step(sim.steps) - sim.steps)
            n -= k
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
            sim.unmark()
            if schedule.is_publish_step(sim.steps):
                self._publish_sample()

    def _fail(self, error: BaseException) -> None:
        if self._stop.is_set() or not self.context.ok():
            return  # shutting down: a consequence of that (e.g. publishing on a closed context)
        self._failed = True
        self.get_logger().fatal(f"physics thread failed: {error!r}; shutting down\n{traceback.format_exc()}")
        self.context.try_shutdown()

    def _tick(self) -> int | None:
        """One look: carry out the mode's plan; the wall time (monotonic ns) of the next, None: when woken."""
        with self._lock:
            plan: Plan = self._mode.plan(time.monotonic_ns(), self._sim.steps, self._held())
            if plan.republish:
                self._republish()
            if plan.publish:
                self._publish_sample()
            if plan.steps:
                self._advance(plan.steps)
            self._report_status()
            if plan.dropped or plan.timed_out:
                self._health.dropped(time.monotonic_ns(), plan.dropped)  # (0: none)
                self._diagnose()
        for warning in plan_warnings(plan, self._cfg.sim.physics_rate, self._cfg.timing.lockstep_timeout):
            self.get_logger().warning(warning, throttle_duration_sec=5.0)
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

    def stop_physics(self) -> None:
        """Stop simulating; returns once no tick of this node runs (its own physics thread
        joined), so nothing of it publishes after this. Idempotent."""
        self._stop.set()
        if self._member is not None:
            self._physics.remove(self._member)  # waits out a tick in flight
        if self._own_physics and self._physics is not None:
            self._physics.stop()

    def destroy_node(self) -> None:
        self.stop_physics()
        super().destroy_node()


def main(args=None) -> None:
    run_node(SimulatorNode, "simulator", args)


if __name__ == "__main__":
    main()
