"""Across machines: the simulator on one host, the controller on another; a fleet split over two.

Two network namespaces made by this test (``twor_a_<pid>``, ``twor_b_<pid>``) stand for the
two hosts, joined by a veth pair with the addresses of a private /30 that exist only inside
them (nothing is routed anywhere else; each namespace's loopback is its own). DDS finds
its peers on their subnet (``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``, multicast over a route
on the veth) and carries data over UDP (Fast DDS's shared-memory transport would bypass
the link between two processes of one machine, so it is switched off as two hosts would
not have it). The installed simulator_node runs in ``a``; in ``b`` the installed
controller and a recorder of ``joint_states``: the arm must be held where the config
puts it, the torque applied being the controller's G(θ) (Pinocchio), so every answer
crossed the link both ways; in lockstep, every sample is answered, none skipped.

Root only (CI runs as root); skipped with the reason otherwise. The namespaces (and with
them the veth pair) are deleted in a finalizer, whatever happens.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys

import pytest

from conftest import installed_env, stop_cleanly, wait_until
from oracles import PinocchioArm
from twor_sim.model.dynamics import ArmParams

pytestmark = pytest.mark.slow

POSE = [0.3, -0.5]  # config/twor_sim.yaml's initial_positions
MODEL = ArmParams(1.0, 1.0, 1.0, 1.0)  # config/twor_sim.yaml's model
SUBNET = ("10.201.77.1", "10.201.77.2", 30)  # inside the test's own namespaces only
RECORD_S = 3.0  # simulated (= wall) seconds of joint_states recorded across the link

RECORDER = r"""
import json, sys, time
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
out, seconds, wait = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
rclpy.init()
node = Node("multihost_recorder")
got = []
node.create_subscription(JointState, "joint_states", lambda m: got.append(
    (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, list(m.position), list(m.velocity),
     list(m.effort))), 10)
ex = SingleThreadedExecutor()
ex.add_node(node)
start = time.monotonic()
while time.monotonic() - start < wait and not (got and got[-1][0] - got[0][0] >= seconds):
    ex.spin_once(timeout_sec=0.05)
