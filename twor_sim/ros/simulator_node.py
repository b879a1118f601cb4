"""ROS 2 node ``simulator``: the simulated 2R arm (``ros2 run twor_sim simulator_node``).

Interface: docs/interface.md; simulation-standard services: :mod:`twor_sim.ros.parts.simulation_control`.
The node keeps threads, lock and messages; one :class:`~twor_sim.sim.sample_loop.SampleLoop`
does all the arm does, on a :class:`~twor_sim.sim.physics_thread.PhysicsThread`. Commands come
on a subscription thread, services, parameters and 1 Hz diagnostics on the executor; one lock
serialises them (changes act at sample boundaries). If the physics or the command thread dies
of an unexpected error, the node logs it (FATAL) and shuts its context down (exit status 1).
"""

from __future__ import annotations

import threading
import time
import traceback

from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from ..model.dynamics import ArmParams
from ..names import SIMULATOR
from ..sim.joint_commands import efforts_by_name
from ..sim.physics_thread import STOP_WAIT, YIELD_NS, PhysicsThread
from ..sim.sample_loop import Sample, SampleLoop
from ..sim.simulation import CommandRejected
from .params.binding import ConfigurationError, ParameterBinding
from .params.simulator import SPECS, NodeConfig, build_config
from .parts import simulation_control
from .parts.sample_output import SampleOutput
from .parts.simulator_status import SimulatorStatus
from .process import signals
from .process.runtime import DEFAULT_QOS, CountedLock, register_stop, run_node
from .process.subscription_thread import SubscriptionThread, ThreadedSubscriptions

__all__ = ["SimulatorNode", "main", "SPECS", "build_config"]


