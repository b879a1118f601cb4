"""The command side of a :class:`~twor_sim.sim.simulation.Simulator`: which torque command is
in force, and the torque it applies (N·m, clamped to ±``effort_limits``).

A bad command raises :class:`CommandRejected` and changes nothing. ``command_timeout``
(simulated s, 0: never) drops the torque to 0 that long after the command took effect;
``wait_for_command`` holds the arm still until the first command; ``command_delay`` d makes a
command act d sample boundaries later (:mod:`twor_sim.sim.delay`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..validation import torque_pair
from .delay import DelayLine, due_step

__all__ = ["CommandRejected", "CommandStatus", "CommandInput", "clamped", "timeout_steps"]


def clamped(tau, limit, minimum=min, maximum=max):
    """``tau`` clamped to ±``limit`` (floats; numpy arrays with np.minimum, np.maximum)."""
    return minimum(maximum(tau, -limit), limit)


def timeout_steps(command_timeout: float, physics_rate: float) -> int:
    """How many steps a command stays in force: ceil(command_timeout · physics_rate), >= 1."""
    return max(1, math.ceil(command_timeout * physics_rate - 1e-9))


class CommandRejected(ValueError):
    """A torque command that was not applied; the message says why."""


class CommandStatus:
    """What drives the arm now (see :attr:`Simulator.command_status`)."""

    HELD = "held"  # wait_for_command and no valid command yet: brakes on
    NONE = "none"  # no command yet: zero torque
    ACTIVE = "active"  # a valid command in force
    TIMED_OUT = "timed_out"  # the last command is older than command_timeout: zero torque


class CommandInput:
    """The commands of one :class:`~twor_sim.sim.simulation.Simulator`, an object it holds
    and tells the step count (``step``). The rules, all in simulated time, so the same in
    every time mode:

    * the torque applied is the last valid command clamped to ±``effort_limits``;
    * ``command_timeout`` (s, 0 disables): that long after a command took effect with no
      newer one, the torque is 0 until a new one arrives;
    * ``wait_for_command``: until the first valid command (after start or :meth:`clear`)
      the arm is held still ("brakes on"): θ stays, θ̇ = 0, torque 0, time runs;
    * ``command_delay`` d (sample periods): a command taken at sample boundary k takes
      effect at boundary k + d (``next_boundary(step)``: the first boundary after ``step``).

    Its fields, read by the simulator's loop: ``config``; ``command`` (the valid command in
    force, not clamped; with ``command_delay``, the last one due) and ``command_step`` (when it
    took effect); ``applied``, the torque the next step applies given what is known now, and
    ``last_applied``, that of the step just taken (a command timing out at the end of a run:
    it, while ``applied`` is 0 already; a reset leaves it); ``status``, a
    :class:`CommandStatus` value; ``delay``, the :class:`~twor_sim.sim.delay.DelayLine`."""

    def __init__(self, config) -> None:
        self.config = config
        self.delay = DelayLine()
        self.last_applied = (0.0, 0.0)
        self.clear(0)

    def clear(self, step: int) -> None:
        """No command, nothing delayed (the hold re-engages with ``wait_for_command``)."""
        self.command: tuple[float, float] | None = None
        self.command_step = step
        self.delay.clear()
        self.update(step)

    def set_command(self, effort: Sequence[float], step: int, next_boundary) -> tuple[float, float]:
        """Take a torque command [τ1, τ2] (N·m) at ``step``. Returns it as clamped for application.

        Raises :class:`CommandRejected` (and changes nothing) unless ``effort`` is exactly
        two finite numbers. With ``command_delay`` d > 0 it joins the delay line and takes
        effect d sample boundaries from now.
        """
        tau1, tau2 = torque_pair(effort, what="command", error=CommandRejected)
        delay = self.config.command_delay
        if delay:
            self.delay.push(due_step(step, delay, next_boundary), (tau1, tau2))
            l1, l2 = self.config.effort_limits
            return clamped(tau1, l1), clamped(tau2, l2)
        self.command = (tau1, tau2)
        self.command_step = step
        self.update(step)
        return self.applied

    def update(self, step: int) -> None:
        """``status`` and ``applied`` at ``step``."""
        c = self.config
        if self.command is None:
            self.status = CommandStatus.HELD if c.wait_for_command else CommandStatus.NONE
            self.applied = (0.0, 0.0)
        elif c.command_timeout > 0.0 and step - self.command_step >= self.timeout_steps():
            self.status = CommandStatus.TIMED_OUT
            self.applied = (0.0, 0.0)
        else:
            self.status = CommandStatus.ACTIVE
            l1, l2 = c.effort_limits
            tau1, tau2 = self.command
            self.applied = (clamped(tau1, l1), clamped(tau2, l2))

    def timeout_steps(self) -> int:
        """How many steps a command stays in force: ceil(command_timeout · physics_rate)."""
        return timeout_steps(self.config.command_timeout, self.config.physics_rate)

    def release_due(self, step: int) -> None:
        """Put in force the delayed command due by ``step`` (if any); its timeout counts from
        when it is due."""
        due = self.delay.release(step)
        if due is not None:
            self.command_step, self.command = due
            self.update(step)

    def snapshot(self) -> tuple:
        """What :meth:`restore` puts back (the command and the delay line only while
        something is delayed: else no step changes them)."""
        delayed = (self.command, self.command_step, self.delay.snapshot()) if len(self.delay) else None
        return self.applied, self.last_applied, self.status, delayed

    def restore(self, snapshot: tuple) -> None:
        self.applied, self.last_applied, self.status, delayed = snapshot
        if delayed is not None:
            self.command, self.command_step, queue = delayed
            self.delay.restore(queue)
