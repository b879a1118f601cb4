"""The ``simulator`` node's physics thread: a failure shuts the node down (exit status 1),
changes wake it at once, destroy stops it promptly, a stall is capped and reported.
Faults are injected through :class:`InstrumentedSimulator`, put in place of the class
the node module builds.

It runs the simulator in-process with the shared harness of simulator_harness.py (its
own rclpy context, a test node beside it, one executor; synchronisation with deadlines).
"""

from __future__ import annotations

import threading
import time

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.parameter import Parameter  # noqa: E402

from conftest import wait_until  # noqa: E402
from simulator_harness import (  # noqa: E402
    FAST,
    QUICK,
    ROSOUT_QOS,
    Harness,
)
from twor_sim.ros.simulator_node import SimulatorNode  # noqa: E402
from twor_sim.sim.physics_thread import PhysicsThread  # noqa: E402
from twor_sim.sim.simulation import Simulator  # noqa: E402

pytestmark = pytest.mark.ros


class InstrumentedSimulator(Simulator):
    """The Simulator with test hooks (a failure to raise, a stall, a sign of the first
    step), put in place of the class the node module builds (fixture ``instrumented``), so
    that the node need not expose its Simulator to be tested under faults."""

    def __init__(self, config, schedule=None) -> None:
        super().__init__(config, schedule)
        self.failure: Exception | None = None
        self.stall_s = 0.0
        self.stalled_at: int | None = None
        self.entered = threading.Event()
        self.step_calls = 0

    def run(self, n: int, on_boundary=None, stop=None) -> int:  # (every step goes through run)
        self.entered.set()
        self.step_calls += 1
        if self.failure is not None:
            raise self.failure
        if self.stall_s:  # the process stalls (inside a sample, with the node's lock held)
            self.stalled_at, seconds, self.stall_s = self.steps, self.stall_s, 0.0
            time.sleep(seconds)
        return super().run(n, on_boundary, stop)


@pytest.fixture
def instrumented(monkeypatch):
    """Nodes built during the test simulate with InstrumentedSimulator; returns the list of
    the simulators built, in order."""
    import twor_sim.sim.sample_loop as module

    built: list[InstrumentedSimulator] = []

    def make(config, schedule=None):
        sim = InstrumentedSimulator(config, schedule)
        built.append(sim)
        return sim

    monkeypatch.setattr(module, "Simulator", make)
    return built


def test_a_failing_physics_thread_shuts_the_node_down(ros_context, instrumented):
    """An unexpected error in the physics thread must not leave a node running without
    physics: it is logged (FATAL) and the node's context goes down."""
    sim = SimulatorNode(context=ros_context, autostart=False,
                        parameter_overrides=[Parameter("real_time_factor", value=QUICK)])
    try:
        (simulator,) = instrumented
        simulator.failure = RuntimeError("injected failure")
        assert not sim.failed
        sim.start()
        wait_until(lambda: not ros_context.ok(), 5.0,
                   "the context to go down after the physics thread failed")
        assert sim.failed and simulator.step_calls
        wait_until(lambda: not any(t.name == "twor_sim_physics" for t in threading.enumerate()), 5.0,
                   "the physics thread to end")
    finally:
        sim.destroy_node()


def test_run_node_exits_with_status_1_when_the_physics_thread_fails(instrumented):
    """node_runtime.run_node (the executables' main) on the default context: the failure ends
    the spin and the process's exit status is 1."""
    from twor_sim.ros.process.runtime import run_node

    def make_node():
        node = SimulatorNode(autostart=False)
        instrumented[-1].failure = RuntimeError("injected failure")
        node.start()
        return node

    t0 = time.monotonic()
    with pytest.raises(SystemExit) as excinfo:
        run_node(make_node, "simulator", args=[])
    assert excinfo.value.code == 1
    assert time.monotonic() - t0 < 5.0
    assert not rclpy.ok()