json.dump(got, open(out, "w"))
node.destroy_node()
rclpy.try_shutdown()
"""


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=30)


@pytest.fixture
def two_hosts(request):
    """(ns_a, ns_b, addr_a, addr_b): two network namespaces joined by a veth pair."""
    if os.geteuid() != 0:
        pytest.skip("needs root to make network namespaces (CI runs as root)")
    if shutil.which("ip") is None:
        pytest.skip("the `ip` tool (iproute2) is not installed")
    pid = os.getpid()
    ns_a, ns_b = f"twor_a_{pid}", f"twor_b_{pid}"
    veth_a, veth_b = f"twa{pid}"[:15], f"twb{pid}"[:15]
    made = []

    def clean():
        for ns in reversed(made):  # deleting a namespace deletes its end of the veth pair, and so both
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=30)

    request.addfinalizer(clean)
    try:
        _ip("netns", "add", ns_a)
        made.append(ns_a)
        _ip("netns", "add", ns_b)
        made.append(ns_b)
    except subprocess.CalledProcessError as e:
        pytest.skip(f"cannot make network namespaces here: {e.stderr.strip()}")
    a, b, bits = SUBNET
    _ip("link", "add", veth_a, "netns", ns_a, "type", "veth", "peer", "name", veth_b, "netns", ns_b)
    for ns, dev, addr in ((ns_a, veth_a, a), (ns_b, veth_b, b)):
        _ip("-n", ns, "link", "set", "lo", "up")
        _ip("-n", ns, "addr", "add", f"{addr}/{bits}", "dev", dev)
        _ip("-n", ns, "link", "set", dev, "up")
        _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)  # DDS discovery multicast
    return ns_a, ns_b, a, b


def _run_on_two_hosts(colcon_install, nodes: dict, recorder: tuple, wait_s: float, what: str,
                      stop_timeout: float) -> None:
    """Start ``nodes`` ({name: (namespace, executable, *arguments)}: installed twor_sim
    executables, each in its host's network namespace, DDS on the subnet over UDP), then
    ``recorder`` ((namespace, script, *arguments): a Python script run the same way), and wait
    until the recorder exits, within ``wait_s``: every node must have lived through it and the
    recorder exited 0. Every node is then stopped cleanly (SIGINT, ``stop_timeout``), whatever
    happened."""
    env = installed_env(colcon_install)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
    env.pop("ROS_STATIC_PEERS", None)
    lib = colcon_install / "lib/twor_sim"

    def in_ns(ns, *argv):
        # `ip netns exec` execs the command in the namespace: the pid is the node's own.
        return subprocess.Popen(["ip", "netns", "exec", ns, "env", f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}",
                                 "ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET", *argv], env=env, cwd="/",
                                stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)

    procs = {}
    try:
        for name, (ns, executable, *args) in nodes.items():
            procs[name] = in_ns(ns, str(lib / executable), *args)
        ns, script, *args = recorder
        rec = in_ns(ns, sys.executable, "-c", script, *args)
        wait_until(lambda: rec.poll() is not None, wait_s, what)
        for name, p in procs.items():
            assert p.poll() is None, f"{name} died: {p.communicate()[1][-2000:]}"
        assert rec.returncode == 0, rec.communicate()[1][-2000:]
    finally:
        for name, p in reversed(procs.items()):
            if p.poll() is None:
                stop_cleanly(p, signal.SIGINT, stop_timeout, name)


@pytest.mark.parametrize("lockstep", [False, True], ids=["real_time", "lockstep"])
def test_closed_loop_across_two_hosts(two_hosts, colcon_install, tmp_path, lockstep):
    ns_a, ns_b, _, _ = two_hosts
    config = str(colcon_install / "share/twor_sim/config/twor_sim.yaml")
    sim_args = ["-p", "simulator:lockstep:=true"] if lockstep else []
    out = tmp_path / "joint_states.json"
    nodes = {"simulator_node": (ns_a, "simulator_node", "--ros-args", "--params-file", config, *sim_args),
             "gravity_compensation_node": (ns_b, "gravity_compensation_node", "--ros-args",
                                           "--params-file", config)}
    _run_on_two_hosts(colcon_install, nodes, (ns_b, RECORDER, str(out), str(RECORD_S), "60"), 90.0,
                      "the recorder in the controller's namespace", 20)
    samples = json.loads(out.read_text())
    assert samples, "no joint_states crossed the link (discovery on the subnet failed)"
    t = [s[0] for s in samples]
    assert t[-1] - t[0] >= RECORD_S, f"only {t[-1] - t[0]:.2f} s recorded"
    g = PinocchioArm(MODEL).gravity(POSE)
    answered = [s for s in samples if s[3] != [0.0, 0.0]]  # (brakes on until the first command)
    assert answered, "no command from the controller's host was applied"
    for _, q, dq, _ in samples:
        # Held: the hold before the first command, G(θ) after it (rounding only, ~1e-15).
        assert q == pytest.approx(POSE, abs=1e-9) and dq == pytest.approx([0.0, 0.0], abs=1e-9)
    for _, _, _, effort in answered:
        assert effort == pytest.approx(list(g), abs=1e-12)
    # The controller answered throughout: once released, every sample carries G (the hold
    # would end after command_timeout, 0.5 s, without answers, and the arm would fall).
    first = samples.index(answered[0])
    assert len(answered) == len(samples) - first
    if lockstep:
        # Every sample answered across the link, the first included: the only unanswered
        # sample is t = 0 (published again until its answer, same stamp), and after it the
        # samples follow each other one publish period (10 ms) apart, none skipped.
        assert len({s[0] for s in samples[:first]}) <= 1
        stamps = sorted({round(s[0] * 1e3) for s in samples})
        assert all(b - a == 10 for a, b in zip(stamps, stamps[1:])), stamps


FLEET_RECORDER = r"""
import json, sys, time
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
out, arms, seconds, wait = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
rclpy.init()
node = Node("multihost_fleet_recorder")
got = {k: [] for k in range(arms)}
for k in range(arms):
    node.create_subscription(JointState, f"/arm{k}/joint_states", lambda m, k=k: got[k].append(
        (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, list(m.position), list(m.velocity),
         list(m.effort))), 10)
def released_for(v):
    first = next((s for s in v if s[3] != [0.0, 0.0]), None)
    return -1.0 if first is None else v[-1][0] - first[0]
ex = SingleThreadedExecutor()
ex.add_node(node)
start = time.monotonic()
while time.monotonic() - start < wait and not all(released_for(v) >= seconds for v in got.values()):
    ex.spin_once(timeout_sec=0.05)
json.dump(got, open(out, "w"))
node.destroy_node()
rclpy.try_shutdown()
"""


def test_a_fleet_split_across_two_hosts_holds_every_arm(two_hosts, colcon_install, tmp_path):
    """One fleet of 8 arms over DDS: fleet_node on host a with arms 0-3 (first_arm 0), on
    host b with arms 4-7 (first_arm 4); a recorder on b sees every arm (0-3 across the
    link) held at the configured pose with its controller's G(θ) applied (Pinocchio), for
    RECORD_S seconds after its release."""
    ns_a, ns_b, _, _ = two_hosts
    config = str(colcon_install / "share/twor_sim/config/twor_sim.yaml")
    out = tmp_path / "fleet.json"
    nodes = {name: (ns, "fleet_node", "--ros-args", "-r", f"__node:={name}", "--params-file", config,
                    "-p", "arms:=4", "-p", f"first_arm:={first}")
             for name, ns, first in (("fleet_a", ns_a, 0), ("fleet_b", ns_b, 4))}
    recorder = (ns_b, FLEET_RECORDER, str(out), "8", str(RECORD_S), "120")
    _run_on_two_hosts(colcon_install, nodes, recorder, 180.0, "the fleet recorder on host b", 30)
    got = json.loads(out.read_text())
    g = PinocchioArm(MODEL).gravity(POSE)
    for k, samples in sorted(got.items(), key=lambda kv: int(kv[0])):
        answered = [s for s in samples if s[3] != [0.0, 0.0]]
        assert answered, f"arm{k}: no command applied (not seen across the link?)"
        assert answered[-1][0] - answered[0][0] >= RECORD_S, f"arm{k}: only part of the window seen"
        first = samples.index(answered[0])
        assert len(answered) == len(samples) - first, f"arm{k}: a sample without its controller's torque"
        for _, q, dq, _ in samples:
            assert q == pytest.approx(POSE, abs=1e-9) and dq == pytest.approx([0.0, 0.0], abs=1e-9), f"arm{k}"
        for _, _, _, effort in answered:
            assert effort == pytest.approx(list(g), abs=1e-12), f"arm{k}"
