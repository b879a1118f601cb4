"""The in-process harness of the ``simulator`` node's tests (test_simulator_*.py): a
:class:`Harness` is a SimulatorNode plus a test node in one rclpy context and executor, which
records every JointState as a :class:`Sample` and talks to the simulator through its public
topics, services and parameters only.

Synchronisation is always "spin until a condition, with a deadline" (conftest.spin_until).
Where a test must know *when* (in simulated steps) the node took a command or a reset, it
reads it off the samples, as any subscriber could: commands, resets and parameter changes
act at sample boundaries, so the step is the boundary before the first sample that shows
the change (its ``effort``, or its state), and the sample at that boundary is seen to be
still unchanged (:meth:`Harness.boundary_before`). With the simulator paused around
parameter changes, the change step is simply the pause step (the node's public
``time_ns``).

The references are test/oracles.py's: θ̈ transcribed from the closed-form dynamics or taken
from Pinocchio's ABA, integrated by a textbook RK4. Nothing here imports twor_sim's
dynamics or integrators.
"""

from __future__ import annotations

import math
import time
from fractions import Fraction

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402

from conftest import spin_until  # noqa: E402
from oracles import PinocchioArm  # noqa: E402
from twor_sim.model.dynamics import ArmParams  # noqa: E402  (a value holder; the physics is the oracles')
from twor_sim.ros.simulator_node import SimulatorNode  # noqa: E402
from twor_sim.stamps import stamp_to_ns  # noqa: E402

TOL = 1e-9  # rad, rad/s: node vs reference, sample by sample
FAST = 0.0  # real_time_factor: as fast as possible
# real_time_factor for runs that need most samples: fast mode outruns the test's
# subscription (on a loaded machine it may see 1 sample in 100); paced at 20x it keeps up.
QUICK = 20.0
# /rosout as rcl publishes it (reliable, transient local): a subscription that matches
# late still gets the lines logged before.
ROSOUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)



# ------------------------------------------------------------------ reference physics
# The independent references of test/oracles.py: θ̈ transcribed from the closed form or from
# Pinocchio's ABA, integrated by a textbook RK4.


def pinocchio_accel(m1, m2, l1, l2, g):
    """The same arm in Pinocchio (test/oracles.py); ABA."""
    pytest.importorskip("pinocchio")
    return PinocchioArm(ArmParams(m1, m2, l1, l2, g)).accel()


# ------------------------------------------------------------------------ harness


class Sample:
    __slots__ = ("ns", "step", "x", "effort", "names", "wall")

    def __init__(self, ns, step, x, effort, names, wall):
        self.ns, self.step, self.x, self.effort, self.names, self.wall = ns, step, x, effort, names, wall