def test_changes_wake_the_physics_thread_at_once(ros_context, executor):
    """At real_time_factor 0.01 and 1 sample per simulated second the physics thread's
    next wake-up is 100 s away: a change of real_time_factor must act now, not then.
    While paused it sleeps until resumed (no polling)."""
    physics = CountingPhysics()  # (given to the node: the test starts and stops it)
    physics.start()
    try:
        h = Harness(ros_context, executor, real_time_factor=0.01, publish_rate=1.0, physics=physics)
        ticks = physics.tick_times
        t0 = time.monotonic()
        (result,) = h.set_params(Parameter("real_time_factor", value=QUICK))
        assert result.successful, result.reason
        h.until_step(2000, timeout=5.0)  # 2 s of simulated time: 0.1 s of wall time at x20
        assert time.monotonic() - t0 < 3.0
        assert ticks  # (the count below counts something)
        paused_at = h.pause(True)
        n = len(ticks)
        h.spin_for(0.3)
        assert len(ticks) - n <= 1, "the physics thread polls while paused"
        assert h.steps() == paused_at
        t0 = time.monotonic()
        h.pause(False)
        h.until_step(paused_at + 1000, timeout=5.0)
        assert time.monotonic() - t0 < 3.0
    finally:
        physics.stop()


class CountingPhysics(PhysicsThread):
    """A PhysicsThread that records the wall time of every look it gives a simulator."""

    def __init__(self) -> None:
        super().__init__()
        self.tick_times: list[float] = []

    def add(self, tick, fail, waiting=lambda: False):
        def counted():
            self.tick_times.append(time.monotonic())
            return tick()

        return super().add(counted, fail, waiting)


def test_destroy_stops_the_physics_thread(ros_context):
    sim = SimulatorNode(context=ros_context, parameter_overrides=[Parameter("real_time_factor", value=FAST)])
    assert any(t.name == "twor_sim_physics" for t in threading.enumerate())
    t0 = time.monotonic()
    sim.destroy_node()
    assert time.monotonic() - t0 < 2.0
    assert not any(t.name == "twor_sim_physics" for t in threading.enumerate())


def test_destroy_is_prompt_even_inside_a_very_long_sample(ros_context, instrumented):
    """physics_rate 1e6, publish_rate 1: one sample is a million steps (seconds of CPU) run
    with the lock held; destroying the node must not wait for it to end."""
    sim = SimulatorNode(context=ros_context, parameter_overrides=[
        Parameter("real_time_factor", value=FAST), Parameter("physics_rate", value=1e6),
        Parameter("publish_rate", value=1.0)])
    (simulator,) = instrumented
    wait_until(simulator.entered.is_set, 10.0, "the physics thread inside its first sample",
               poll=lambda: time.sleep(0.001))
    assert simulator.steps < 1_000_000  # (an int read without the lock)
    t0 = time.monotonic()
    sim.destroy_node()
    took = time.monotonic() - t0
    assert not any(t.name == "twor_sim_physics" for t in threading.enumerate())
    assert took < 1.0, f"destroy_node took {took:.2f} s"


@pytest.mark.slow
def test_a_stall_is_capped_dropped_and_reported(ros_context, executor, instrumented):
    """Stall 1.5 s inside a step, the node's lock held (a stalled process, as the physics
    thread sees it): afterwards it runs at most MAX_CATCH_UP of simulated time at once,
    warns, and goes on in real time instead of bursting through the backlog."""
    from rcl_interfaces.msg import Log

    from twor_sim.sim.pacing import MAX_CATCH_UP

    h = Harness(ros_context, executor, real_time_factor=1.0)
    rosout = []
    h.node.create_subscription(Log, "/rosout", rosout.append, ROSOUT_QOS)
    h.until_step(100)
    (simulator,) = instrumented
    simulator.stall_s = 1.5  # the stall itself (not a synchronisation)
    wait_until(lambda: simulator.stalled_at is not None, 5.0, "the stall to begin")
    stalled_at = simulator.stalled_at
    wait_until(lambda: simulator.stall_s == 0.0 and h.steps() > stalled_at, 10.0, "the stall to end",
               poll=lambda: time.sleep(0.001))
    released = time.monotonic()
    h.spin_until(lambda: h.samples[-1].wall - released > 0.5, what="samples after the stall")
    h.spin_until(lambda: any("fell behind" in m.msg for m in rosout), what="the fell-behind warning")
    s = h.samples[-1]
    sim_since = (s.step - stalled_at) / 1000.0
    wall_since = s.wall - released
    # ≈ MAX_CATCH_UP right after the stall, then real time: not the full 1.5 s backlog.
    assert abs(sim_since - (MAX_CATCH_UP + wall_since)) < 0.1, (sim_since, wall_since)
    assert all(b.step > a.step for a, b in zip(h.samples, h.samples[1:]))
