"""ROS 2 node ``simulator``: the simulated 2R arm (``ros2 run twor_sim simulator_node``).

A thin shell over :class:`twor_sim.simulation.Simulator` (physics, commands, limits) and
the time modes of :mod:`twor_sim.pacing` (real time, as fast as possible, lockstep: when to
step, publish and take commands); its parameters are :mod:`twor_sim.simulator_params`.
Subscribes ``effort_commands``, publishes ``joint_states`` (stamped start time + simulated
time) and ``/clock`` with ``publish_clock``, serves ``~/reset`` and ``~/set_paused``.

Threads: physics runs in its own thread on the steady clock. At each look it asks the time
mode for a :class:`~twor_sim.pacing.Plan` (steps, what to republish, when to look again),
carries it out and sleeps until then or until woken (an Event: parameter change, pause,
reset, shutdown). The executor handles commands, services and parameters. One lock guards
the Simulator and the mode, held for one plan at a time, so commands act at sample
boundaries (a zero-order hold over a publish period: closed loops are deterministic). In
lockstep the answer's callback runs the sample itself when it is due (no hand-over).
If the physics thread dies, the node logs it (FATAL) and shuts its context down: the
process exits with status 1 (:mod:`twor_sim.node_runtime`), never runs on without physics.
"""

from __future__ import annotations

import threading
import time
import traceback
from contextlib import contextmanager

from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from .node_runtime import DEFAULT_QOS, run_node
from .pacing import Hold, Plan
from .physics_thread import PhysicsThread
from .ros_params import ConfigurationError, ParameterBinding
from .simulation import CommandRejected, CommandStatus, Simulator
from .simulator_params import SPECS, NodeConfig, build_config

__all__ = ["SimulatorNode", "main", "SPECS", "build_config"]

#: Most steps run between checks for a stop request (long samples must not delay shutdown).
STOP_CHECK_STEPS = 10_000


