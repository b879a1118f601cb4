"""A ROS-free simulator of one 2R arm: state, simulated time, commands, limits, stepping.

Everything that decides what the arm does lives here (the node is a thin shell). Time is an integer count
of fixed steps of ``dt = 1 / physics_rate``; simulated time is derived from it, exactly, in integer
nanoseconds. The commands are a :class:`~twor_sim.sim.command_input.CommandInput` the simulator holds.
Friction and joint stops are terms of the ODE (:mod:`twor_sim.model.joint_loads`); the encoders'
imperfections are the publisher's (:mod:`twor_sim.sim.sensors`).

One loop runs every step: :meth:`Simulator.run`, in segments up to the next sample boundary, command
timeout, delayed command due or stop check. Finite or nothing: a segment whose state is not finite, or
faster than :data:`MAX_SPEED`, is never kept; the simulator goes back to the last good state, records
:attr:`Simulator.fault`, raises :class:`StateDiverged` and steps no more until :meth:`Simulator.reset`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from fractions import Fraction
from operator import attrgetter

from ..model.dynamics import energy
from ..model.integrators import make_stepper, run_steps
from ..model.joint_loads import friction_torque, limit_torque
from ..validation import shown_number, shown_pair
from .command_input import CommandInput, CommandRejected, CommandStatus
from .config import MAX_SPEED, SimConfig, keepable
from .pacing import ns_of_steps

__all__ = ["CommandRejected", "StateDiverged", "SimConfig", "Simulator", "CommandStatus", "MAX_SPEED",
           "STOP_CHECK_STEPS"]

#: Most steps :meth:`Simulator.run` runs between two looks at ``stop`` (a long sample must not delay a stop).
STOP_CHECK_STEPS = 10_000


class StateDiverged(ValueError):
    """A step whose result was not finite or absurd (|θ̇| > :data:`MAX_SPEED`): the
    simulator kept its last good state and steps no more until :meth:`Simulator.reset`.
    The message says which command and parameters led there."""


class Simulator:
    """One simulated arm. Not thread-safe: drive it from one thread.

    >>> sim = Simulator(SimConfig(initial_positions=(-math.pi / 2, 0.0)))  # hanging down
    >>> sim.step(1000)
    >>> sim.time_ns, abs(sim.positions[0] + math.pi / 2) < 1e-12
    (1000000000, True)
    """

    def __init__(self, config: SimConfig | None = None, schedule=None) -> None:
        config = SimConfig() if config is None else config
        self.schedule = schedule
        self._commands = CommandInput(config)
        ns_per_step = Fraction(1_000_000_000) / Fraction(config.physics_rate)  # exact
        self._ns_num, self._ns_den = ns_per_step.numerator, ns_per_step.denominator
        self._configure(config)
        self._steps = 0
        self.reset()

    # ------------------------------------------------------------------ configuration
    @property
    def config(self) -> SimConfig:
        return self._config

    def reconfigure(self, config: SimConfig | None = None, /, **changes) -> None:
        """Change the configuration at run time: a whole :class:`SimConfig`, or (the older
        form) fields to change in the current one, validated as a whole. On error nothing
        changes.

        ``physics_rate`` cannot change while running (simulated time is a step count).
        Initial state changes take effect at the next :meth:`reset`; a :attr:`fault` stays
        until then too.
        """
        if config is None:
            new = replace(self._config, **changes)
        elif changes:
            raise TypeError("reconfigure takes a SimConfig or fields to change, not both")
        elif not isinstance(config, SimConfig):
            raise TypeError(f"reconfigure takes a SimConfig (got {type(config).__name__})")
        else:
            new = config
        if new.physics_rate != self._config.physics_rate:
            raise ValueError("physics_rate cannot change at run time (restart the simulator)")
        self._configure(new)
        self._commands.update(self._steps)

    def _configure(self, c: SimConfig) -> None:
        self._config = self._commands.config = c
        # run(n, q1, q2, dq1, dq2, tau1, tau2): n steps of the configured scheme
        self._run_steps = run_steps(make_stepper(c.integrator, c.params, c.dt, joints=c.joints))

    @property
    def schedule(self):
        """The sample boundaries ``command_delay`` counts (an object with
        ``next_publish_step(step)``, e.g. :class:`~twor_sim.sim.pacing.PublishSchedule`);
        None: every step is one."""
        return self._schedule

    @schedule.setter
    def schedule(self, schedule) -> None:
        self._schedule = schedule
        self._next_boundary = (lambda s: s + 1) if schedule is None else schedule.next_publish_step

    # ---------------------------------------------------------------------- commands
    def set_command(self, effort) -> tuple[float, float]:
        """Take a torque command [τ1, τ2] (N·m); returns it clamped (:class:`CommandInput`).
        Raises :class:`CommandRejected` (nothing changes) for a bad one."""
        return self._commands.set_command(effort, self._steps, self._next_boundary)

    # What the commands make of it now (CommandInput's fields; its docstring says what each means).
    applied_effort = property(attrgetter("_commands.applied"), doc="The torque (N·m) the next step applies.")
    last_applied_effort = property(attrgetter("_commands.last_applied"),
                                   doc="The torque (N·m) of the last step taken, (0, 0) before the first.")
    command_status = property(attrgetter("_commands.status"), doc="A :class:`CommandStatus` value.")
    last_command = property(attrgetter("_commands.command"),
                            doc="The valid command in force, not clamped (None after reset).")

    @property
    def pending_commands(self) -> int:
        """Commands taken but not yet in force (``command_delay``)."""
        return len(self._commands.delay)

    # ------------------------------------------------------------------------- state
    @property
    def positions(self) -> tuple[float, float]:
        return self._state[0], self._state[1]

    @property
    def velocities(self) -> tuple[float, float]:
        return self._state[2], self._state[3]

    @property
    def steps(self) -> int:
        """Number of physics steps taken since construction (never reset)."""
        return self._steps

    @property
    def time_ns(self) -> int:
        """Simulated time since construction in integer nanoseconds: steps / physics_rate."""
        return self.steps_to_ns(self._steps)

    @property
    def time(self) -> float:
        return self.time_ns * 1e-9

    def first_step_at(self, time_ns: int) -> int:
        """The first step at or after simulated time ``time_ns`` (0 for times <= 0)."""
        return max(0, -(-time_ns * self._ns_den // self._ns_num))  # ceil(time_ns / ns per step), exact

    def steps_to_ns(self, steps: int) -> int:
        return ns_of_steps(steps, self._ns_num, self._ns_den)

    def energy(self) -> tuple[float, float]:
        """(T, V) of the current state."""
        return energy(self.positions, self.velocities, self._config.params)

    def joint_torques(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """(the Coulomb friction torque, the stops' torque) on each joint in the current
        state (N·m; not in ``JointState.effort``, which is the applied command)."""
        joints = self._config.joints
        friction = friction_torque(self.velocities, joints)
        stops = limit_torque(self.positions, self.velocities, joints)
        return (float(friction[0]), float(friction[1])), (float(stops[0]), float(stops[1]))

    @property
    def fault(self) -> str | None:
        """Why the simulator stopped stepping (its state diverged), or None. While set,
        :meth:`step` raises :class:`StateDiverged`; :meth:`reset` clears it."""
        return self._fault

    # ---------------------------------------------------------------------- stepping
    def step(self, n: int = 1) -> None:
        """Advance ``n`` fixed steps of dt (n ≥ 0), all or nothing: :meth:`run` without
        sample boundaries or stop checks."""
        self.run(n)

    def run(self, n: int, on_boundary: Callable[[], None] | None = None,
            stop: Callable[[], bool] | None = None) -> int:
        """Run ``n`` steps (n ≥ 0) in segments, each up to the next of: the end, the command
        timeout, the next delayed command due, and, when given, the next sample boundary of
        :attr:`schedule` (``on_boundary()`` is called there: the sample goes out, and a later fault goes
        back to it) and :data:`STOP_CHECK_STEPS` past the last look at ``stop()`` (asked at each boundary
        too, not before the first segment: True ends the run there). Returns the steps run.

        A segment whose state is not finite, or faster than :data:`MAX_SPEED`, is not kept:
        state, time and commands go back to the last boundary reached (or the call's start),
        :attr:`fault` says why, :class:`StateDiverged` is raised, and nothing steps again
        until :meth:`reset` (it is raised at once while :attr:`fault` is set).
        """
        if n < 0:
            raise ValueError(f"n must be >= 0 (got {n})")
        if self._fault is not None:
            raise StateDiverged(f"not stepping until reset: {self._fault}")
        cmd, start = self._commands, self._steps
        delay, timeout = cmd.delay, self._config.command_timeout > 0.0
        end = start + n
        back = (self._state, start, cmd.snapshot())  # where a fault goes back to
        boundary = end + 1 if on_boundary is None else self._next_boundary(start)  # (none: never reached)
        check = end if stop is None else start + STOP_CHECK_STEPS
        if delay:
            cmd.release_due(start)
        steps = start
        while steps < end:
            to = min(end, boundary, check)
            if timeout and cmd.status == CommandStatus.ACTIVE:  # up to the command's timeout
                to = min(to, cmd.command_step + cmd.timeout_steps())
            if delay:  # ... or to the next delayed command due
                to = min(to, delay.next_due)
            if cmd.status == CommandStatus.HELD:
                self._state = (self._state[0], self._state[1], 0.0, 0.0)
            else:
                try:
                    s = self._run_steps(to - steps, *self._state, *cmd.applied)
                except (ArithmeticError, ValueError):  # 1/0, math.cos(inf): diverged on the way
                    s = (math.nan,) * 4
                if not keepable(*s):  # once per segment (cheap)
                    self._diverged(min(end, boundary) - back[1], s, back)
                self._state = s
            cmd.last_applied = cmd.applied  # the torque of every step of this segment
            self._steps = steps = to
            cmd.update(to)
            if delay:
                cmd.release_due(to)
            if to == boundary:
                on_boundary()
                if steps < end:
                    back = (self._state, steps, cmd.snapshot())
                    boundary = self._next_boundary(steps)
                    check = steps if stop is not None else check  # a look at stop() at every boundary
            if to == check and steps < end:
                if stop():
                    return steps - start
                check = steps + STOP_CHECK_STEPS
        return n

    def _diverged(self, n: int, state: tuple, back: tuple) -> None:
        """Go back to ``back`` (state, steps, commands), record why (``n`` steps from there
        diverged to ``state``: the command and parameters) and raise StateDiverged."""
        cmd = self._commands
        command, applied = cmd.command, cmd.applied
        self._state, self._steps, snapshot = back
        cmd.restore(snapshot)
        c, p = self._config, self._config.params
        q1, q2, v1, v2 = state
        pair, num = shown_pair, shown_number
        said = "no command" if command is None else f"the command {pair(*command)} N*m"
        self._fault = (
            f"the state diverged in the {n} step(s) after t = {self.time:.6f} s (reached positions "
            f"{pair(q1, q2)} rad, velocities {pair(v1, v2)} rad/s; more than {MAX_SPEED:g} rad/s or not "
            f"finite) under {said}, applied as {pair(*applied)} N*m (effort_limits "
            f"{pair(*c.effort_limits)}), with masses {pair(p.m1, p.m2)}, lengths {pair(p.l1, p.l2)}, "
            f"gravity {num(p.g)}, damping {pair(*c.damping)}, integrator {c.integrator} at physics_rate "
            f"{num(c.physics_rate)}; kept the last finite state (t = {self.time:.6f} s)")
        raise StateDiverged(self._fault)

    def reset(self) -> None:
        """Back to the initial state, commands cleared (hold re-engages with
        ``wait_for_command``), :attr:`fault` cleared. Simulated time keeps running, so
        stamps stay monotonic."""
        c = self._config
        self._fault: str | None = None
        self._state = (*c.initial_positions, *((0.0, 0.0) if c.wait_for_command else c.initial_velocities))
        self._commands.clear(self._steps)
