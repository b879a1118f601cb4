"""The ROS commands of the README and its docs/ pages, as written (each taken from their text by
:func:`as_written`, so a test fails when the README changes under it), run with the real
tools: ros2 launch, ros2 run, ros2 topic, ros2 param, ros2 service.

Independent facts: a gravity-compensated arm at rest applies τ = G(θ) (the closed form,
Modern Robotics ch. 8, written out in test_real_ros2_control.py); the launch arguments are
the README's table; a Ctrl-C (SIGINT to the process group) ends every process with status 0.
"""

from __future__ import annotations

import re
import time

import pytest
from real_ros_kit import Probe, by_name
from test_real_ros2_control import NAMES, POSE, gravity

from conftest import REPO, wait_until

pytestmark = [pytest.mark.real_ros, pytest.mark.slow]

#: The documentation a user reads: the README and the pages it links (docs/), one text.
README = "\n\n".join(p.read_text() for p in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))])


def as_written(start: str) -> str:
    """The README's command line beginning with ``start`` (in a ```bash block), without its
    trailing ``# comment``; continuation lines (``\\``) joined. ``start`` must be the whole
    line or the start of exactly one."""
    blocks = re.findall(r"```bash\n(.*?)```", README, re.S)
    lines = re.sub(r" *\\\n\s*", " ", "\n".join(blocks)).splitlines()
    found = {re.sub(r"\s+#[^\"']*$", "", line).strip() for line in lines if line.startswith(start)}
    if start.strip() in found:
        return start.strip()
    assert len(found) == 1, f"not one README command starts with {start!r}: {found}"
    return found.pop()


def in_the_text(command: str) -> str:
    """``command``, which the README's prose gives (in backticks, maybe across a line break)."""
    assert f"`{command}`" in " ".join(README.split()), f"the README does not give `{command}`"
    return command


@pytest.fixture
def probe(ros_shell):
    p = Probe(ros_shell.domain_id)
    yield p
    p.close()


def readme_table_arguments(launch_file: str) -> list[str]:
    """The arguments of ``launch_file``'s table in the docs (generated from its declarations,
    between the markers ``<!-- BEGIN generated: <launch_file> arguments -->`` and END)."""
    sections = README.split(f"<!-- BEGIN generated: {launch_file} arguments -->\n")
    assert len(sections) == 2, f"not one table of {launch_file}'s arguments in the docs"
    section = sections[1].split(f"<!-- END generated: {launch_file} arguments -->")[0]
    assert section.startswith("| launch argument | default |"), section[:200]
    return re.findall(r"^\| `(\w+)` \|", section, re.M)


@pytest.mark.parametrize("launch_file", ["twor_sim.launch.py", "twor_sim_ros2_control.launch.py"])
def test_show_args_lists_every_launch_argument_of_the_readme(ros_shell, launch_file):
    """What the real ``ros2 launch ... --show-args`` lists: the arguments of the docs' table (read
    from the records the launch file declares, twor_sim/launch_args.py), in order."""
    rc, out = ros_shell.run(as_written(f"ros2 launch twor_sim {launch_file} --show-args"))
    assert rc == 0, out
    shown = re.findall(r"^\s+'(\w+)':", out, re.M)
    assert shown == readme_table_arguments(launch_file), out


def held_by_gravity_compensation(probe, topic, pose=POSE, window=1.0) -> bool:
    rows = [by_name(r, NAMES) for r in probe.since(topic, time.monotonic() - window)]
    return len(rows) > 30 and all(
        max(abs(q[0] - pose[0]), abs(q[1] - pose[1])) < 1e-3
        and all(abs(t - g) < 1e-3 * abs(g) for t, g in zip(tau, gravity(q))) for q, _, tau in rows)


def test_the_default_launch_holds_the_arm_serves_the_viewer_and_stops_on_one_ctrl_c(ros_shell, probe):
    import urllib.request

    probe.joint_states("/joint_states")
    launch = ros_shell.start(as_written("ros2 launch twor_sim twor_sim.launch.py"))
    wait_until(lambda: held_by_gravity_compensation(probe, "/joint_states"), 60.0,
               "the arm held at the release pose by gravity compensation (τ = G)")

    def viewer_answers():
        try:
            with urllib.request.urlopen("http://localhost:8080/", timeout=2) as r:
                return r.status == 200
        except OSError:
            return False

    wait_until(viewer_answers, 60.0, "the viewer's page on port 8080")
    assert launch.ctrl_c(timeout=20.0) == 0, launch.log()[-3000:]
    launch.launched_processes_finished_cleanly()
    assert "Traceback" not in launch.log() and "rejected" not in launch.log()


