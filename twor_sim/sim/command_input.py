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
from .delay import due_step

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

    #: wait_for_command and no valid command yet: brakes on.
    HELD = "held"
    #: No command yet: zero torque.
    NONE = "none"
    #: A valid command in force.
    ACTIVE = "active"
    #: The last command is older than command_timeout: zero torque.
    TIMED_OUT = "timed_out"


class CommandInput:
    """The commands of a :class:`~twor_sim.sim.simulation.Simulator` (a base class of it, not
    used alone). The rules, all in simulated time, so the same in every time mode:

    * the torque applied is the last valid command clamped to ±``effort_limits``;
    * ``command_timeout`` (s, 0 disables): that long after a command took effect with no
      newer one, the torque is 0 until a new one arrives;
    * ``wait_for_command``: until the first valid command (after start or :meth:`reset`)
      the arm is held still ("brakes on"): θ stays, θ̇ = 0, torque 0, time runs;
    * ``command_delay`` d (sample periods): a command taken at sample boundary k takes
      effect at boundary k + d (every step is a boundary without a ``schedule``).

    It reads the simulator's ``_config``, ``_steps``, ``_delay`` and ``_next_boundary``; it
    keeps ``_command``, ``_command_step``, ``_applied``, ``_last_applied`` and ``_status``."""

    @property
    def applied_effort(self) -> tuple[float, float]:
        """The torque the *next* step will apply, given what is known now (the last valid
        command clamped to ±effort_limits; 0 with no command, while held, or once the
        command has timed out). It changes when a command arrives or times out, on
        :meth:`reset` and on :meth:`reconfigure`. For the torque of the step just taken
        see :attr:`last_applied_effort`."""
        return self._applied

    @property
    def last_applied_effort(self) -> tuple[float, float]:
        """The torque applied in the most recent step taken, (0, 0) before the first one.
        Differs from :attr:`applied_effort` when something changed since that step: e.g.
        when a command times out at the end of :meth:`step`, every step of it used the
        command (this) but the next gets 0 (``applied_effort``). :meth:`reset` and
        :meth:`reconfigure` leave it as it is: it describes the past step."""
        return self._last_applied

    @property
    def pending_commands(self) -> int:
        """Commands taken but not yet in force (``command_delay``)."""
        return len(self._delay)

    @property
    def command_status(self) -> str:
        return self._status

    @property
    def last_command(self) -> tuple[float, float] | None:
        """The valid command in force (before clamping; with ``command_delay``, the last one
        that came due), None after reset."""
        return self._command

    # ---------------------------------------------------------------------- commands
    def set_command(self, effort: Sequence[float]) -> tuple[float, float]:
        """Take a torque command [τ1, τ2] (N·m). Returns it as clamped for application.

        Raises :class:`CommandRejected` (and changes nothing) unless ``effort`` is exactly
        two finite numbers. With ``command_delay`` d > 0 it joins the delay line and takes
        effect d sample boundaries from now.
        """
        tau1, tau2 = torque_pair(effort, what="command", error=CommandRejected)
        delay = self._config.command_delay
        if delay:
            self._delay.push(due_step(self._steps, delay, self._next_boundary), (tau1, tau2))
            l1, l2 = self._config.effort_limits
            return clamped(tau1, l1), clamped(tau2, l2)
        self._command = (tau1, tau2)
        self._command_step = self._steps
        self._update_applied()
        return self._applied

    def _update_applied(self) -> None:
        c = self._config
        if self._command is None:
            self._status = CommandStatus.HELD if c.wait_for_command else CommandStatus.NONE
            self._applied = (0.0, 0.0)
        elif c.command_timeout > 0.0 and self._steps - self._command_step >= self._timeout_steps():
            self._status = CommandStatus.TIMED_OUT
            self._applied = (0.0, 0.0)
        else:
            self._status = CommandStatus.ACTIVE
            l1, l2 = c.effort_limits
            tau1, tau2 = self._command
            self._applied = (clamped(tau1, l1), clamped(tau2, l2))

    def _timeout_steps(self) -> int:
        """How many steps a command stays in force: ceil(command_timeout · physics_rate)."""
        return timeout_steps(self._config.command_timeout, self._config.physics_rate)

    def _release_due(self) -> None:
        """Put in force the delayed command due by now (if any); its timeout counts from
        when it is due."""
        due = self._delay.release(self._steps)
        if due is not None:
            self._command_step, self._command = due
            self._update_applied()
