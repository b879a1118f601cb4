"""The testing kit (twor_sim.testing): the twor_arm fixture and simulated_arm, as a user's
test uses them, against independent references.

* determinism: a lockstep run is the exact zero-delay PD + G sampled-data loop, computed
  here from test/oracles.py (the closed-form θ̈ transcribed from the textbook, a textbook
  RK4, Pinocchio's G in the control law), to 1e-9 rad; also after a reset;
* isolation: two pytest processes at once, each with an arm, see only their own;
* cleanup: after a failing test no thread, context, node or domain claim is left;
* the errors a user meets, in the sentences they read;
* the plugin is lazy (importing it imports no rclpy) and the example passes as a user
  runs it (``pytest examples/``), from the source tree and from a colcon install.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from conftest import REPO, installed_env, wait_until  # noqa: E402
from oracles import closed_form_accel, expected_effort, params_tuple, rk4_reference  # noqa: E402
from twor_sim.model.dynamics import ArmParams  # noqa: E402  (a value holder; the physics is the oracles')
from twor_sim.ros.gravity_compensation_node import GravityCompensationNode  # noqa: E402
from twor_sim.testing import NoAnswer, simulated_arm  # noqa: E402

pytestmark = pytest.mark.ros

P = ArmParams(1.0, 1.0, 1.0, 1.0)  # the simulator's default model
PHYSICS_RATE, PUBLISH_RATE = 1000.0, 100.0  # its default rates
STEPS = round(PHYSICS_RATE / PUBLISH_RATE)
KP, KD = (150.0, 100.0), (40.0, 10.0)
START, TARGET = (0.3, -0.5), (0.8, -0.9)
LIMITS = [1000.0, 1000.0]  # the PD step asks for more than the default 100 N·m at first


def pd_controller(context, target=TARGET):
    return GravityCompensationNode(context=context, parameter_overrides=[
        Parameter("kp", value=list(KP)), Parameter("kd", value=list(KD)),
        Parameter("target_positions", value=list(target))])


def zero_delay_loop(x0, n, target=TARGET):
    """The ideal sampled-data loop: τ_k = G(θ_k) + Kp(θ* − θ_k) − Kd θ̇_k (Pinocchio's G)
    held over [t_k, t_k+1), the arm integrated by a textbook RK4 over the closed-form θ̈.
    Returns the states x_0..x_n (n + 1, 4) and the torques τ_0..τ_n-1 (n, 2)."""
    accel = closed_form_accel(*params_tuple(P))
    xs, taus = [tuple(float(v) for v in x0)], []
    for _ in range(n):
        x = xs[-1]
        tau = expected_effort(P, x[:2], x[2:], KP, KD, target)
        taus.append(tau)
        xs.append(tuple(rk4_reference(accel, x, 1.0 / PHYSICS_RATE, STEPS, torque=tuple(tau))[-1]))
    return np.array(xs), np.array(taus)


# ------------------------------------------------------------------------ determinism


def test_a_lockstep_run_is_the_zero_delay_loop_to_1e_9(twor_arm):
    arm = twor_arm(initial_positions=list(START), effort_limits=LIMITS)
    arm.add_node(pd_controller(arm.context))
    arm.run(1.0)
    tr = arm.trajectory
    n = round(1.0 * PUBLISH_RATE)
    xs, taus = zero_delay_loop((*START, 0.0, 0.0), n)
    assert len(tr) == n + 1 and arm.time == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(tr.t, np.arange(n + 1) / PUBLISH_RATE, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(tr.t_ns, np.arange(n + 1) * 10_000_000)  # exact: 1/publish_rate each
    dev = float(np.max(np.abs(tr.positions - xs[:, :2])))
    assert dev <= 1e-9, f"positions differ from the zero-delay loop by {dev:.3g} rad"
    np.testing.assert_allclose(tr.velocities, xs[:, 2:], rtol=0, atol=1e-9)
    # efforts[k + 1] is the answer to sample k, computed from exactly that sample
    np.testing.assert_allclose(tr.efforts[1:], taus, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(tr.efforts[0], [0.0, 0.0])
    np.testing.assert_array_equal(arm.positions, tr.positions[-1])
    assert float(np.max(np.abs(xs[-1, :2] - START))) > 0.4  # it did move


def test_runs_add_up_and_a_reset_starts_the_loop_again(twor_arm):
    arm = twor_arm(initial_positions=list(START), effort_limits=LIMITS)
    ctl = pd_controller(arm.context)
    arm.add_node(ctl)
    for _ in range(3):  # 0.3 s in three runs: the same samples as one run, nothing in between
        arm.run(0.1)
    xs, _ = zero_delay_loop((*START, 0.0, 0.0), 30)
    np.testing.assert_allclose(arm.trajectory.positions, xs[:, :2], rtol=0, atol=1e-9)
    assert arm.time == pytest.approx(0.3, abs=1e-12)
    assert ctl.commands_sent >= 30  # every sample answered (the first perhaps more than once)

    arm.reset()
    np.testing.assert_array_equal(arm.positions, START)  # at once
    np.testing.assert_array_equal(arm.velocities, [0.0, 0.0])
    arm.run(0.2)
    tr = arm.trajectory
    # The reset state is a sample of its own at t = 0.3 s, and the loop starts again from it.
    after = tr.positions[31:]
    np.testing.assert_array_equal(tr.t[30], tr.t[31])
    np.testing.assert_allclose(after, zero_delay_loop((*START, 0.0, 0.0), 20)[0][:, :2], rtol=0, atol=1e-9)
    assert arm.time == pytest.approx(0.5, abs=1e-12)


@pytest.mark.parametrize("rtf", [5.0, 0.0])
def test_without_lockstep_a_run_still_ends_on_its_sample(twor_arm, rtf):
    """lockstep=False: the simulator runs on its own clock (5x real time, or as fast as
    possible) and holds at the run's end, every sample recorded; no controller: the arm
    falls as the reference from the same pose."""
    arm = twor_arm(lockstep=False, initial_positions=list(START), real_time_factor=rtf, command_timeout=0.0)
    assert not arm.lockstep
    arm.run(0.25)
    arm.run(0.25)
    tr = arm.trajectory
    assert len(tr) == 51 and arm.time == pytest.approx(0.5, abs=1e-12)
    np.testing.assert_allclose(np.diff(tr.t), 1.0 / PUBLISH_RATE, rtol=0, atol=1e-12)  # no sample missed
    accel = closed_form_accel(*params_tuple(P))
    ref = rk4_reference(accel, (*START, 0.0, 0.0), 1.0 / PHYSICS_RATE, 50 * STEPS)
    np.testing.assert_allclose(tr.positions, ref[::STEPS, :2], rtol=0, atol=1e-9)


def test_set_parameters_takes_effect_before_it_returns(twor_arm):
    arm = twor_arm(lockstep=False, initial_positions=list(START), real_time_factor=5.0)
    arm.set_parameters(gravity=0, damping=[0.5, 0.5])  # ints for a double: fine
    assert arm.trajectory.params.g == 0.0
    arm.run(0.2)
    np.testing.assert_array_equal(arm.trajectory.positions, np.tile(START, (21, 1)))  # weightless, at rest


def test_set_paused_stops_runs_until_resumed(twor_arm):
    arm = twor_arm(initial_positions=list(START), effort_limits=LIMITS)
    arm.add_node(pd_controller(arm.context))
    arm.run(0.1)
    arm.set_paused(True)
    with pytest.raises(RuntimeError, match=r"the arm is paused: arm.set_paused\(False\) resumes it"):
        arm.run(0.1)
    arm.set_paused(False)
    arm.run(0.1)
    np.testing.assert_allclose(arm.trajectory.positions, zero_delay_loop((*START, 0.0, 0.0), 20)[0][:, :2],
                               rtol=0, atol=1e-9)


# ------------------------------------------------------------------------------ errors


def test_unknown_and_invalid_parameters_raise_the_simulators_sentence(twor_arm):
    with pytest.raises(ValueError, match=r"^unknown simulator parameter 'mass' \(the simulator's parameters: "
                                         r"command_delay, command_timeout, coulomb_friction, .*masses"):
        twor_arm(mass=[1.0, 2.0])
    with pytest.raises(ValueError, match=r"^parameter 'masses' must be > 0 \(got \[1.0, -1.0\]\)$"):
        twor_arm(masses=[1, -1])
    arm = twor_arm(lockstep=False)
    with pytest.raises(ValueError, match=r"^parameter 'gravity' must be a double \(got the string 'down'\)$"):
        arm.set_parameters(gravity="down")
    with pytest.raises(ValueError, match=r"^unknown simulator parameter 'gravty'"):
        arm.set_parameters(gravty=1.0)
    with pytest.raises(ValueError, match=r"^parameter 'physics_rate' is fixed after start-up"):
        arm.set_parameters(gravity=1.0, physics_rate=500.0)
    assert arm.trajectory.params.g == P.g  # all or nothing
    with pytest.raises(ValueError, match=r"^parameter 'lockstep' must be a bool"):
        twor_arm(lockstep="yes")


def test_a_node_on_another_context_is_refused_with_the_context_to_use(twor_arm, ros_context):
    arm = twor_arm(lockstep=False)
    stranger = Node("stranger", context=ros_context)
    try:
        with pytest.raises(ValueError, match=r"^node 'stranger' was built on another rclpy context; build it "
                                             r"on the arm's: Node\(\.\.\., context=arm\.context\)$"):
            arm.add_node(stranger)
    finally:
        stranger.destroy_node()


class Silent(Node):
    """Answers the first ``answers`` samples (copies of a sample not counted), then
    nothing; or answers every sample with garbage."""

    def __init__(self, context, answers=0, garbage=False):
        super().__init__("silent", context=context)
        self.left, self.garbage, self.stamps = answers, garbage, set()
        self.pub = self.create_publisher(Float64MultiArray, "effort_commands", 10)
        self.create_subscription(JointState, "joint_states", self.on_state, 10)

    def on_state(self, msg):
        if self.garbage:
            self.pub.publish(Float64MultiArray(data=[1.0, 2.0, 3.0]))
            return
        self.stamps.add((msg.header.stamp.sec, msg.header.stamp.nanosec))
        if len(self.stamps) <= self.left:
            self.pub.publish(Float64MultiArray(data=[0.0, 0.0]))


def test_a_silent_controller_raises_no_answer_instead_of_hanging(twor_arm):
    arm = twor_arm(lockstep_timeout=0.5)
    with pytest.raises(NoAnswer, match=r"^no answer from the controller for 0.5 s \(wall\) in run\(1\) from "
                                       r"t = 0 s: .*\(no node was added with arm.add_node\(\)\)$"):
        arm.run(1.0)
    # Answers samples 0..4, then stops: the first run is answered (with the default 10 s,
    # however long discovery takes here), the second stops after sample 4.
    arm = twor_arm()
    arm.add_node(Silent(arm.context, answers=5))
    arm.run(0.03)
    arm.set_parameters(lockstep_timeout=0.5)
    with pytest.raises(NoAnswer, match=r"^no answer from the controller for 0.5 s \(wall\) in run\(1\) "
                                       r"from t = 0.03 s: .*it answered [12] sample\(s\) of this run, "
                                       r"then stopped"):
        arm.run(1.0)


def test_rejected_answers_are_named_in_the_no_answer_error(twor_arm):
    arm = twor_arm(lockstep_timeout=2.0)
    arm.add_node(Silent(arm.context, garbage=True))
    wait_until(lambda: arm.node.count_publishers("/effort_commands") >= 1, 30.0, "the garbage publisher")
    with pytest.raises(NoAnswer, match=r"command\(s\) were rejected, the last because effort command must "
                                       r"have 2 torques \[tau1, tau2\], got 3"):
        arm.run(1.0)


def test_a_callback_that_raises_is_raised_by_the_next_call(twor_arm):
    class Broken(Node):
        def __init__(self, context):
            super().__init__("broken", context=context)
            self.create_subscription(JointState, "joint_states", self.on_state, 10)

        def on_state(self, msg):
            raise ZeroDivisionError("my controller's bug")

    arm = twor_arm()
    arm.add_node(Broken(arm.context))
    with pytest.raises(RuntimeError, match=r"a callback in the arm's executor raised "
                                           r"ZeroDivisionError\(\"my controller's bug\"\)"):
        arm.run(1.0)


def test_run_refuses_negative_or_infinite_seconds(twor_arm):
    arm = twor_arm(lockstep=False)
    for bad in (-0.1, float("inf"), float("nan")):
        with pytest.raises(ValueError, match=r"run\(seconds\): seconds must be finite and >= 0"):
            arm.run(bad)
    arm.run(0)
    assert arm.time == 0.0


def test_trajectory_plot_saves_a_picture_of_the_run(twor_arm, tmp_path):
    """arm.trajectory is a Recording; its
    plot hands every sample and the arm's model to twor_sim.view.plotting.plot_trajectory
    (tested on its own in test_plotting.py)."""
    import twor_sim.testing

    arm = twor_arm(lockstep=False, initial_positions=list(START), real_time_factor=5.0)
    arm.run(0.1)
    assert isinstance(arm.trajectory, twor_sim.testing.Recording)
    assert not hasattr(twor_sim.testing, "Trajectory")  # the former name is gone (0.1.0, never released)
    path = arm.trajectory.plot(tmp_path / "run.png", title="a fall")
    assert path == tmp_path / "run.png" and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ------------------------------------------------- plugin, isolation, cleanup, example


def _pytest(*args, cwd, env=None, timeout=240):
    env = {**os.environ, "PYTHONPATH": str(REPO), **(env or {})}
    return subprocess.Popen([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args], cwd=cwd,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_importing_the_plugin_imports_no_ros():
    code = ("import os, sys; before = dict(os.environ); import twor_sim.testing as t; "
            "assert callable(t.simulated_arm) and callable(t.twor_arm); "
            "assert 'rclpy' not in sys.modules and 'numpy' not in sys.modules, sorted(sys.modules); "
            "assert dict(os.environ) == before; "
            "t.Recording; assert 'rclpy' not in sys.modules, 'the recording needs no ROS'; print('lazy')")
    out = subprocess.run([sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": str(REPO)},
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "lazy", out.stderr


ISOLATION_TEST = '''
import os, pathlib, time
import numpy as np
from twor_sim.ros.gravity_compensation_node import GravityCompensationNode

def wait_for_both(barrier, what):
    deadline = time.monotonic() + 120
    while len(list(barrier.glob(what + "*"))) < 2:
        assert time.monotonic() < deadline, "the other run did not get there"
        time.sleep(0.02)

def test_sees_only_its_own_arm(twor_arm):
    i, barrier = int(os.environ["KIT_INDEX"]), pathlib.Path(os.environ["KIT_BARRIER"])
    q0 = [0.2 + 0.5 * i, -0.4 - 0.3 * i]
    arm = twor_arm(initial_positions=q0)
    arm.add_node(GravityCompensationNode(context=arm.context))
    (barrier / f"up{i}").touch()
    wait_for_both(barrier, "up")  # both arms exist from here until both are done
    arm.run(2.0)
    names = arm.node.get_node_names()
    assert sorted(names) == ["gravity_compensation", "simulator", "twor_sim_test"], names
    assert arm.node.count_publishers("/joint_states") == 1
    assert arm.node.count_publishers("/effort_commands") == 1
    # held exactly by its own controller, answering only its own samples
    np.testing.assert_allclose(arm.trajectory.positions, np.tile(q0, (201, 1)), rtol=0, atol=1e-9)
    print(f"DOMAIN={arm.domain_id}")
    (barrier / f"done{i}").touch()
    wait_for_both(barrier, "done")
'''


def test_two_pytest_runs_at_once_each_see_only_their_own_arm(tmp_path):
    (tmp_path / "test_inner.py").write_text(ISOLATION_TEST)
    barrier = tmp_path / "barrier"
    barrier.mkdir()
    procs = [_pytest("-s", "-p", "twor_sim.testing", "test_inner.py", cwd=tmp_path,
                     env={"KIT_INDEX": str(i), "KIT_BARRIER": str(barrier)}) for i in range(2)]
    outs = [p.communicate(timeout=240)[0] for p in procs]
    for p, out in zip(procs, outs):
        assert p.returncode == 0 and "1 passed" in out, out[-4000:]
    domains = [out.split("DOMAIN=")[1].split()[0] for out in outs]
    assert domains[0] != domains[1]


CLEANUP_TEST = '''
import fcntl, os, threading
from twor_sim.ros.gravity_compensation_node import GravityCompensationNode

ARMS = []

def test_fails_while_arms_run(twor_arm):
    try:
        twor_arm(masses=[1.0, -1.0])  # refused after its context and domain were made
    except ValueError:
        pass
    ARMS.append(twor_arm())
    ARMS[0].add_node(GravityCompensationNode(context=ARMS[0].context))
    ARMS[0].run(0.1)
    ARMS.append(twor_arm(lockstep=False))
    assert False, "deliberately"

def test_nothing_is_left_behind():
    assert len(ARMS) == 2
    assert [t.name for t in threading.enumerate()] == ["MainThread"]
    held = [os.readlink(f"/proc/self/fd/{fd}") for fd in os.listdir("/proc/self/fd")
            if os.path.exists(f"/proc/self/fd/{fd}")]
    assert not [f for f in held if "twor_sim_test_domain_" in f], held  # no domain claim kept
    for arm in ARMS:
        assert not arm.context.ok()
        for node in (arm.node, arm._sim, *arm._nodes):
            assert not list(node.publishers) and not list(node.subscriptions)  # destroyed
        fd = os.open(f"/tmp/twor_sim_test_domain_{arm.domain_id}.lock", os.O_RDWR)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # the domain is free again
        finally:
            os.close(fd)
'''


def test_a_failing_test_leaves_no_thread_context_or_domain_behind(tmp_path):
    (tmp_path / "test_inner.py").write_text(CLEANUP_TEST)
    p = _pytest("-p", "twor_sim.testing", "test_inner.py", cwd=tmp_path)
    out = p.communicate(timeout=240)[0]
    assert "1 failed, 1 passed" in out and "deliberately" in out, out[-4000:]


def _copy_examples(tmp_path):
    import shutil

    dst = tmp_path / "examples"
    shutil.copytree(REPO / "examples", dst, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


def test_the_example_passes_as_a_user_runs_it(tmp_path):
    """A copy of examples/ outside the repo, twor_sim on PYTHONPATH (not installed): its
    conftest.py enables the plugin; ``pytest examples/``."""
    _copy_examples(tmp_path)
    p = _pytest("examples/", cwd=tmp_path)
    out = p.communicate(timeout=240)[0]
    assert p.returncode == 0 and " passed" in out and "failed" not in out, out[-4000:]


@pytest.mark.slow
def test_the_installed_package_provides_the_plugin(colcon_install, tmp_path):
    """From a colcon install (as ``source install/setup.bash`` would), pytest finds the
    fixture through the pytest11 entry point alone: the example passes, its conftest
    sees the plugin installed and does not name it."""
    _copy_examples(tmp_path)
    env = installed_env(colcon_install)
    code = "import twor_sim.testing as t; print(t.plugins_unless_installed())"
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True,
                         timeout=60)
    assert out.stdout.strip() == "[]", out.stderr
    p = subprocess.Popen([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "examples/"],
                         cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = p.communicate(timeout=240)[0]
    assert p.returncode == 0 and " passed" in out, out[-4000:]


def test_simulated_arm_works_without_the_fixture():
    with simulated_arm(lockstep=False, initial_positions=[0.1, 0.2]) as arm:
        np.testing.assert_array_equal(arm.positions, [0.1, 0.2])
        context = arm.context
    assert not context.ok()