class SimulatorNode(Node):
    """The ``simulator`` node. ``kwargs`` go to :class:`rclpy.node.Node` (context,
    parameter_overrides, namespace, ...). Raises :class:`ConfigurationError` for invalid
    parameters, before creating any topic. ``physics``: a
    :class:`~twor_sim.physics_thread.PhysicsThread` shared with other simulators (its owner
    starts and stops it); by default the node runs its own."""

    def __init__(self, *, node_name: str = "simulator", autostart: bool = True,
                 qos: QoSProfile | None = None, physics: PhysicsThread | None = None, **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self._stop = threading.Event()
        self._failed = False
        self._waiting = 0  # executor callbacks waiting for the lock (fast mode lets them in)
        self._waiting_lock = threading.Lock()
        self._physics = self._member = None
        try:
            self._binding = ParameterBinding(self, SPECS, build_config, apply=self._apply)
        except ConfigurationError:
            super().destroy_node()  # never half-start: leave nothing in the ROS graph
            raise
        cfg: NodeConfig = self._binding.config
        self._cfg = cfg
        self._lock = threading.Lock()
        self._sim = Simulator(cfg.sim)
        self._paused = False
        self._limit_step: int | None = None  # run_until: hold at this step
        self._schedule = cfg.timing.schedule
        self._start_ns = 0 if cfg.publish_clock else self.get_clock().now().nanoseconds
        self._last_status = self._sim.command_status

        qos = qos or DEFAULT_QOS
        self._js_pub = self.create_publisher(JointState, "joint_states", qos)
        self._clock_pub = self.create_publisher(Clock, "/clock", qos) if cfg.publish_clock else None
        self.create_subscription(Float64MultiArray, "effort_commands", self._on_command, qos)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/set_paused", self._on_set_paused)

        self._msg = JointState()
        self._msg.name = list(cfg.joint_names)
        self._clock_msg = Clock()
        self._own_physics = physics is None
        self._physics = PhysicsThread() if physics is None else physics
        self._mode = cfg.timing.mode(time.monotonic_ns())
        self._publish_sample()  # the initial state, at t = 0
        s, t = cfg.sim, cfg.timing
        speed = "as fast as possible" if t.real_time_factor == 0.0 else f"real time x{t.real_time_factor:g}"
        self.get_logger().info(
            f"simulating 2R arm: {s.integrator} at {s.physics_rate:g} Hz, joint_states at "
            f"{t.publish_rate:g} Hz, {speed}{', lockstep' if t.lockstep else ''} "
            f"(wait_for_command={str(s.wait_for_command).lower()}, "
            f"publish_clock={str(cfg.publish_clock).lower()})")
        if autostart:
            self.start()

    # ----------------------------------------------------------------- read-only view
    @property
    def simulator(self) -> Simulator:
        """The simulator (hold :attr:`lock` to read it consistently while running)."""
        return self._sim

    @property
    def lock(self) -> threading.Lock:
        return self._lock

    @property
    def failed(self) -> bool:
        """True once the physics thread has died of an unexpected error (the node has then
        shut its context down)."""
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
        with self._locked():
            was_held = self._held()
            if time_ns is None:
                self._limit_step = None
            else:
                step = -(-time_ns * self._sim.config.physics_rate // 1_000_000_000)
                self._limit_step = self._schedule.first_publish_step_at_or_after(max(int(step), 0))
            if was_held and self._held() is None:
                self._mode.resume(time.monotonic_ns(), self._sim.steps)
            limit = None if self._limit_step is None else self._sim.steps_to_ns(self._limit_step)
        self._wake()
        return limit

    def _held(self) -> str | None:
        if self._paused:
            return Hold.PAUSED
        if self._limit_step is not None and self._sim.steps >= self._limit_step:
            return Hold.LIMIT
        return None

    # ---------------------------------------------------------------------- callbacks
    @contextmanager
    def _locked(self):
        """The lock, for executor callbacks: counted while waiting, so that the physics
        thread in fast mode hands the lock over at the next sample boundary."""
        with self._waiting_lock:
            self._waiting += 1
        try:
            self._lock.acquire()
        finally:
            with self._waiting_lock:
                self._waiting -= 1
        try:
            yield
        finally:
            self._lock.release()

    def _on_command(self, msg: Float64MultiArray) -> None:
        with self._locked():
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
        with self._locked():
            self._sim.reset()
            self._mode.reset(time.monotonic_ns())
            self._last_status = self._sim.command_status
        self._wake()
        response.success = True
        response.message = "state reset to initial_positions / initial_velocities; commands cleared"
        self.get_logger().info(response.message)
        return response

    def _on_set_paused(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        with self._locked():
            was = self._held()
            self._paused = bool(request.data)
            if was is not None and self._held() is None:
                self._mode.resume(time.monotonic_ns(), self._sim.steps)
        self._wake()
        response.success = True
        response.message = "paused" if self._paused else "running"
        return response

    def _apply(self, cfg: NodeConfig) -> None:
        """A run-time parameter change, already validated as a whole."""
        with self._locked():
            s = cfg.sim
            self._sim.reconfigure(params=s.params, integrator=s.integrator, damping=s.damping,
                                  effort_limits=s.effort_limits, command_timeout=s.command_timeout,
                                  initial_positions=s.initial_positions,
                                  initial_velocities=s.initial_velocities)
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
        previous, self._last_status = self._last_status, status
        if status == CommandStatus.TIMED_OUT:
            self.get_logger().warning(
                f"no valid effort command for {self._cfg.sim.command_timeout:g} s (simulated): applying zero torque",
                throttle_duration_sec=5.0)  # (in fast mode a wall-clock controller flips this often)
        elif status == CommandStatus.ACTIVE and previous == CommandStatus.TIMED_OUT:
            self.get_logger().info("effort commands resumed", throttle_duration_sec=5.0)
        elif status == CommandStatus.ACTIVE and previous == CommandStatus.HELD:
            self.get_logger().info("first effort command received: releasing the hold")

    # ------------------------------------------------------------------ physics thread
    def _republish(self) -> None:
        """The last sample again, unchanged (lock held)."""
        self._js_pub.publish(self._msg)
        if self._clock_pub is not None:
            self._clock_pub.publish(self._clock_msg)

    def _publish_sample(self) -> None:
        """Publish the current state and the torque of the step that led to it (lock held,
        or before the thread starts)."""
        sim, msg = self._sim, self._msg
        ns = self._start_ns + sim.time_ns
        stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)  # 0.8 µs, not 5 µs via rclpy.time
        msg.header.stamp = stamp
        msg.position = list(sim.positions)
        msg.velocity = list(sim.velocities)
        msg.effort = list(sim.last_applied_effort)
        self._clock_msg.clock = stamp
        self._republish()
        self._mode.published(time.monotonic_ns())

    def _advance(self, n: int) -> None:
        """Run ``n`` steps (never past the run limit), publishing at every sample boundary
        (lock held)."""
        sim, schedule = self._sim, self._schedule
        if self._limit_step is not None:
            n = min(n, self._limit_step - sim.steps)
        while n > 0:
            k = min(n, schedule.next_publish_step(sim.steps) - sim.steps)
            n -= k
            while k > 0:  # in chunks, so that a stop request is seen within a long sample
                if self._stop.is_set():
                    return
                chunk = min(k, STOP_CHECK_STEPS)
                sim.step(chunk)
                k -= chunk
            if schedule.is_publish_step(sim.steps):
                self._publish_sample()

    def _fail(self, error: BaseException) -> None:
        if self._stop.is_set() or not self.context.ok():
            return  # shutting down: a consequence of that (e.g. publishing on a closed context)
        self._failed = True
        self.get_logger().fatal(f"physics thread failed: {error!r}; shutting down\n{traceback.format_exc()}")
        self.context.try_shutdown()

    def _tick(self) -> int | None:
        """One look of the physics thread: carry out the time mode's plan. Returns the
        wall time (monotonic ns) of the next look, None to wait until woken."""
        with self._lock:
            plan: Plan = self._mode.plan(time.monotonic_ns(), self._sim.steps, self._held())
            if plan.republish:
                self._republish()
            if plan.publish:
                self._publish_sample()
            if plan.steps:
                self._advance(plan.steps)
            self._report_status()
        if plan.dropped:
            self.get_logger().warning(
                f"simulation fell behind real time: skipped {plan.dropped / self._cfg.sim.physics_rate:.3f} s "
                "of simulated time (machine overloaded or process stalled)", throttle_duration_sec=5.0)
        if plan.timed_out:
            self.get_logger().warning(
                f"lockstep: no answer from the controller for {self._cfg.timing.lockstep_timeout:g} s "
                "(wall); going on without waiting until commands come again", throttle_duration_sec=5.0)
        return plan.wake_ns

    def start(self) -> None:
        """Start simulating (when built with ``autostart=False``)."""
        if self._member is None:
            self._member = self._physics.add(self._tick, self._fail, lambda: self._waiting > 0)
        if self._own_physics:
            self._physics.start()

    def _wake(self) -> None:
        """Something changed: the physics thread looks again at once."""
        if self._member is not None:
            self._physics.wake(self._member)

    def destroy_node(self) -> None:
        self._stop.set()
        if self._member is not None:
            self._physics.remove(self._member)
        if self._own_physics and self._physics is not None:
            self._physics.stop()
        super().destroy_node()


def main(args=None) -> None:
    run_node(SimulatorNode, "simulator", args)


if __name__ == "__main__":
    main()
