"""The simulation-control part of the ROS simulation standard (``simulation_interfaces``: what
Gazebo, Isaac Sim and O3DE implement) for one ``simulator`` node, under its private names:
``~/get_simulator_features``, ``~/reset_simulation``, ``~/get_simulation_state``,
``~/set_simulation_state``, ``~/step_simulation`` and the action ``~/simulate_steps``.
docs/interface.md ("The ROS simulation standard") is the contract.

:func:`offer` makes them where the package is importable (it is optional) and otherwise says so in one
info line per process. Requests are taken on the node's executor, in a reentrant callback group of their
own. Exact steps (:class:`~twor_sim.sim.exact_steps.ExactSteps`) run in chunks on the physics thread; the
step service and the action's execute callback are coroutines that await the run's progress, so neither
the executor nor the lock is held while it runs, a cancel is taken between two chunks, and a stop of the
node ends the physics thread at its next chunk.
"""

from __future__ import annotations

import time
from types import SimpleNamespace

from rclpy.action import ActionServer, CancelResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from ...sim.exact_steps import NotSteppable, RunEnd, StepRun
from ...sim.sample_loop import SampleLoop
from ...sim.time_modes import Halt
from .simulator_status import SimulatorStatus

__all__ = ["SimulationControl", "offer", "FEATURES", "FEEDBACK_EVERY_NS"]

#: The SimulatorFeatures this node supports, exactly (simulation_interfaces/msg/SimulatorFeatures).
FEATURES = ("SIMULATION_RESET", "SIMULATION_RESET_STATE", "SIMULATION_STATE_GETTING",
            "SIMULATION_STATE_SETTING", "SIMULATION_STATE_PAUSE", "STEP_SIMULATION_SINGLE",
            "STEP_SIMULATION_MULTIPLE", "STEP_SIMULATION_ACTION")

#: At most this often (wall ns) a step run in flight wakes the executor for feedback (its end at once).
FEEDBACK_EVERY_NS = 50_000_000

CUSTOM_INFO = ("twor_sim simulator (the 2R arm): ResetSimulation resets the arm's state only "
               "(SCOPE_STATE; simulated time runs on, stamps stay monotonic); STATE_STOPPED = reset "
               "and paused; StepSimulation/SimulateSteps: exact steps of 1/physics_rate while paused; "
               "docs/interface.md")

_NOT_INSTALLED = ("simulation_interfaces is not installed: the ROS simulation standard's services "
                  "(~/get_simulator_features, ~/step_simulation, ...) are not offered; ~/reset and "
                  "~/set_paused are")


def interfaces() -> SimpleNamespace:
    """The types of ``simulation_interfaces`` this module uses. Raises ``ImportError``
    where the package is not installed."""
    from simulation_interfaces import action, msg, srv

    return SimpleNamespace(SimulateSteps=action.SimulateSteps, Result=msg.Result,
                           SimulationState=msg.SimulationState, SimulatorFeatures=msg.SimulatorFeatures,
                           GetSimulationState=srv.GetSimulationState,
                           GetSimulatorFeatures=srv.GetSimulatorFeatures, ResetSimulation=srv.ResetSimulation,
                           SetSimulationState=srv.SetSimulationState, StepSimulation=srv.StepSimulation)


_said_not_installed = False


def offer(node: Node, lock, loop: SampleLoop, wake, status: SimulatorStatus) -> SimulationControl | None:
    """The standard's services and action on ``node`` (a :class:`SimulationControl`), or None
    where ``simulation_interfaces`` is not importable: then one info line says so, the first
    time in this process."""
    global _said_not_installed
    try:
        types = interfaces()
    except ImportError:
        if not _said_not_installed:
            _said_not_installed = True
            node.get_logger().info(_NOT_INSTALLED)
        return None
    return SimulationControl(node, lock, loop, wake, status, types)


