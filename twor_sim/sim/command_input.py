"""The command side of a :class:`~twor_sim.sim.simulation.Simulator`: which torque command
is in force, and the torque it applies.

Commands:

* :meth:`Simulator.set_command` validates a torque command (two finite numbers,
  :func:`twor_sim.validation.torque_pair`). A bad one raises :class:`CommandRejected` with
  the reason and changes nothing.
* Applied torque = the last valid command clamped to ±``effort_limits``
  (:attr:`Simulator.applied_effort`: for the next step; :attr:`Simulator.last_applied_effort`:
  the torque the last step taken used, which is what a published sample reports).
* ``command_timeout`` (simulated seconds, 0 disables): once that much simulated time has
  passed since the last valid command, the applied torque is 0 until a new one arrives.
  Simulated time, not wall time, so the behaviour is the same in every time mode and
  deterministic in tests.
* ``wait_for_command``: until the first valid command (after start or :meth:`reset`)
  the arm is held still ("brakes on"): θ stays, θ̇ = 0, applied torque 0, time runs.
* ``command_delay`` d (sample periods): a command taken at sample boundary k takes effect
  at boundary k + d (:mod:`twor_sim.sim.delay`); until the first comes due after start or
  :meth:`reset` the arm gets what it gets with no command. ``command_timeout`` counts from
  when a command takes effect. Sample boundaries are those of :attr:`Simulator.schedule`
  (every step when none is set).

:class:`CommandInput` is a base class of :class:`~twor_sim.sim.simulation.Simulator`, not
used alone; the simulator's stepping asks it what to apply (:attr:`CommandInput.applied_effort`,
:attr:`CommandInput.command_status`) and lets it release delayed commands as they come due.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..validation import torque_pair
from .delay import due_step

__all__ = ["CommandRejected", "CommandStatus", "CommandInput"]


class CommandRejected(ValueError):
    """A torque command that was not applied; the message says why."""


class CommandStatus:
    """What drives the arm now (see :attr:`Simulator.command_status`)."""

    HELD = "held"  # wait_for_command and no valid command yet: brakes on
    NONE = "none"  # no command yet: zero torque
    ACTIVE = "active"  # a valid command in force
    TIMED_OUT = "timed_out"  # the last command is older than command_timeout: zero torque


class CommandInput:
    """The commands of a :class:`~twor_sim.sim.simulation.Simulator`. It reads the simulator's
    ``_config``, ``_steps``, ``_delay`` and ``_next_boundary``; it keeps ``_command``,
    ``_command_step``, ``_applied``, ``_last_applied`` and ``_status``."""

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
            return (min(max(tau1, -l1), l1), min(max(tau2, -l2), l2))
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
            self._applied = (min(max(tau1, -l1), l1), min(max(tau2, -l2), l2))

    def _timeout_steps(self) -> int:
        """How many steps a command stays in force: ceil(command_timeout · physics_rate)."""
        return max(1, math.ceil(self._config.command_timeout * self._config.physics_rate - 1e-9))

    def _release_due(self) -> None:
        """Put in force the delayed command due by now (if any); its timeout counts from
        when it is due."""
        due = self._delay.release(self._steps)
        if due is not None:
            self._command_step, self._command = due
            self._update_applied()
