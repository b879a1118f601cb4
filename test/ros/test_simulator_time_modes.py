"""The ``simulator`` node's time modes: /clock, as fast as possible, real time, commands at
sample boundaries, the start-up line, the lowest publish rate.

It runs the simulator in-process with the shared harness of simulator_harness.py (its
own rclpy context, a test node beside it, one executor; synchronisation with deadlines).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from conftest import wait_until  # noqa: E402
from oracles import closed_form_accel, rk4_reference  # noqa: E402
from simulator_harness import (  # noqa: E402
    ARM,
    ARM_ARGS,
    FAST,
    TOL,
    Harness,
)
from twor_sim.ros.simulator_node import SimulatorNode  # noqa: E402
from twor_sim.stamps import stamp_to_ns  # noqa: E402

pytestmark = pytest.mark.ros

# ------------------------------------------------------------------------ time modes


def test_clock_in_fast_mode_advances_with_the_stamps(ros_context, executor):
    h = Harness(ros_context, executor, real_time_factor=FAST, publish_clock=True)
    assert h.sim.start_time_ns == 0
    h.node.create_subscription(
        Clock, "/clock", lambda m: h.clock.append(stamp_to_ns(m.clock)),
        QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
    user = Node("sim_time_user", context=ros_context,
                parameter_overrides=[Parameter("use_sim_time", value=True)])
    executor.add_node(user)
    wall0 = time.monotonic()
    h.spin_until(lambda: len(h.clock) > 20 and h.clock[-1] > 2_000_000_000 and h.samples
                 and user.get_clock().now().nanoseconds > 1_000_000_000, what="/clock to pass 2 s")
    wall = time.monotonic() - wall0
    ratio = h.clock[-1] * 1e-9 / wall
    print(f"fast mode with /clock: {h.clock[-1] * 1e-9:.2f} s simulated in {wall:.3f} s wall (x{ratio:.0f})")
    assert ratio > 1  # not paced by the wall clock (how fast is bench's figure, not a test's)
    assert all(b > a for a, b in zip(h.clock, h.clock[1:]))
    assert all(c % 10_000_000 == 0 for c in h.clock)  # on the publishing grid, like the stamps
    # Pause: the last sample published is then the last /clock too, and both say the same
    # simulated time (fast mode loses messages in between, but never the newest).
    paused_at = h.pause(True)
    t = paused_at * 1_000_000
    h.spin_until(lambda: h.clock[-1] == t and h.samples[-1].ns == t
                 and user.get_clock().now().nanoseconds == t,
                 what=f"/clock, the stamps and a use_sim_time node all at {t} ns")
    assert t > 2_000_000_000


def test_fast_mode_runs_much_faster_than_real_time(ros_context, executor):
    h = Harness(ros_context, executor, real_time_factor=FAST)
    h.until_step(1)
    first = h.samples[0]
    h.spin_until(lambda: h.samples[-1].wall - first.wall > 0.5, what="half a second of samples")
    last = h.samples[-1]
    ratio = (last.ns - first.ns) * 1e-9 / (last.wall - first.wall)
    print(f"fast mode: simulated/wall = {ratio:.0f}")
    assert ratio > 2  # shown faster than real time; the speed itself is measured by `make bench`


@pytest.mark.slow
def test_real_time_mode_tracks_wall_time(ros_context, executor):
    h = Harness(ros_context, executor, real_time_factor=1.0)
    h.until_step(1)
    h.spin_until(lambda: h.samples[-1].wall - h.samples[0].wall > 3.0, timeout=15, what="3 s of samples")
    a, b = h.samples[0], h.samples[-1]
    ratio = (b.ns - a.ns) * 1e-9 / (b.wall - a.wall)
    print(f"real time: simulated/wall = {ratio:.4f} over {b.wall - a.wall:.2f} s, {len(h.samples)} samples")
    # loose: receive-time jitter on a loaded 2-core machine; `make bench` measures it
    assert abs(ratio - 1.0) < 0.05
    # Every sample arrives (100 Hz is easy to keep up with), 10 ms of simulated time apart.
    assert {y.step - x.step for x, y in zip(h.samples, h.samples[1:])} == {10}
    # And stamps are wall-clock times: start time + simulated time tracks the system clock.
    assert abs(h.sim.start_time_ns + b.ns - time.time_ns()) < 0.2e9


@pytest.mark.slow
def test_real_time_mode_with_slow_publishing(ros_context, executor):
    """Samples 0.5 s of simulated time apart (publish_rate 2) at real_time_factor 4: the
    physics must still run every step, in real time, dropping nothing."""
    h = Harness(ros_context, executor, real_time_factor=4.0, publish_rate=2.0)
    h.until_step(1)
    h.spin_until(lambda: len(h.samples) >= 10, timeout=10, what="10 samples")
    a, b = h.samples[0], h.samples[-1]
    assert {y.step - x.step for x, y in zip(h.samples, h.samples[1:])} == {500}
    ratio = (b.ns - a.ns) * 1e-9 / (b.wall - a.wall)
    assert abs(ratio - 4.0) < 0.4, ratio


@pytest.mark.parametrize("rtf, physics_rate", [(FAST, 1000.0), (1.0, 1000.0), (1.0, 10000.0)])
def test_commands_take_effect_at_sample_boundaries(ros_context, executor, rtf, physics_rate):
    """A controller answering every JointState: each command must act from a sample
    boundary on (zero-order hold over a publish period), so every interval between two
    consecutive samples is reproduced by the reference with the torque the later sample
    reports. A command taking effect mid-interval breaks this by far more than 1e-9."""
    pub = {}

    def answer(s):
        k = s.step // round(physics_rate / 100)
        pub["h"].send((4.0 * math.sin(0.7 * k), 2.0 * math.cos(1.3 * k)))

    h = Harness(ros_context, executor, autostart=False, on_sample=answer, real_time_factor=rtf,
                physics_rate=physics_rate, command_timeout=0.0, initial_positions=[0.3, -0.5], **ARM)
    pub["h"] = h
    h.sim.start()
    per = round(physics_rate / 100)

    def intervals():  # pairs of consecutive samples (none lost in between)
        return [(a, b) for a, b in zip(h.samples, h.samples[1:]) if b.step - a.step == per]

    h.spin_until(lambda: h.samples and h.samples[-1].step >= 0.6 * physics_rate and len(intervals()) >= 20
                 and len({b.effort for a, b in intervals()}) > 10, timeout=60, what="a closed-loop run")
    # (60 s: a hang guard. Normally 2-5 s; in fast mode the test's own subscriber, sharing
    # the process and the GIL with the physics thread, once needed longer in a full CI run.)
    accel = closed_form_accel(*ARM_ARGS)
    checked, worst = 0, 0.0
    for a, b in intervals():
        x = rk4_reference(accel, a.x, 1.0 / physics_rate, per, torque=b.effort)[-1]
        worst = max(worst, float(np.max(np.abs(x - np.array(b.x)))))
        checked += 1
    assert worst < TOL, f"worst interval deviation {worst:.2e} over {checked} intervals"


def test_start_up_is_logged_in_one_line(ros_context, capfd):
    sim = SimulatorNode(context=ros_context, autostart=False, parameter_overrides=[
        Parameter("publish_rate", value=50.0), Parameter("wait_for_command", value=True)])
    try:
        captured = []

        def logged():  # (console output may lag a little)
            captured.append(capfd.readouterr().err)
            return "simulating 2R arm" in "".join(captured)

        wait_until(logged, 5.0, "the start-up log line")
        err = "".join(captured)
        line = next(ln for ln in err.splitlines() if "simulating 2R arm" in ln)
        assert "INFO" in line
        assert line.endswith("simulating 2R arm: rk4 at 1000 Hz, joint_states at 50 Hz, real time x1 "
                             "(wait_for_command=true, publish_clock=false)"), line
    finally:
        sim.destroy_node()


def test_publish_rate_below_one_hertz_is_refused():
    """A sample runs with the lock held: one per 1000 s would block commands for long."""
    from twor_sim.ros.simulator_node import SPECS, build_config

    spec = next(p for p in SPECS if p.name == "publish_rate")
    assert spec.range[0] == 1.0
    values = {p.name: p.default for p in SPECS}
    assert build_config({**values, "publish_rate": 1.0}).timing.publish_rate == 1.0
    from twor_sim.validation import InvalidValue

    with pytest.raises(InvalidValue) as e:
        build_config({**values, "publish_rate": 0.5})
    assert e.value.as_parameter().startswith("parameter 'publish_rate' must be >= 1 ")
