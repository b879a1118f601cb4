"""ros2_control for real (docs/ros2_control.md): `ros2 launch twor_sim
twor_sim_ros2_control.launch.py` with the real controller manager, spawners,
joint_state_topic_hardware_interface, joint_trajectory_controller, effort_controllers and
robot_state_publisher, and the README's `ros2 control` / `ros2 topic pub` commands as written.

Independent facts: the release pose is config/twor_sim.yaml's initial_positions; holding a
still arm takes τ = G(θ), the closed form of Modern Robotics ch. 8 (point masses at the link
ends) written out here, so a hold by the controller (τ = G) is told apart from the
simulator's own wait_for_command hold (τ = 0); the switched effort controller's torques are
the ones published.
"""

from __future__ import annotations

import math
import re
import sys
import time

import pytest
from real_ros_kit import Probe, by_name, finite

from conftest import wait_until

pytestmark = [pytest.mark.real_ros, pytest.mark.slow]

LAUNCH = "ros2 launch twor_sim twor_sim_ros2_control.launch.py"
NAMES = ("joint1", "joint2")
POSE = (0.3, -0.5)  # config/twor_sim.yaml: initial_positions
M1 = M2 = L1 = L2 = 1.0
G = 9.81
#: "held": every sample of a second within this of the pose (the issue's run: 5e-4 rad for 10 s).
HOLD_TOL = 1e-3
ACTIVATED = "activated joint_trajectory_controller"
EXPECTED = {"joint_state_broadcaster": "active", "joint_trajectory_controller": "active",
            "effort_controller": "inactive"}  # the README's list_controllers
HELD = "the arm held at the release pose by the controller"
#: Longest wait for that (s): the spawners wait for the arm's state, then the sag (docs/ros2_control.md:
#: back within 1 mrad 5.5-7.6 s after the first torque, 5-12 s after the launch on a loaded machine).
HOLD_WAIT = 90.0


def gravity(q):
    c12 = math.cos(q[0] + q[1])
    return ((M1 + M2) * L1 * G * math.cos(q[0]) + M2 * G * L2 * c12, M2 * G * L2 * c12)


def off_pose(q) -> float:
    """The largest joint angle from POSE, on the circle: the joints have no limits, so
    joint_trajectory_controller treats them as continuous (ros2_control's "angle wraparound:
    true") and θ + 2πk is the same pose of the arm. (Under a machine loaded past the
    controller manager's rate, its loops take 30-60 ms, the saturated PID limit-cycles and the
    arm swings whole turns before the integral catches it: held at the pose minus 8π and 2π
    in one run.)"""
    return max(abs(math.remainder(q[i] - POSE[i], 2.0 * math.pi)) for i in range(2))


def held_by_the_controller(probe, topic="/twor_sim/joint_states", window=1.0) -> bool:
    """Over the last ``window`` s of the simulator's samples: at the pose within HOLD_TOL (on
    the circle: :func:`off_pose`) and the applied torque G(θ) within 2 % (the integral has
    taken the weight)."""
    rows = [by_name(r, NAMES) for r in probe.since(topic, time.monotonic() - window)]
    if len(rows) < 0.5 * 100 * window:
        return False
    return all(off_pose(q) < HOLD_TOL
               and all(abs(tau[i] - g) < 0.02 * abs(g) for i, g in enumerate(gravity(q)))
               for q, _, tau in rows)


@pytest.fixture
def probe(ros_shell):
    p = Probe(ros_shell.domain_id)
    yield p
    p.close()


def controllers(ros_shell) -> dict:
    """`ros2 control list_controllers` as the README shows it: name -> state."""
    rc, out = ros_shell.run("ros2 control list_controllers", timeout=60)
    assert rc == 0, out
    return {m.group(1): m.group(2) for m in
            re.finditer(r"^(\S+)\s+\S+/\S+\s+(active|inactive|unconfigured|finalized)\s*$", out, re.M)}