class SimulatorNode(Node):
    """The ``simulator`` node.

    :param autostart: start simulating at once (else call :meth:`start`).
    :param qos: of every topic (default: ``DEFAULT_QOS`` of :mod:`twor_sim.ros.process.runtime`).
    :param physics: a :class:`PhysicsThread` shared with other simulators; default: its own.
    :param subscription_thread: a :class:`SubscriptionThread` for the command topics, shared;
        default: its own (a shared thread's owner starts and stops it).
    :param kwargs: to :class:`rclpy.node.Node` (context, parameter_overrides, namespace, ...).
    :raises ConfigurationError: invalid parameters (before any topic is created).
    """

    def __init__(self, *, node_name: str = SIMULATOR, autostart: bool = True,
                 qos: QoSProfile | None = None, physics: PhysicsThread | None = None,
                 subscription_thread: SubscriptionThread | None = None, **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self._stop = threading.Event()
        self._failed = False
        self._physics = self._member = self._subs = self._loop = self._control = None
        try:
            self._binding = ParameterBinding(self, SPECS, build_config, apply=self._apply)
        except ConfigurationError:
            super().destroy_node()  # never half-start: leave nothing in the ROS graph
            raise
        self._cfg = cfg = self._binding.config
        self._lock = CountedLock()  # executor callbacks take it counted: fast mode lets them in
        self._start_ns = 0 if cfg.publish_clock else self.get_clock().now().nanoseconds

        qos = qos or DEFAULT_QOS
        self._out = SampleOutput(self, qos, cfg.joint_names, cfg.publish_clock)
        self._own_physics = physics is None
        # A shared physics thread: every arm on one wall-time grid, so it wakes once per sample.
        self._loop = SampleLoop(cfg.sim, cfg.timing, on_sample=self._publish,
                                on_republish=self._out.republish,
                                on_fault=lambda message: self._status.fault(message),
                                aligned=not self._own_physics, yield_ns=YIELD_NS,
                                yield_to=lambda: self._lock.waiting > 0)
        self._status = SimulatorStatus(self, self._loop, qos)
        self._out.describe(cfg.sim.params, cfg.joint_names, cfg.sim.effort_limits, cfg.sim.position_limits)
        # Every command input goes on the subscription thread (same lockstep answer rules for each).
        self._subs = ThreadedSubscriptions(self, "twor_sim_commands", thread=subscription_thread,
                                           on_error=lambda e: self._fail(e, "command thread"))
        self._subs.subscribe(Float64MultiArray, "effort_commands",
                           lambda msg: self._take_command(msg.data), qos)
        self._subs.subscribe(JointState, "joint_commands", self._on_joint_command, qos)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/set_paused", self._on_set_paused)
        self.create_timer(1.0, self._on_diagnostics_timer)

        self._physics = PhysicsThread() if physics is None else physics
        register_stop(self, self.stop_physics, ask=self._ask_stop)  # the runtime's stop order: first
        self._loop.publish()  # the initial state, at t = 0
        self.get_logger().info(f"simulating 2R arm: {cfg.summary()}")  # (its first line: "it is up")
        # The ROS simulation standard's control services, where simulation_interfaces is installed.
        self._control = simulation_control.offer(self, self._lock, self._loop, self._wake, self._status)
        self._subs.start()  # commands are taken from now on, started or not (as on an executor)
        if autostart:
            self.start()

    # ------------------------------------------------------------------ the loop's output
    def _publish(self, sample: Sample) -> None:
        self._out.publish(sample, self._start_ns + sample.time_ns, self._loop.sensors.active)

    # ---------------------------------------------------------------------- callbacks
    def _take_command(self, data) -> None:
        """A command of ``effort_commands`` or ``joint_commands`` (on the subscription thread)."""
        with self._lock.counted():
            try:
                wake = self._loop.command(data)
            except CommandRejected as e:
                self.get_logger().warning(f"rejected effort command: {e}; keeping the previous command",
                                          throttle_duration_sec=1.0)
                return
            self._status.command_changed()
        if wake:
            self._wake()

    def _on_joint_command(self, msg: JointState) -> None:
        """``joint_commands``: efforts by joint name (ros2_control's topic hardware interface),
        then as ``effort_commands`` (same validation, limits, timeout, lockstep answers)."""
        try:
            effort = efforts_by_name(self._cfg.joint_names, msg.name, msg.position, msg.velocity, msg.effort)
        except CommandRejected as e:
            self.get_logger().warning(f"rejected joint command: {e}; keeping the previous command",
                                      throttle_duration_sec=1.0)
            return
        if effort is None:  # every effort NaN: ros2_control's "no command", nothing taken (joint_commands.py)
            return
        self._take_command(effort)

    def _apply(self, cfg: NodeConfig) -> None:
        """A run-time parameter change, already validated as a whole."""
        with self._lock.counted():
            self._loop.reconfigure(cfg.sim, cfg.timing)
            self._out.rename(cfg.joint_names)
            self._cfg = cfg
        self._out.describe(cfg.sim.params, cfg.joint_names, cfg.sim.effort_limits, cfg.sim.position_limits)
        self._wake()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._lock.counted():
            self._loop.reset()
            self._status.after_reset()
        self._wake()
        response.success = True
        response.message = "state reset to initial_positions / initial_velocities; commands cleared"
        self.get_logger().info(response.message)
        return response

    def _on_set_paused(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        with self._lock.counted():
            self._loop.set_paused(request.data)
            self._status.diagnose()
        self._wake()
        response.success = True
        response.message = "paused" if request.data else "running"
        return response

    def _on_diagnostics_timer(self) -> None:
        with self._lock.counted():
            self._status.diagnose(periodic=True)

    # ------------------------------------------------------------------ in-process reads
    def state(self) -> tuple[int, tuple[float, float], tuple[float, float], tuple[float, float]]:
        """(simulated time ns, θ, θ̇, torque of the last step) now, read consistently."""
        with self._lock:
            s = self._loop.sim
            return s.time_ns, s.positions, s.velocities, s.last_applied_effort

    def published_sample(self) -> tuple[int, tuple, tuple, tuple]:
        """(stamp ns, position, velocity, effort) of the last JointState published: what
        ``joint_states`` carried (differs from :meth:`state` with sensor noise)."""
        with self._lock:
            return self._out.last()

    @property
    def publishes_truth(self) -> bool:
        """True while ``~/true_joint_states`` goes out with each sample (noise or encoder resolution)."""
        with self._lock:
            return self._loop.sensors.active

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
            return self._loop.sim.time_ns

    @property
    def lockstep_timeouts(self) -> int:
        """How often lockstep went on without an answer (lockstep_timeout)."""
        return self._loop.mode.timeouts

    def run_until(self, time_ns: int | None) -> int | None:
        """Simulate to ``time_ns`` (rounded up to a sample boundary), then hold as if paused, republishing
        nothing; None lifts the limit. Returns the boundary (ns). For in-process drivers (the kit)."""
        with self._lock.counted():
            limit = self._loop.run_until(time_ns)
        self._wake()
        return limit

    # ------------------------------------------------------------------ physics thread
    def _fail(self, error: BaseException, what: str = "physics thread") -> None:
        if self._stop.is_set() or not self.context.ok():
            return  # shutting down: a consequence of that (e.g. publishing on a closed context)
        self._failed = True
        self.get_logger().fatal(f"{what} failed: {error!r}; shutting down\n{traceback.format_exc()}")
        self.context.try_shutdown()

    def _tick(self) -> int | None:
        """One wake-up of the loop (its lock held); returns the monotonic ns of the next
        (None: when woken). The loop decides how much to run (:meth:`SampleLoop.tick`)."""
        if self._stop.is_set():
            return None  # stopping: no more wake-ups (not one at once after another, in fast mode)
        with self._lock:
            plan = self._loop.tick()
            trouble = self._status.after_plan(plan)
        if trouble:
            self._status.warn(plan)  # the lock released
        return plan.wake_ns

    def start(self) -> None:
        """Start simulating (when built with ``autostart=False``)."""
        if self._member is None:
            self._member = self._physics.add(self._tick, self._fail, lambda: self._lock.waiting > 0)
        if self._own_physics:
            self._physics.start()

    def _wake(self) -> None:
        """Something changed: the physics thread wakes up at once."""
        if self._member is not None:
            self._physics.wake(self._member)

    def _ask_stop(self) -> None:
        """Ask this node's threads to stop, without waiting (:meth:`stop_physics` waits)."""
        self._stop.set()
        if self._loop is not None:
            self._loop.ask_stop()  # a sample in flight ends at its next chunk of steps
        if self._subs is not None:
            self._subs.ask_stop()
        if self._own_physics and self._physics is not None:
            self._physics.ask_stop()

    def stop_physics(self) -> None:
        """Stop simulating; returns once no tick of this node runs (nothing of it publishes
        after): all threads asked at once, then joined, within one ``STOP_WAIT``. Idempotent."""
        self._ask_stop()
        deadline = time.monotonic() + STOP_WAIT
        if self._subs is not None:
            self._subs.stop(max(0.0, deadline - time.monotonic()))
            signals.trace("subscription thread joined")
        if self._member is not None:
            self._physics.remove(self._member, max(0.0, deadline - time.monotonic()))  # a tick in flight
            signals.trace("removed from the physics thread")
        if self._own_physics and self._physics is not None:
            self._physics.stop(max(0.0, deadline - time.monotonic()))
            signals.trace("physics thread joined")

    def destroy_node(self) -> None:
        self.stop_physics()
        if self._control is not None:
            self._control.destroy()
        super().destroy_node()


def main(args=None) -> None:
    run_node(SimulatorNode, SIMULATOR, args)


if __name__ == "__main__":
    main()
