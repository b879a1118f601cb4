"""The simulator node under faults, in-process: /diagnostics (once per wall
second and at once on a change), paused is visible (the last JointState again once per
wall second, stamp unchanged), and a diverged state pauses the node (ERROR, with the
reason) until ~/reset, which restarts it from the initial state; in free running and in
lockstep. Nothing non-finite is ever published."""

from __future__ import annotations

import math
import time

import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rcl_interfaces.msg import Log  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402

from conftest import spin_until  # noqa: E402
from twor_sim.ros.simulator_node import SimulatorNode  # noqa: E402

pytestmark = pytest.mark.ros

WAIT = 20.0
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
ROSOUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
X0 = [0.3, -0.5]


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Rig:
    """A simulator node, and a test node recording joint_states, /diagnostics and /rosout."""

    def __init__(self, ros_context, executor, **params):
        self.executor = executor
        params.setdefault("initial_positions", X0)
        self.sim = SimulatorNode(context=ros_context,
                                 parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        executor.add_node(self.sim)
        self.node = Node("health_tester", context=ros_context)
        executor.add_node(self.node)
        self.states: list[tuple[float, JointState]] = []  # (wall time received, message)
        self.diags: list[tuple[float, DiagnosticStatus]] = []
        self.logs: list[Log] = []
        self.node.create_subscription(JointState, "joint_states",
                                      lambda m: self.states.append((time.time(), m)), QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QOS)
        self.node.create_subscription(Log, "/rosout", self.logs.append, ROSOUT_QOS)
        self.cmd_pub = self.node.create_publisher(Float64MultiArray, "effort_commands", 10)
        self.reset_cli = self.node.create_client(Trigger, "/simulator/reset")
        self.pause_cli = self.node.create_client(SetBool, "/simulator/set_paused")
        self.until(lambda: self.cmd_pub.get_subscription_count() > 0 and self.diags, "discovery")

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            self.diags.append((time.time(), s))

    def until(self, predicate, what, timeout=WAIT):
        spin_until(self.executor, predicate, timeout, what)

    def call(self, client, request):
        assert client.wait_for_service(timeout_sec=WAIT)
        future = client.call_async(request)
        self.until(future.done, f"{client.srv_name}")
        return future.result()

    def last_diag(self) -> DiagnosticStatus:
        return self.diags[-1][1]

    def all_finite(self) -> bool:
        return all(math.isfinite(x) for _, m in self.states for x in (*m.position, *m.velocity, *m.effort))


def values(status: DiagnosticStatus) -> dict:
    return {kv.key: kv.value for kv in status.values}


def test_diagnostics_say_running_once_per_second_with_the_key_values(ros_context, executor):
    rig = Rig(ros_context, executor)
    n = len(rig.diags)
    rig.until(lambda: len(rig.diags) >= n + 3, "three periodic statuses")
    for _, s in rig.diags[n:]:
        assert s.name == "/simulator" and s.hardware_id == "twor_sim"
        assert (s.level, s.message) == (DiagnosticStatus.OK, "running")
        v = values(s)
        assert set(v) >= {"simulated time (s)", "achieved real-time factor", "command status",
                          "lockstep timeouts", "dropped simulated time (s)", "total energy (J)"}
        assert v["command status"] == "none" and v["lockstep"] == "off"
    sim_times = [float(values(s)["simulated time (s)"]) for _, s in rig.diags[n:]]
    assert sim_times == sorted(sim_times) and sim_times[-1] > sim_times[0]
    assert float(values(rig.last_diag())["achieved real-time factor"]) > 0.0
    assert not rig.sim.failed


def test_paused_is_said_at_once_and_the_last_sample_is_republished_with_its_stamp(ros_context, executor):
    rig = Rig(ros_context, executor)
    rig.until(lambda: len(rig.states) >= 3, "samples")
    assert rig.call(rig.pause_cli, SetBool.Request(data=True)).success
    # (published at once, inside the service call: StatusMonitor's tests show the "on change")
    rig.until(lambda: rig.last_diag().message == "paused", "the paused status")
    stamp = stamp_ns(rig.states[-1][1].header.stamp)
    k = len(rig.states)
    rig.until(lambda: len(rig.states) >= k + 2, "two republished samples while paused")
    copies = [m for _, m in rig.states[k - 1:]]
    assert all(stamp_ns(m.header.stamp) == stamp for m in copies)  # the same sample, unchanged
    assert len({(tuple(m.position), tuple(m.velocity)) for m in copies}) == 1
    assert rig.call(rig.pause_cli, SetBool.Request(data=False)).success
    rig.until(lambda: rig.last_diag().message == "running", "running again")
    rig.until(lambda: stamp_ns(rig.states[-1][1].header.stamp) > stamp, "new samples")


@pytest.mark.parametrize("lockstep", [False, True], ids=["free", "lockstep"])
def test_a_diverging_state_pauses_the_node_until_reset(ros_context, executor, lockstep):
    """effort_limits .inf and a command of 1e300 N·m: the step is refused, nothing
    non-finite is published, the node pauses itself (ERROR on /diagnostics and in the log,
    naming the command), and ~/reset restarts it from the initial state."""
    params = dict(effort_limits=[math.inf, math.inf], command_timeout=0.0, lockstep=lockstep)
    if lockstep:
        params["lockstep_timeout"] = 0.0  # wait for ever: the test is the controller
    rig = Rig(ros_context, executor, **params)
    answers = {"tau": [0.0, 0.0]}

    def answer(_msg):  # in lockstep the test answers every sample
        if lockstep:
            rig.cmd_pub.publish(Float64MultiArray(data=answers["tau"]))

    rig.node.create_subscription(JointState, "joint_states", answer, QOS)
    if not lockstep:
        rig.cmd_pub.publish(Float64MultiArray(data=[0.0, 0.0]))
    rig.until(lambda: len(rig.states) >= 20, "samples")
    answers["tau"] = [1e300, 0.0]
    rig.cmd_pub.publish(Float64MultiArray(data=answers["tau"]))
    rig.until(lambda: rig.last_diag().level == DiagnosticStatus.ERROR, "the ERROR status")
    s = rig.last_diag()
    assert s.message == "non-finite state: paused until ~/reset"
    fault = values(s)["fault"]
    assert "the command [1e+300, 0] N*m" in fault and "effort_limits [inf, inf]" in fault
    rig.until(lambda: any(m.level == 40 and "the state diverged" in m.msg and "1e+300" in m.msg
                          and "paused until ~/reset" in m.msg for m in rig.logs), "the ERROR log line")
    last = rig.states[-1][1]
    k = len(rig.states)
    if not lockstep:  # free running: the last good sample again, once per wall second
        rig.until(lambda: len(rig.states) >= k + 1, "a republished sample while paused by the fault")
        assert stamp_ns(rig.states[-1][1].header.stamp) == stamp_ns(last.header.stamp)
    assert rig.all_finite() and not rig.sim.failed
    # Still paused at the next periodic status.
    n = len(rig.diags)
    rig.until(lambda: len(rig.diags) > n, "the next status")
    assert rig.last_diag().level == DiagnosticStatus.ERROR
    # ~/reset: the initial state, running again.
    answers["tau"] = [0.0, 0.0]
    if not lockstep:
        rig.cmd_pub.publish(Float64MultiArray(data=[0.0, 0.0]))
    k = len(rig.states)
    assert rig.call(rig.reset_cli, Trigger.Request()).success
    rig.until(lambda: rig.last_diag().level == DiagnosticStatus.OK and values(rig.last_diag())["fault"] == "",
              "OK after the reset")
    def near_x0(m):  # (free running publishes the state a sample after the reset)
        return max(abs(m.position[0] - X0[0]), abs(m.position[1] - X0[1])) < 1e-2 and m.velocity[0] != 0.0

    rig.until(lambda: any(near_x0(m) for _, m in rig.states[k:]), "the initial state (a sample later)")
    j = next(i for i in range(k, len(rig.states)) if near_x0(rig.states[i][1]))
    rig.until(lambda: len(rig.states) > j + 10, "samples after the reset")
    moving = [m for _, m in rig.states[j:]]
    assert len({stamp_ns(m.header.stamp) for m in moving}) > 5  # time goes on
    assert rig.all_finite() and not rig.sim.failed