def test_the_launch_holds_the_arm_tracks_a_trajectory_switches_to_efforts_and_stops_on_one_ctrl_c(
        ros_shell, probe):
    sim = probe.joint_states("/twor_sim/joint_states")
    probe.joint_states("/joint_states")
    launch = ros_shell.start(LAUNCH)
    launch.wait_for_line(ACTIVATED, 90.0)
    wait_until(lambda: held_by_the_controller(probe), HOLD_WAIT, HELD)
    # The sag before the hold (README: how long it takes): the first sample that left the pose.
    assert finite(sim[0]) and all(finite(r) for r in sim)

    state = controllers(ros_shell)
    assert state == EXPECTED, state
    # /joint_states (joint_state_broadcaster) is the simulator's state as ros2_control read it.
    js = probe.latest("/joint_states")
    assert set(js[1]) == set(NAMES) and finite(js)

    # A FollowJointTrajectory goal (a 2-s move of 0.3 rad per joint), with its tolerances
    # stated: the controller aborts on a path error above 0.25 rad, or if not within 5 mrad of
    # the goal 8 s after the trajectory's end (error_code 0 = SUCCESSFUL). The PID has no
    # gravity feed-forward and soft elbow gains: measured, the elbow lags by up to ~0.15 rad
    # during the move and is within 5 mrad ~1.7 s after its end.
    goal = ("{trajectory: {joint_names: [joint1, joint2], points: ["
            "{positions: [0.6, -0.2], velocities: [0.0, 0.0], time_from_start: {sec: 2}}]}, "
            "path_tolerance: [{name: joint1, position: 0.25}, {name: joint2, position: 0.25}], "
            "goal_tolerance: [{name: joint1, position: 0.005}, {name: joint2, position: 0.005}], "
            "goal_time_tolerance: {sec: 8}}")
    rc, out = ros_shell.run("ros2 action send_goal /joint_trajectory_controller/follow_joint_trajectory "
                            f"control_msgs/action/FollowJointTrajectory \"{goal}\"", timeout=60)
    assert rc == 0 and "SUCCEEDED" in out and re.search(r"error_code: 0\b", out), out
    q, _, _ = by_name(probe.latest("/twor_sim/joint_states"), NAMES)
    assert max(abs(q[0] - 0.6), abs(q[1] + 0.2)) < 0.005, q

    # The README's switch, then its torques: applied exactly (the simulator's effort is the
    # torque it applied; within effort_limits, so unclamped).
    rc, out = ros_shell.run("ros2 control switch_controllers --deactivate joint_trajectory_controller "
                            "--activate effort_controller", timeout=60)
    assert rc == 0 and "Successfully switched controllers" in out, out
    assert controllers(ros_shell)["effort_controller"] == "active"
    pub = ros_shell.start('ros2 topic pub -r 100 /effort_controller/commands std_msgs/msg/Float64MultiArray '
                          '"{data: [25.0, 9.0]}"')
    t_pub = time.monotonic()
    wait_until(lambda: any(by_name(r, NAMES)[2] == (25.0, 9.0)
                           for r in probe.since("/twor_sim/joint_states", t_pub)),
               30.0, "the published torques applied")
    t_applied = time.monotonic()
    wait_until(lambda: len(probe.since("/twor_sim/joint_states", t_applied)) >= 50, 10.0, "50 more samples")
    assert {by_name(r, NAMES)[2] for r in probe.since("/twor_sim/joint_states", t_applied)} == {(25.0, 9.0)}
    pub.cli_ctrl_c()

    log = launch.log()
    assert launch.ctrl_c(timeout=30.0) == 0, launch.log()[-3000:]
    launch.launched_processes_finished_cleanly()
    assert "rejected" not in log and "non-finite" not in log, log[-3000:]
    assert "Traceback" not in launch.log()


