"""Many arms in one process: ``make run ARGS="--arms N"`` (twor_sim.ros.demo)."""

import os
import signal
import subprocess
import sys

import pytest

from conftest import REPO, spin_until, stop_cleanly
from oracles import PinocchioArm
from twor_sim.model.dynamics import ArmParams
from twor_sim.names import arm_namespace
from twor_sim.stamps import stamp_to_sec

POSE = [0.3, -0.5]  # config/twor_sim.yaml's initial_positions, held by the compensation
MODEL = ArmParams(1.0, 1.0, 1.0, 1.0)  # config/twor_sim.yaml's model


def _demo(*args):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"  # from conftest: the network rule
    return subprocess.Popen([sys.executable, "-u", "-m", "twor_sim.ros.demo", *args], cwd=REPO, env=env,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def test_demo_arms_runs_every_arm_held_in_its_own_namespace(ros_context, executor):
    """--arms 3: /arm0 ... /arm2 each publish joint_states, every arm held at the
    configured pose with the gravity torque G(θ) applied (Pinocchio), time advancing."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    n_arms = 3
    g = PinocchioArm(MODEL).gravity(POSE)
    proc = _demo("--arms", str(n_arms))
    try:
        node = Node("fleet_probe", context=ros_context)
        executor.add_node(node)
        got = {k: [] for k in range(n_arms)}
        for k in range(n_arms):
            node.create_subscription(JointState, f"/{arm_namespace(k)}/joint_states",
                                     lambda m, k=k: got[k].append(m), 10)
        node.create_subscription(JointState, "/joint_states", lambda m: pytest.fail("an arm in /"), 10)

        def every_arm_ran_a_second_under_its_controller():
            # From the first sample with a torque applied: before it the simulator holds the arm
            # (wait_for_command) while the process is still building its nodes (the viewer's
            # server takes a while on a loaded machine).
            assert proc.poll() is None, proc.communicate()[1][-2000:]
            # (1 s after the first sample with the controller's torque: start-up under load
            # may keep the brakes on for a while)
            return all(_released_for(v) >= 1.0 for v in got.values())

        spin_until(executor, every_arm_ran_a_second_under_its_controller, 60.0,
                   "1 s of joint_states from every arm, driven by its controller")
        for k, msgs in got.items():
            last = msgs[-1]
            # Held: G(θ) of the controller's kernel against the simulator's fused one differ by
            # rounding only (~1e-15 rad/s after 1 s).
            arm = arm_namespace(k)
            assert list(last.position) == pytest.approx(POSE, abs=1e-9), arm
            assert list(last.velocity) == pytest.approx([0.0, 0.0], abs=1e-9), arm
            assert list(last.effort) == pytest.approx(list(g), abs=1e-12), arm
    finally:
        out, _ = stop_cleanly(proc, signal.SIGINT, 30, "the demo")
    assert f"{n_arms} arms" in out and "/arm0" in out


def _released_for(msgs) -> float:
    first = next((m for m in msgs if any(m.effort)), None)
    return -1.0 if first is None else _t(msgs[-1]) - _t(first)


def _t(msg) -> float:
    return stamp_to_sec(msg.header.stamp)


def test_demo_arms_must_be_at_least_one():
    proc = _demo("--arms", "0")
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 2 and "--arms" in err and "Traceback" not in err