class Harness:
    """A SimulatorNode plus a test node in one context and executor. The simulator starts
    (``autostart``) only once the test node's joint_states subscription and effort_commands
    publisher have matched it, so the test sees every sample from the first: in fast mode
    a simulator started before the match published hundreds of samples to no one."""

    def __init__(self, ros_context, executor, *, autostart=True, on_sample=None, physics=None, **params):
        self.executor = executor
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        self.sim = SimulatorNode(context=ros_context, parameter_overrides=overrides, autostart=False,
                                 physics=physics)
        executor.add_node(self.sim)
        self.rate = self.sim.get_parameter("physics_rate").value
        self.steps_per_sample = Fraction(self.rate) / Fraction(self.sim.get_parameter("publish_rate").value)
        self.node = Node("sim_tester", context=ros_context)
        executor.add_node(self.node)
        self.samples: list[Sample] = []
        self.clock: list[int] = []
        self._on_sample = on_sample
        # Deep enough that fast mode (thousands of samples per second) loses few of them.
        qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        self.js_sub = self.node.create_subscription(JointState, "joint_states", self._on_js, qos)
        self.cmd_pub = self.node.create_publisher(Float64MultiArray, "effort_commands", 10)
        self.reset_cli = self.node.create_client(Trigger, "/simulator/reset")
        self.pause_cli = self.node.create_client(SetBool, "/simulator/set_paused")
        self.params = AsyncParameterClient(self.node, "simulator")
        self.spin_until(lambda: self.cmd_pub.get_subscription_count() > 0
                        and self.js_sub.get_publisher_count() > 0,
                        what="discovery of the simulator's topics")
        if autostart:
            self.sim.start()

    def _on_js(self, msg: JointState) -> None:
        ns = stamp_to_ns(msg.header.stamp) - self.sim.start_time_ns
        step = round(ns * self.rate / 1e9)
        assert ns == round(step * 1_000_000_000 / self.rate), f"stamp {ns} ns is not on the step grid"
        s = Sample(ns, step, tuple(msg.position) + tuple(msg.velocity), tuple(msg.effort), tuple(msg.name),
                   time.monotonic())
        self.samples.append(s)
        if self._on_sample is not None:
            self._on_sample(s)

    def spin_until(self, predicate, timeout=10.0, what="condition"):
        spin_until(self.executor, predicate, timeout=timeout, what=what)

    def spin_for(self, seconds):
        """Observe for a wall-time window (not a synchronisation: nothing is awaited)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def until_step(self, step, timeout=10.0):
        self.spin_until(lambda: self.samples and self.samples[-1].step >= step, timeout,
                        what=f"a JointState at or after step {step}")

    def steps(self) -> int:
        """The simulator's step count now, from its (public) simulated time."""
        return round(self.sim.time_ns * self.rate / 1e9)

    def grid_before(self, step: int) -> int:
        """The sample boundary before the sample at ``step``: samples are published after
        steps ceil(k · physics_rate / publish_rate), k = 0, 1, ..."""
        k = math.floor(Fraction(step) / self.steps_per_sample)
        return math.ceil((k - 1) * self.steps_per_sample)

    def first_sample(self, predicate, since: int = 0, timeout=10.0, what="a sample") -> Sample:
        """The first sample received (from index ``since`` on) for which ``predicate`` holds,
        waiting for it."""
        found, seen = [], [since]

        def scan():
            for i in range(seen[0], len(self.samples)):
                if predicate(self.samples[i]):
                    found.append(self.samples[i])
                    return True
            seen[0] = len(self.samples)
            return False

        self.spin_until(scan, timeout, what=what)
        return found[0]

    def boundary_before(self, sample: Sample, exact: bool = True) -> int:
        """The step at which a change first shown by ``sample`` took effect: the sample
        boundary before it. With ``exact`` the sample at that boundary must have been
        received (and not show the change), or be the start: otherwise the change could
        have come earlier. Without, the step of the sample received before (a lower bound:
        every sample received after it shows the change)."""
        i = self.samples.index(sample)
        before = self.samples[i - 1].step if i > 0 else 0
        if not exact:
            return before
        boundary = self.grid_before(sample.step)
        assert before == boundary, f"the sample at step {boundary}, before the change, was lost ({before})"
        return boundary

    def send(self, data) -> None:
        self.cmd_pub.publish(Float64MultiArray(data=[float(v) for v in data]))

    def send_and_wait(self, data, applied=None, start=False, exact=True) -> int:
        """Publish a command (and with ``start``, start the physics thread) and wait until
        the samples show it applied (``effort`` equal to ``applied``, by default the command
        itself); returns the step it took effect at (:meth:`boundary_before`)."""
        since = len(self.samples)
        self.send(data)
        if start:
            self.sim.start()
        want = tuple(float(v) for v in (data if applied is None else applied))
        sample = self.first_sample(lambda s: s.effort == want, since, what=f"a sample with effort {want}")
        return self.boundary_before(sample, exact)

    def reset_and_wait(self, predicate, exact=True) -> int:
        """Call ~/reset; returns the step it took effect at, read off the first sample after
        it for which ``predicate`` (what the reset shows) holds."""
        since = len(self.samples)
        response = self.call(self.reset_cli, Trigger.Request())
        assert response.success and response.message
        sample = self.first_sample(predicate, since, what="a sample after the reset")
        return self.boundary_before(sample, exact)

    def call(self, client, request, timeout=10.0):
        assert client.wait_for_service(timeout_sec=timeout), f"service {client.srv_name} not available"
        future = client.call_async(request)
        self.spin_until(future.done, timeout, what=f"a response from {client.srv_name}")
        return future.result()

    def pause(self, paused: bool) -> int:
        """Pause or resume; returns the step count right after (the pause step)."""
        response = self.call(self.pause_cli, SetBool.Request(data=paused))
        assert response.success
        return self.steps()

    def set_params(self, *params, timeout=10.0):
        assert self.params.wait_for_services(timeout_sec=timeout)
        future = self.params.set_parameters(list(params))
        self.spin_until(future.done, timeout, what="set_parameters")
        return future.result().results

    def after(self, step):
        return [s for s in self.samples if s.step > step]


def switched(at: int, after, before=(0.0, 0.0)):
    """The torque of step k for a reference: ``before`` until step ``at``, then ``after``."""
    return lambda k: after if k >= at else before


def deviation(samples, ref, offset=0):
    """Largest |node − reference| over all samples (reference indexed by step − offset)."""
    assert samples, "no samples to compare"
    return max(float(np.max(np.abs(np.array(s.x) - ref[s.step - offset]))) for s in samples)


ARM = dict(masses=[1.0, 2.0], lengths=[0.8, 0.6], gravity=9.81)
ARM_ARGS = (1.0, 2.0, 0.8, 0.6, 9.81)
X0 = (0.3, -0.5, 0.5, -1.0)