def test_the_fleet_of_16_holds_every_arm_and_one_sigint_ends_every_process_within_5_s(ros_shell, probe):
    line = as_written("ros2 launch twor_sim twor_sim.launch.py arms:=8 viewer:=false")
    line = line.replace("arms:=8", "arms:=16")  # issue 28: the fleet at 16
    for k in range(16):
        probe.joint_states(f"/arm{k}/joint_states")
    launch = ros_shell.start(line)
    for k in range(16):
        wait_until(lambda k=k: held_by_gravity_compensation(probe, f"/arm{k}/joint_states"), 90.0,
                   f"/arm{k} held by gravity compensation")
    t0 = time.monotonic()
    rc = launch.ctrl_c(timeout=5.0)
    assert rc == 0, launch.log()[-3000:]
    launch.launched_processes_finished_cleanly()
    assert time.monotonic() - t0 < 5.0
    assert "Traceback" not in launch.log()


def test_ros2_run_fleet_node_with_32_arms(ros_shell, probe):
    probe.joint_states("/arm31/joint_states")
    probe.joint_states("/arm0/joint_states")
    fleet = ros_shell.start(as_written("ros2 run twor_sim fleet_node"))
    for k in (0, 31):
        wait_until(lambda k=k: held_by_gravity_compensation(probe, f"/arm{k}/joint_states"), 90.0,
                   f"/arm{k} of 32 held")
    assert fleet.ctrl_c(timeout=20.0) == 0, fleet.log()[-3000:]


ECHO_ONCE = "ros2 topic echo --once /joint_states sensor_msgs/msg/JointState"  # typed: waits for the topic


def test_ros2_run_simulator_node_defaults_then_the_readme_overrides(ros_shell):
    sim = ros_shell.start(as_written("ros2 run twor_sim simulator_node"))
    out = ros_shell.stdout_of(ECHO_ONCE)
    assert "name:\n- joint1\n- joint2" in out, out
    assert sim.ctrl_c() == 0
    sim = ros_shell.start(as_written("ros2 run twor_sim simulator_node --ros-args -p masses"))
    ros_shell.stdout_of(ECHO_ONCE)  # up
    assert re.search(r"\[1\.0, 2\.0\]", ros_shell.stdout_of("ros2 param get /simulator masses"))
    assert re.search(r"\[0\.3, -0\.5\]", ros_shell.stdout_of("ros2 param get /simulator initial_positions"))
    assert sim.ctrl_c() == 0


def test_publishing_torques_and_echoing_joint_states(ros_shell, probe):
    sim = ros_shell.start(as_written("ros2 run twor_sim simulator_node"))
    ros_shell.stdout_of(ECHO_ONCE)  # the simulator is up (an untyped echo needs the topic there)
    pub = ros_shell.start(as_written("ros2 topic pub -r 100 /effort_commands"))
    echo = ros_shell.start(as_written("ros2 topic echo /joint_states"))
    echo.wait_for_line("effort:\n- 20.0\n- 5.0", 30.0)
    for cmd in (echo, pub):
        cmd.cli_ctrl_c()
    assert sim.ctrl_c() == 0, sim.log()[-2000:]


def test_ros2_param_set_moves_the_held_arm_and_refuses_bad_values_with_their_sentences(ros_shell, probe):
    probe.joint_states("/joint_states")
    launch = ros_shell.start("ros2 launch twor_sim twor_sim.launch.py viewer:=false")
    wait_until(lambda: held_by_gravity_compensation(probe, "/joint_states"), 60.0, "the arm held")
    ros_shell.wait_in_graph("node", "/gravity_compensation")
    for start in ('ros2 param set /gravity_compensation target_positions',
                  'ros2 param set /gravity_compensation kp', 'ros2 param set /gravity_compensation kd'):
        out = ros_shell.stdout_of(as_written(start))
        assert "Set parameter successful" in out, out
    # "settles: within 0.01 rad in ~4 s": a deadline well past it (no timed assertion).
    wait_until(lambda: (r := probe.latest("/joint_states")) and
               max(abs(a - b) for a, b in zip(by_name(r, NAMES)[0], (0.8, 0.2))) < 0.01, 60.0,
               "the arm within 0.01 rad of [0.8, 0.2]")
    # Refused, with the sentence naming the parameter (README: "at run time `ros2 param set`
    # reports it and nothing changes").
    for line, sentence in (
            ('ros2 param set /gravity_compensation kp "[-1.0, 10.0]"',
             "parameter 'kp' must be >= 0 (got [-1.0, 10.0])"),
            ('ros2 param set /gravity_compensation target_positions "[0.8]"',
             "parameter 'target_positions' must have exactly 2 values (got 1: [0.8])"),
            ("ros2 param set /simulator wait_for_command false",
             "parameter 'wait_for_command' is fixed after start-up; restart the node with "
             "-p wait_for_command:=<value>")):
        out = ros_shell.stdout_of(line)
        assert out.strip() == f"Setting parameter failed: {sentence}", out
    assert re.search(r"\[20\.0, 5\.0\]", ros_shell.stdout_of("ros2 param get /gravity_compensation kd"))
    assert launch.ctrl_c(timeout=20.0) == 0
    launch.launched_processes_finished_cleanly()


