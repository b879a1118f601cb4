"""The ROS simulation standard's simulation control on the ``simulator`` node
(twor_sim/ros/parts/simulation_control.py; docs/interface.md, "The ROS simulation standard"),
in-process, through its public services and action only.

With ``simulation_interfaces`` importable (the overlay of ../shared/ros-src/build.sh: ``source
~/.cache/twor_sim/ros-overlay/env.sh; PYTHONPATH=$REPO:$PYTHONPATH python -m pytest <this
file>``, or let :func:`test_the_standard_under_the_ros_overlay` do it from any venv):
features, states, reset scopes, StepSimulation and SimulateSteps (feedback, cancel, refusals,
a stop during a run). The oracle of every step count is a bare
twor_sim.sim.simulation.Simulator stepped the same number of steps (bit for bit), and the
publish schedule (a sample after every 10th step at 1000/100 Hz). Without the package (made
to fail to import): the node runs on without them and says so in one info line.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")

from ci_guard import honest_skip  # noqa: E402
from rcl_interfaces.msg import Log  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402

from conftest import REPO, spin_until, stop_cleanly  # noqa: E402
from simulator_harness import ROSOUT_QOS, Harness  # noqa: E402
from twor_sim.sim.config import SimConfig  # noqa: E402
from twor_sim.sim.simulation import Simulator  # noqa: E402

pytestmark = [pytest.mark.ros]

X0 = dict(initial_positions=[0.3, -0.5], initial_velocities=[0.5, -1.0])
CONFIG = SimConfig(initial_positions=(0.3, -0.5), initial_velocities=(0.5, -1.0))
PER_SAMPLE = 10  # physics_rate 1000 / publish_rate 100
NOT_INSTALLED = "simulation_interfaces is not installed"
# simulation_interfaces 1.6.1, as its .msg/.srv files define them (an oracle of their own).
(RESULT_FEATURE_UNSUPPORTED, RESULT_OK, RESULT_NOT_FOUND, RESULT_INCORRECT_STATE,
 RESULT_OPERATION_FAILED) = range(5)
STOPPED, PLAYING, PAUSED, QUITTING = range(4)
ALREADY_IN_TARGET_STATE, STATE_TRANSITION_ERROR, INCORRECT_TRANSITION = 101, 102, 103
STANDARD_SERVICES = ("~/get_simulator_features", "~/reset_simulation", "~/get_simulation_state",
                     "~/set_simulation_state", "~/step_simulation")
SUPPORTED = {20, 22, 24, 25, 26, 31, 32, 33}  # reset, reset state, get/set state, pause, step 1/n, action


@pytest.fixture
def standard():
    """The ``simulation_interfaces`` types; skips (with the reason) where the package is not
    importable in this python."""
    try:
        from twor_sim.ros.parts.simulation_control import interfaces

        return interfaces()
    except ImportError as e:  # (the venv's python: the PyPI wheels have no simulation_interfaces)
        honest_skip(f"simulation_interfaces is not importable here ({e}): this test runs under the ROS "
                    "overlay's python, in test_the_standard_under_the_ros_overlay (which fails under CI=true "
                    "when the overlay is missing, and when any test of this file skips there)")


class Rig(Harness):
    """The simulator harness (joint_states recorded as samples) with clients of the standard."""

    def __init__(self, ros_context, executor, t, **params):
        super().__init__(ros_context, executor, **{**X0, **params})
        from rclpy.action import ActionClient

        self.t = t
        n = self.node
        self.features_cli = n.create_client(t.GetSimulatorFeatures, "/simulator/get_simulator_features")
        self.reset_sim_cli = n.create_client(t.ResetSimulation, "/simulator/reset_simulation")
        self.get_cli = n.create_client(t.GetSimulationState, "/simulator/get_simulation_state")
        self.set_cli = n.create_client(t.SetSimulationState, "/simulator/set_simulation_state")
        self.step_cli = n.create_client(t.StepSimulation, "/simulator/step_simulation")
        self.action = ActionClient(n, t.SimulateSteps, "/simulator/simulate_steps")
        assert self.action.wait_for_server(timeout_sec=10.0), "/simulator/simulate_steps"

    def state(self) -> int:
        response = self.call(self.get_cli, self.t.GetSimulationState.Request())
        assert response.result.result == RESULT_OK
        return response.state.state

    def set_state(self, state: int):
        request = self.t.SetSimulationState.Request()
        request.state.state = state
        return self.call(self.set_cli, request).result

    def step(self, n: int, timeout: float = 30.0):
        return self.call(self.step_cli, self.t.StepSimulation.Request(steps=n), timeout).result

    def send_goal(self, n: int, feedback: list):
        future = self.action.send_goal_async(self.t.SimulateSteps.Goal(steps=n),
                                             feedback_callback=lambda m: feedback.append(m.feedback))
        self.spin_until(future.done, what="the goal's acceptance")
        goal = future.result()
        assert goal.accepted
        return goal

    def result_of(self, goal, timeout: float = 30.0):
        future = goal.get_result_async()
        self.spin_until(future.done, timeout, what="the goal's result")
        return future.result()

    def paused_at(self) -> int:
        """Pause (SetSimulationState) and return the step count it paused at."""
        assert self.set_state(PAUSED).result == RESULT_OK
        return self.steps()

    def stepped(self, since: int) -> list[int]:
        """The steps of the distinct samples received after step ``since``."""
        return sorted({s.step for s in self.samples if s.step > since})


def bare(steps: int) -> Simulator:
    sim = Simulator(CONFIG)
    sim.step(steps)  # one call: the oracle
    return sim


def exactly(rig: Rig, steps: int) -> None:
    """The node's state is the bare Simulator's after ``steps`` steps, bit for bit."""
    time_ns, positions, velocities, _ = rig.sim.state()
    oracle = bare(steps)
    assert (time_ns, positions, velocities) == (oracle.time_ns, oracle.positions, oracle.velocities)


# ---------------------------------------------------------------- without the package
def test_without_the_package_the_node_runs_on_and_says_so_once(ros_context, executor, monkeypatch):
    from twor_sim.ros.parts import simulation_control
    from twor_sim.ros.simulator_node import SimulatorNode

    for name in ("simulation_interfaces", "simulation_interfaces.msg", "simulation_interfaces.srv",
                 "simulation_interfaces.action"):
        monkeypatch.setitem(sys.modules, name, None)  # import fails: as where it is not installed
    monkeypatch.setattr(simulation_control, "_said_not_installed", False)  # (a new process)
    rig = Harness(ros_context, executor, real_time_factor=20.0, **X0)
    second = SimulatorNode(context=ros_context, node_name="second_simulator", namespace="/other")
    executor.add_node(second)  # a second simulator in the process (a fleet) says nothing more
    second.get_logger().info("built")  # after all it said (one /rosout publisher: in order)
    logs: list[Log] = []
    rig.node.create_subscription(Log, "/rosout", logs.append, ROSOUT_QOS)
    rig.spin_until(lambda: any(NOT_INSTALLED in m.msg for m in logs) and any(m.msg == "built" for m in logs),
                   what="the first simulator's line and all the second said")
    said = [m for m in logs if NOT_INSTALLED in m.msg]
    assert len(said) == 1 and said[0].level == Log.INFO and said[0].name == "simulator"
    names = {s.srv_name for s in rig.sim.services}  # (as given to create_service)
    assert {"~/reset", "~/set_paused"} <= names and not names & set(STANDARD_SERVICES)
    assert not any(type(w).__name__ == "ActionServer" for w in rig.sim.waitables)
    assert rig.call(rig.pause_cli, SetBool.Request(data=True)).success  # its own services work
    assert rig.call(rig.reset_cli, Trigger.Request()).success
    assert rig.call(rig.pause_cli, SetBool.Request(data=False)).success
    rig.until_step(rig.steps() + 5 * PER_SAMPLE)  # and it runs on
    assert len([m for m in logs if NOT_INSTALLED in m.msg]) == 1


# ------------------------------------------------------------------- with the package
def test_features_are_exactly_what_is_supported(ros_context, executor, standard):
    rig = Rig(ros_context, executor, standard)
    features = rig.call(rig.features_cli, standard.GetSimulatorFeatures.Request()).features
    assert set(features.features) == SUPPORTED and len(features.features) == len(SUPPORTED)
    assert list(features.spawn_formats) == [] and "SCOPE_STATE" in features.custom_info


def test_states_playing_paused_stopped_and_their_refusals(ros_context, executor, standard):
    rig = Rig(ros_context, executor, standard, real_time_factor=20.0)
    assert rig.state() == PLAYING
    assert rig.set_state(PLAYING).result == ALREADY_IN_TARGET_STATE
    rig.until_step(3 * PER_SAMPLE)
    at = rig.paused_at()
    assert rig.state() == PAUSED
    assert rig.set_state(PAUSED).result == ALREADY_IN_TARGET_STATE
    assert rig.steps() == at  # paused: time stands still (the responses are the sync points)
    # Stopped: reset (the arm's state, not simulated time) and paused.
    assert rig.set_state(STOPPED).result == RESULT_OK
    assert rig.state() == STOPPED and rig.steps() == at
    _, positions, velocities, _ = rig.sim.state()
    assert positions == (0.3, -0.5) and velocities == (0.5, -1.0)
    assert rig.set_state(STOPPED).result == ALREADY_IN_TARGET_STATE
    refused = rig.set_state(PAUSED)
    assert refused.result == INCORRECT_TRANSITION and "stopped" in refused.error_message
    assert rig.state() == STOPPED
    for state, code in ((QUITTING, RESULT_FEATURE_UNSUPPORTED), (4, RESULT_FEATURE_UNSUPPORTED),
                        (5, RESULT_FEATURE_UNSUPPORTED), (42, RESULT_NOT_FOUND)):
        refused = rig.set_state(state)
        assert refused.result == code and refused.error_message
    assert rig.state() == STOPPED
    assert rig.set_state(PLAYING).result == RESULT_OK
    rig.until_step(at + 3 * PER_SAMPLE)
    assert rig.state() == PLAYING
    assert rig.set_state(STOPPED).result == RESULT_OK  # from playing
    assert rig.state() == STOPPED
    # The node's own ~/set_paused plays a stopped simulation too (it is no longer stopped).
    assert rig.call(rig.pause_cli, SetBool.Request(data=False)).success
    assert rig.state() == PLAYING


def test_reset_simulation_resets_the_state_only_and_refuses_other_scopes(ros_context, executor, standard):
    rig = Rig(ros_context, executor, standard, real_time_factor=20.0)
    rig.until_step(5 * PER_SAMPLE)
    at = rig.paused_at()
    request = standard.ResetSimulation.Request
    for scope in (request.SCOPE_DEFAULT, request.SCOPE_TIME, request.SCOPE_SPAWNED, request.SCOPE_ALL, 3):
        refused = rig.call(rig.reset_sim_cli, request(scope=scope)).result
        assert refused.result == RESULT_FEATURE_UNSUPPORTED and "SCOPE_STATE" in refused.error_message
    exactly(rig, at)  # nothing changed
    assert rig.call(rig.reset_sim_cli, request(scope=request.SCOPE_STATE)).result.result == RESULT_OK
    time_ns, positions, velocities, _ = rig.sim.state()
    assert time_ns == bare(at).time_ns and positions == (0.3, -0.5) and velocities == (0.5, -1.0)
    assert rig.state() == PAUSED  # a reset keeps the pause


def test_step_simulation_steps_exactly_publishing_each_boundary_reached(ros_context, executor, standard):
    rig = Rig(ros_context, executor, standard, real_time_factor=20.0)
    refused = rig.step(1)
    assert refused.result == RESULT_OPERATION_FAILED and "not paused" in refused.error_message
    rig.until_step(2 * PER_SAMPLE)
    at = rig.paused_at()
    total = at
    for n in (1, 7, 2, 25, 0, 1234):  # through boundaries and between them
        assert rig.step(n).result == RESULT_OK
        new = [k for k in range(total + 1, total + n + 1) if k % PER_SAMPLE == 0]
        total += n
        exactly(rig, total)
        assert rig.state() == PAUSED
        if new:  # the last boundary reached went out (the last sample: never lost)
            last = new[-1]
            rig.spin_until(lambda last=last: last in rig.stepped(at), what=f"the sample at step {last}")
        if n <= 25:  # a few samples: every one arrives (of many, a subscriber may lose some)
            assert set(new) <= set(rig.stepped(at))
    want = [k for k in range(at + 1, total + 1) if k % PER_SAMPLE == 0]
    assert set(rig.stepped(at)) <= set(want)  # none between boundaries, none beyond
    assert rig.samples[-1].x == (*bare(want[-1]).positions, *bare(want[-1]).velocities)
    # Playing on from between two boundaries: the next sample is at the next boundary.
    assert rig.set_state(PLAYING).result == RESULT_OK
    rig.until_step(total + 3 * PER_SAMPLE)
    assert rig.stepped(want[-1])[0] == math.ceil((total + 1) / PER_SAMPLE) * PER_SAMPLE


def test_simulate_steps_gives_feedback_and_ends_paused_exactly_there(ros_context, executor, standard):
    from action_msgs.msg import GoalStatus

    rig = Rig(ros_context, executor, standard, real_time_factor=20.0)
    rig.until_step(PER_SAMPLE)
    at = rig.paused_at()
    feedback = []
    n = 20_005
    goal = rig.send_goal(n, feedback)
    done = rig.result_of(goal)
    assert done.status == GoalStatus.STATUS_SUCCEEDED
    assert done.result.result.result == RESULT_OK
    exactly(rig, at + n)
    assert rig.state() == PAUSED
    # The server sends a last feedback (n done) before the result, but feedback and result travel
    # on different DDS entities and rclpy's client drops feedback of a goal whose result it has
    # taken: the last one may not arrive. What arrives is consistent and in order.
    rig.spin_until(lambda: feedback, what="feedback")
    deadline = time.monotonic() + 1.0
    while feedback[-1].completed_steps != n and time.monotonic() < deadline:
        rig.executor.spin_once(timeout_sec=0.05)
    assert all(f.completed_steps + f.remaining_steps == n for f in feedback)
    completed = [f.completed_steps for f in feedback]
    assert completed == sorted(completed) and completed[-1] <= n
    want = [k for k in range(at + 1, at + n + 1) if k % PER_SAMPLE == 0]
    rig.spin_until(lambda: want[-1] in rig.stepped(at), what="the last sample stepped to")
    assert set(rig.stepped(at)) <= set(want)  # on boundaries only (every one: test/sim/test_exact_steps.py)


def test_simulate_steps_cancelled_stays_paused_where_it_got_to(ros_context, executor, standard):
    from action_msgs.msg import GoalStatus

    rig = Rig(ros_context, executor, standard, real_time_factor=20.0)
    rig.until_step(PER_SAMPLE)
    at = rig.paused_at()
    feedback = []
    goal = rig.send_goal(10**15, feedback)  # for ever, but for the cancel
    rig.spin_until(lambda: feedback, what="a first feedback")
    busy = rig.step(1)  # one run at a time
    assert busy.result == RESULT_INCORRECT_STATE and "already stepping" in busy.error_message
    cancel = goal.cancel_goal_async()
    rig.spin_until(cancel.done, what="the cancel's response")
    assert len(cancel.result().goals_canceling) == 1
    done = rig.result_of(goal)
    assert done.status == GoalStatus.STATUS_CANCELED
    result = done.result.result
    assert result.result == RESULT_OPERATION_FAILED and result.error_message.startswith("cancelled after ")
    got = int(result.error_message.split()[2])
    assert got > 0 and rig.steps() == at + got
    exactly(rig, at + got)
    assert rig.state() == PAUSED
    assert rig.step(3).result == RESULT_OK  # and steps again from there
    exactly(rig, at + got + 3)


def test_simulate_steps_refused_when_playing_and_ended_by_an_unpause(ros_context, executor, standard):
    from action_msgs.msg import GoalStatus

    rig = Rig(ros_context, executor, standard, real_time_factor=20.0)
    done = rig.result_of(rig.send_goal(5, []))
    assert done.status == GoalStatus.STATUS_ABORTED
    refused = done.result.result
    assert refused.result == RESULT_OPERATION_FAILED and "not paused" in refused.error_message
    rig.until_step(PER_SAMPLE)
    rig.paused_at()
    feedback = []
    goal = rig.send_goal(10**15, feedback)
    rig.spin_until(lambda: feedback, what="a first feedback")
    assert rig.call(rig.pause_cli, SetBool.Request(data=False)).success  # the node's own service
    done = rig.result_of(goal)
    assert done.status == GoalStatus.STATUS_ABORTED
    assert done.result.result.error_message.startswith("unpaused after ")
    assert rig.state() == PLAYING


def test_a_stop_of_the_node_during_a_run_ends_it(ros_context, executor, standard):
    rig = Rig(ros_context, executor, standard, real_time_factor=20.0)
    rig.until_step(PER_SAMPLE)
    rig.paused_at()
    feedback = []
    rig.send_goal(10**15, feedback)
    rig.spin_until(lambda: feedback, what="a first feedback")

    def physics_threads() -> int:
        return sum(t.name == "twor_sim_physics" and t.is_alive() for t in threading.enumerate())

    before = physics_threads()
    assert before >= 1
    rig.sim.stop_physics()  # returns once its physics thread has ended: mid-run, at a chunk
    assert physics_threads() == before - 1 and not rig.sim.failed


def test_destroyed_after_its_context_went_down(standard):
    """As after a physics failure (the node shuts its context down): destroy_node still works."""
    from twor_sim.ros.simulator_node import SimulatorNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    sim = SimulatorNode(context=ctx, autostart=False)
    assert any(type(w).__name__ == "ActionServer" for w in sim.waitables)
    ctx.try_shutdown()
    sim.destroy_node()
    sim.destroy_node()  # idempotent


def test_ctrl_c_ends_a_node_in_the_middle_of_a_long_run(ros_context, executor, standard, tmp_path):
    """Out of process (``python -m twor_sim.ros.simulator_node``, this python): SIGINT while
    a SimulateSteps goal of 10^15 steps runs: a clean exit (status 0, no traceback)."""
    from rclpy.action import ActionClient
    from rclpy.node import Node

    path = os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH", "")) if p)
    env = dict(os.environ, PYTHONPATH=path, PYTHONUNBUFFERED="1")
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and env["ROS_DOMAIN_ID"]
    proc = subprocess.Popen([sys.executable, "-m", "twor_sim.ros.simulator_node", "--ros-args", "-r",
                             "__node:=stepped_sim"], env=env, cwd=tmp_path, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        node = Node("ctrl_c_tester", context=ros_context)
        executor.add_node(node)
        set_cli = node.create_client(standard.SetSimulationState, "/stepped_sim/set_simulation_state")
        assert set_cli.wait_for_service(timeout_sec=30.0), "the process's set_simulation_state"
        request = standard.SetSimulationState.Request()
        request.state.state = PAUSED
        future = set_cli.call_async(request)
        spin_until(executor, future.done, 30.0, "the pause")
        assert future.result().result.result == RESULT_OK
        action = ActionClient(node, standard.SimulateSteps, "/stepped_sim/simulate_steps")
        assert action.wait_for_server(timeout_sec=30.0)
        feedback = []
        sent = action.send_goal_async(standard.SimulateSteps.Goal(steps=10**15),
                                      feedback_callback=lambda m: feedback.append(m.feedback))
        spin_until(executor, lambda: sent.done() and feedback, 30.0, "the run's first feedback")
        out, err = stop_cleanly(proc, timeout=20.0, name="simulator_node")
        assert NOT_INSTALLED not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=20.0)


# ------------------------------------------------------------ CI: under the ROS overlay
def _overlay_setup() -> Path | None:
    """The ROS install's setup script: ``$TWOR_SIM_ROS_SETUP``, else the overlay cache's
    ``env.sh`` (a complete build of ../shared/ros-src/build.sh); None where there is none."""
    given = os.environ.get("TWOR_SIM_ROS_SETUP")
    if given:
        return Path(given)
    cache = Path.home() / ".cache" / "twor_sim" / "ros-overlay"
    return cache / "env.sh" if (cache / ".complete").is_file() else None


@pytest.mark.real_ros
@pytest.mark.slow
def test_the_standard_under_the_ros_overlay():
    """Where this python cannot import simulation_interfaces but a ROS install can (the
    default venv, with the overlay built: CI), run this file's tests under that install's
    python; every one must pass, none skipped."""
    try:
        import simulation_interfaces  # noqa: F401

        honest_skip("simulation_interfaces is importable here: this file's tests ran in this python")
    except ImportError:
        pass
    setup = _overlay_setup()
    if setup is None or not setup.is_file():
        if os.environ.get("CI") == "true" and (REPO.parent / "shared" / "ros-src" / "build.sh").is_file():
            pytest.fail("no ROS overlay found, though CI=true and ../shared/ros-src/build.sh exists "
                        "(.ci/run should have built it)")
        pytest.skip("no ROS install with simulation_interfaces found (set TWOR_SIM_ROS_SETUP, or build the "
                    "overlay: bash ../shared/ros-src/build.sh ~/.cache/twor_sim/ros-overlay)")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env["PATH"] = ":".join(p for p in env.get("PATH", "").split(":") if p != str(Path(sys.executable).parent))
    env["TWOR_SIM_TEST_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]  # this session's domain (claimed by conftest)
    script = (f'set +u; source "{setup}" && export PYTHONPATH="{REPO}${{PYTHONPATH:+:$PYTHONPATH}}" && '
              f'python3 -m pytest -q -p no:cacheprovider -rs "{Path(__file__)}" '
              '-k "not under_the_ros_overlay"')
    proc = subprocess.run(["bash", "-c", script], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, f"under {setup}:\n{proc.stdout[-4000:]}\n{proc.stderr[-2000:]}"
    assert " skipped" not in proc.stdout.splitlines()[-1], proc.stdout[-2000:]