class _Progress:
    """A step run's progress, from the physics thread (:meth:`report`, the loop's
    ``on_progress``) to a coroutine on the executor (``await progress``: until a report
    since the last await). Wakes the executor at the run's end and at most every
    :data:`FEEDBACK_EVERY_NS` before it."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self._new = False
        self._woken_ns = time.monotonic_ns()

    def report(self, run: StepRun) -> None:
        self._new = True
        now = time.monotonic_ns()
        if run.ended is None and now - self._woken_ns < FEEDBACK_EVERY_NS:
            return  # (the coroutine sees it at the executor's next look anyway)
        self._woken_ns = now
        executor = self._node.executor
        if executor is not None:
            try:
                executor.wake()
            except RuntimeError:  # its guard condition destroyed: the executor is shutting down
                pass

    def __await__(self):
        while not self._new:
            yield  # an rclpy task: run again at the executor's next look
        self._new = False


class SimulationControl:
    """The standard's simulation control for one simulator (module docstring). ``lock``: the
    node's :class:`~twor_sim.ros.process.runtime.CountedLock`, held around every use of ``loop``;
    ``wake()``: the physics thread looks again; ``status``: told of resets and pauses;
    ``types``: :func:`interfaces`."""

    def __init__(self, node: Node, lock, loop: SampleLoop, wake, status: SimulatorStatus,
                 types: SimpleNamespace) -> None:
        self._node, self._lock, self._loop, self._wake, self._status, self._t = (
            node, lock, loop, wake, status, types)
        self._goal_runs: dict[int, StepRun] = {}  # id(goal handle) -> its run
        group = ReentrantCallbackGroup()
        t = types
        for srv_type, name, callback in (
                (t.GetSimulatorFeatures, "~/get_simulator_features", self._on_features),
                (t.ResetSimulation, "~/reset_simulation", self._on_reset),
                (t.GetSimulationState, "~/get_simulation_state", self._on_get_state),
                (t.SetSimulationState, "~/set_simulation_state", self._on_set_state),
                (t.StepSimulation, "~/step_simulation", self._on_step)):
            node.create_service(srv_type, name, callback, callback_group=group)
        self._action = ActionServer(node, t.SimulateSteps, "~/simulate_steps", self._execute,
                                    cancel_callback=self._on_cancel, callback_group=group)

    def destroy(self) -> None:
        """Destroy the action server (the services go with the node); idempotent. Nothing to
        do once the node's context is shut down (rclpy has let go of its waitables then)."""
        if self._action is not None and self._action in list(self._node.waitables):
            self._action.destroy()
        self._action = None

    # -------------------------------------------------------------------- helpers
    def _result(self, code: int, message: str = ""):
        return self._t.Result(result=code, error_message=message)

    def _state(self) -> int:
        """The SimulationState now (lock held): stopped, paused (a fault too), or playing."""
        s, loop = self._t.SimulationState, self._loop
        if loop.stopped:
            return s.STATE_STOPPED
        return s.STATE_PAUSED if loop.halted in (Halt.PAUSED, Halt.FAULT) else s.STATE_PLAYING

    # ------------------------------------------------------------------- services
    def _on_features(self, request, response):
        f = self._t.SimulatorFeatures
        response.features.features = [getattr(f, name) for name in FEATURES]
        response.features.custom_info = CUSTOM_INFO
        return response

    def _on_reset(self, request, response):
        r = self._t.Result
        if request.scope != request.SCOPE_STATE:
            response.result = self._result(
                r.RESULT_FEATURE_UNSUPPORTED,
                f"scope {request.scope}: this simulator resets the arm's state only (SCOPE_STATE = "
                f"{request.SCOPE_STATE}); simulated time runs on (stamps stay monotonic) and nothing "
                "is spawned")
            return response
        with self._lock.counted():
            self._loop.reset()
            self._status.after_reset()
        self._wake()
        self._node.get_logger().info("state reset (ResetSimulation): initial state, commands cleared")
        response.result = self._result(r.RESULT_OK)
        return response

    def _on_get_state(self, request, response):
        with self._lock.counted():
            response.state.state = self._state()
        response.result = self._result(self._t.Result.RESULT_OK)
        return response

    def _on_set_state(self, request, response):
        s, r, t = self._t.SimulationState, self._t.Result, self._t.SetSimulationState.Response
        target = request.state.state
        names = {s.STATE_STOPPED: "stopped", s.STATE_PLAYING: "playing", s.STATE_PAUSED: "paused"}
        if target in (s.STATE_QUITTING, s.STATE_NO_WORLD, s.STATE_LOADING_WORLD):
            response.result = self._result(r.RESULT_FEATURE_UNSUPPORTED, (
                f"state {target}: this simulator has no worlds to load and is ended by its process "
                "(SIGINT), not by a state; it sets stopped (0), playing (1) and paused (2)"))
            return response
        if target not in names:
            response.result = self._result(r.RESULT_NOT_FOUND, f"no simulation state {target}")
            return response
        loop = self._loop
        with self._lock.counted():
            current = self._state()
            already = {s.STATE_STOPPED: loop.stopped, s.STATE_PAUSED: loop.paused,
                       s.STATE_PLAYING: not loop.paused}[target]
            if target == s.STATE_PLAYING and loop.sim.fault is not None:
                code, message = t.STATE_TRANSITION_ERROR, f"the state diverged, reset first: {loop.sim.fault}"
            elif target == s.STATE_PAUSED and loop.stopped:
                code, message = t.INCORRECT_TRANSITION, ("stopped is paused already, at the initial state: "
                                                         "play it, or step it (~/step_simulation)")
            elif already:
                code, message = t.ALREADY_IN_TARGET_STATE, f"already {names[target]}"
            else:
                if target == s.STATE_STOPPED:
                    loop.stop()
                    self._status.after_reset()
                else:
                    loop.set_paused(target == s.STATE_PAUSED)
                    self._status.diagnose()
                code, message = r.RESULT_OK, ""
        if code == r.RESULT_OK:
            self._wake()
            self._node.get_logger().info(f"simulation {names[current]} -> {names[target]} "
                                         "(SetSimulationState)")
        response.result = self._result(code, message)
        return response

    async def _on_step(self, request, response):
        response.result, _ = await self._run_steps(request.steps)
        return response

    # --------------------------------------------------------------------- action
    def _on_cancel(self, goal_handle) -> CancelResponse:
        with self._lock.counted():
            run = self._goal_runs.get(id(goal_handle))
            if run is not None and self._loop.exact.in_flight is run:
                self._loop.exact.cancel()
        return CancelResponse.ACCEPT

    async def _execute(self, goal_handle):
        action = self._t.SimulateSteps
        n = goal_handle.request.steps

        def feedback(done: int, remaining: int) -> None:
            goal_handle.publish_feedback(action.Feedback(completed_steps=done, remaining_steps=remaining))

        if goal_handle.is_cancel_requested:  # cancelled before it began
            goal_handle.canceled()
            return action.Result(result=self._result(self._t.Result.RESULT_OPERATION_FAILED,
                                                     f"cancelled after 0 of {n} steps"))
        key = id(goal_handle)
        try:
            result, ended = await self._run_steps(n, feedback, key)
        finally:
            self._goal_runs.pop(key, None)
        if ended == RunEnd.CANCELLED and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif result.result == self._t.Result.RESULT_OK:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return action.Result(result=result)

    # ------------------------------------------------------------------ step runs
    async def _run_steps(self, n: int, feedback=None, goal: int | None = None):
        """Exactly ``n`` steps while paused, on the physics thread; awaited here (on the
        executor) with ``feedback(done, remaining)`` at each look. Returns (Result, RunEnd
        value or None when refused)."""
        r = self._t.Result
        progress = _Progress(self._node)
        with self._lock.counted():
            try:
                run = self._loop.exact.start(n, progress.report)
            except NotSteppable as e:
                # StepSimulation.srv and SimulateSteps.action: not paused -> OPERATION_FAILED.
                running = e.reason == NotSteppable.RUNNING
                code = r.RESULT_OPERATION_FAILED if running else r.RESULT_INCORRECT_STATE
                return self._result(code, str(e)), None
            if goal is not None:
                self._goal_runs[goal] = run
        self._wake()
        while run.ended is None:
            await progress
            done = run.done
            if feedback is not None and run.ended is None:
                feedback(done, n - done)
        done = run.done
        if feedback is not None:
            feedback(done, n - done)
        if run.ended == RunEnd.DONE:
            return self._result(r.RESULT_OK), run.ended
        return self._result(r.RESULT_OPERATION_FAILED, self._why(run)), run.ended

    def _why(self, run: StepRun) -> str:
        after = f"after {run.done} of {run.steps} steps"
        return {
            RunEnd.CANCELLED: f"cancelled {after}; paused there",
            RunEnd.UNPAUSED: f"unpaused {after} (~/set_paused or SetSimulationState): simulated time runs on",
            RunEnd.STOPPED: f"stopped {after} (SetSimulationState STATE_STOPPED): reset and paused",
            RunEnd.FAULT: f"the state diverged {after}: {self._loop.sim.fault}",
            RunEnd.LIMIT: f"the run limit (run_until) was reached {after}",
        }.get(run.ended, f"{run.ended} {after}")