def test_the_controller_is_activated_only_after_the_arms_state_whatever_the_start_order(ros_shell, probe):
    """The race of issue 28, forced: the simulator starts 8 s after everything else (a launch
    prefix on it alone, ros2 launch's own option), long after the controller manager and
    the spawners are up. The active controller waits for the arm's state (the gate), then
    holds the arm; nothing is rejected."""
    probe.joint_states("/twor_sim/joint_states")
    late = """'bash -c "sleep 8; exec \\"$0\\" \\"$@\\""'"""  # launch shlex-splits it, then the command
    launch = ros_shell.start(f"{LAUNCH} --launch-prefix {late} --launch-prefix-filter simulator_node")
    launch.wait_for_line("Configured and activated joint_state_broadcaster", 90.0)
    launch.wait_for_line("simulating 2R arm", 60.0)
    launch.wait_for_line(ACTIVATED, 60.0)
    log = launch.log()
    assert log.index("simulating 2R arm") < log.index(ACTIVATED), log[-4000:]
    try:
        wait_until(lambda: held_by_the_controller(probe), HOLD_WAIT, HELD)
    except BaseException:
        rows = [by_name(r, NAMES) for r in probe.since("/twor_sim/joint_states", time.monotonic() - 1.0)]
        print("DEBUG last second:", len(rows), rows[-3:] if rows else None, file=sys.stderr)
        print("DEBUG log:", launch.log()[-3000:], file=sys.stderr)
        raise
    assert launch.ctrl_c(timeout=30.0) == 0
    launch.launched_processes_finished_cleanly()
    log = launch.log()
    assert "rejected" not in log and "non-finite" not in log, log[-4000:]


def by_hand(start: str) -> str:
    """The README's by-hand ros2_control command beginning with ``start``."""
    from test_real_readme_commands import as_written

    return as_written(start)


def test_the_readme_by_hand_block(ros_shell, probe):
    """The README's "By hand instead" block, line by line, each once the one before is up
    (as typed in terminals of their own), the simulator first."""
    src = ros_shell.cwd / "src" / "twor_sim"  # the README's relative config/...: the checkout
    probe.joint_states("/twor_sim/joint_states")
    ros_shell.stdout_of(by_hand("python3 -m twor_sim.urdf --ros2-control > twor_arm.urdf"), cwd=src)
    assert "<ros2_control" in (src / "twor_arm.urdf").read_text()
    remapped = "ros2 run twor_sim simulator_node --ros-args --params-file config/twor_sim.yaml -r"
    ros_shell.start(by_hand(remapped), cwd=src)
    wait_until(lambda: probe.latest("/twor_sim/joint_states") is not None, 60.0, "the simulator's samples")
    # (`-p robot_description:="$(cat twor_arm.urdf)"`, as the README had it, is refused by
    # rcl: the value is parsed as YAML, and the URDF's comment has ": " and a quote.)
    ros_shell.stdout_of(by_hand("python3 -c \"import yaml; print(yaml.safe_dump"), cwd=src)
    ros_shell.start(by_hand("ros2 run robot_state_publisher"), cwd=src)
    cm = ros_shell.start(by_hand("ros2 run controller_manager ros2_control_node"), cwd=src)
    probe.joint_states("/joint_states")
    out = ros_shell.stdout_of(by_hand("ros2 run controller_manager spawner joint_state_broadcaster"),
                              timeout=120)
    assert "activated joint_state_broadcaster" in out, out
    ros_shell.stdout_of(by_hand("ros2 run controller_manager spawner effort_controller --inactive"),
                        timeout=120)
    # The docs' `ros2 topic echo /joint_states --field position` "until finite", read by the probe.
    assert by_hand("ros2 topic echo /joint_states --field position")
    wait_until(lambda: (r := probe.latest("/joint_states")) is not None and finite(r), 60.0,
               "the broadcaster's /joint_states finite")
    out = ros_shell.stdout_of(by_hand("ros2 run controller_manager spawner joint_trajectory_controller"),
                              timeout=120)
    assert "activated joint_trajectory_controller" in out, out
    assert controllers(ros_shell) == EXPECTED
    wait_until(lambda: held_by_the_controller(probe), HOLD_WAIT, HELD)
    out = ros_shell.stdout_of(by_hand("ros2 control switch_controllers"))
    assert "Successfully switched controllers" in out, out
    pub = ros_shell.start(by_hand("ros2 topic pub -r 100 /effort_controller/commands"))
    t0 = time.monotonic()
    wait_until(lambda: any(by_name(r, NAMES)[2] == (25.0, 9.0)
                           for r in probe.since("/twor_sim/joint_states", t0)), 30.0,
               "the README's torques applied")
    pub.cli_ctrl_c()
    assert "rejected" not in "".join(c.log() for c in ros_shell.commands)
    assert cm.ctrl_c() == 0