def test_ros2_service_call_reset(ros_shell, probe):
    probe.joint_states("/joint_states")
    sim = ros_shell.start("ros2 run twor_sim simulator_node --ros-args -p wait_for_command:=false")
    wait_until(lambda: probe.latest("/joint_states") is not None, 30.0, "a sample")
    out = ros_shell.stdout_of(as_written("ros2 service call /simulator/reset std_srvs/srv/Trigger"))
    assert "success=True" in out, out
    # "`ros2 topic echo /diagnostics` shows one status named after the node (`/simulator`),
    # hardware_id `twor_sim`" (typed, --once: it waits for the 1-Hz status).
    assert "ros2 topic echo /diagnostics" in README
    out = ros_shell.stdout_of("ros2 topic echo --once /diagnostics diagnostic_msgs/msg/DiagnosticArray")
    assert "name: /simulator" in out and "hardware_id: twor_sim" in out, out
    assert sim.ctrl_c() == 0


def near(row, target, tol) -> bool:
    return row is not None and max(abs(a - b) for a, b in zip(by_name(row, NAMES)[0], target)) < tol


def test_lockstep_simulator_and_gravity_compensation_faster_than_real_time(ros_shell, probe):
    rows = probe.joint_states("/joint_states")
    sim = ros_shell.start(as_written("ros2 run twor_sim simulator_node --ros-args -p lockstep:=true"))
    ctl = ros_shell.start(as_written("ros2 run twor_sim gravity_compensation_node --ros-args -p kp"))
    wait_until(lambda: near(probe.latest("/joint_states"), (0.5, 0.2), 0.01), 60.0,
               "the arm at [0.5, 0.2] (lockstep, as fast as possible)")
    assert ctl.ctrl_c() == 0 and sim.ctrl_c() == 0
    assert "Traceback" not in sim.log() + ctl.log()
    assert len(rows) > 10


def test_computed_torque_follows_the_readme_trajectory(ros_shell, probe):
    src = ros_shell.cwd / "src" / "twor_sim"  # the README's relative config/twor_sim.yaml: the checkout
    probe.joint_states("/joint_states")
    desired = probe.joint_states("/computed_torque/desired")
    first = as_written("ros2 run twor_sim simulator_node --ros-args --params-file config/twor_sim.yaml &")
    sim = ros_shell.start(first, cwd=src)
    ctl = ros_shell.start(as_written("ros2 run twor_sim computed_torque_node"), cwd=src)
    wait_until(lambda: probe.node.count_publishers("/computed_torque/desired") > 0, 60.0,
               "computed_torque up")
    ros_shell.wait_in_graph("topic", "/computed_torque/desired")
    for _ in range(5):  # untyped, it gives up at once ("Could not determine the type") while its
        echo = ros_shell.start(as_written("ros2 topic echo /computed_torque/desired"))  # daemon is new
        # Echoing once it has printed a message (the controller publishes one per sample): its
        # subscription has matched the controller's publisher, so it misses nothing from here on.
        # (Started after the controller, it may match it late: docs/networking.md "The late match".)
        wait_until(lambda echo=echo: "---" in echo.log() or echo.proc.poll() is not None, 60.0,
                   "`ros2 topic echo` to print the controller's first desired state, or to give up")
        if echo.proc.poll() is None:
            break
    assert echo.proc.poll() is None and "---" in echo.log(), echo.log()
    # `ros2 topic pub --once` publishes as soon as its publisher has matched the controller's
    # subscription; the controller's subscription may match that new publisher a moment later
    # and drop what came before (volatile, reliable): the docs' --keep-alive 2 keeps the
    # publisher there to send it again then. Sent once.
    t0 = time.monotonic()
    out = ros_shell.stdout_of(as_written("ros2 topic pub --once --keep-alive 2 /joint_trajectory"))
    assert "publishing #1" in out, out
    wait_until(lambda: any(near(r, (1.2, 0.3), 0.1) for r in probe.since("/computed_torque/desired", t0)),
               20.0, "θ_d on its way to [1.2, 0.3]")
    wait_until(lambda: any(near(r, (1.2, 0.3), 0.02) for r in probe.since("/joint_states", t0)), 60.0,
               "the arm through [1.2, 0.3]")
    wait_until(lambda: near(probe.latest("/joint_states"), POSE, 0.005), 60.0, "the arm back at [0.3, -0.5]")
    echo.wait_for_line("- 1.2", 10.0)  # the desired state passed through the first point
    assert desired
    echo.cli_ctrl_c()
    assert ctl.ctrl_c() == 0 and sim.ctrl_c() == 0
