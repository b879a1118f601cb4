"""What the simulator says about itself on ``/diagnostics``, without ROS.

:func:`simulator_status` turns the :class:`~twor_sim.simulation.Simulator` and the
node's counters (:class:`Counters`) into one :class:`Status`: a level (the values of
``diagnostic_msgs/DiagnosticStatus``: OK 0, WARN 1, ERROR 2), a message, and key/value
pairs (interface.md, "Diagnostics"). The node copies it into a DiagnosticArray; when to
send one is :class:`Reporter`'s call (once per wall second, and at once on a change);
:class:`RateMeter` measures the achieved real-time factor between two reports.

The message is the most important of (first wins):

=====================================  =====  ==============================================
state                                  level  message
=====================================  =====  ==============================================
the state diverged (Simulator.fault)   ERROR  ``non-finite state: paused until ~/reset``
paused (~/set_paused)                  OK     ``paused``
lockstep, no answer for WAIT_WARN_S    WARN   ``waiting for the controller``
lockstep, gone on without answers      WARN   ``running without the controller ...``
simulated time dropped this period     WARN   ``fell behind real time``
the command timed out                  WARN   ``no valid command for ...: zero torque``
held (wait_for_command)                OK     ``held until the first command``
otherwise                              OK     ``running``
=====================================  =====  ==============================================

>>> from twor_sim.simulation import Simulator
>>> s = simulator_status(Simulator(), Counters())
>>> s.level, s.message, s.values[0]
(0, 'running', ('simulated time (s)', '0.000000'))
"""

from __future__ import annotations

from dataclasses import dataclass

from .simulation import CommandStatus, Simulator

__all__ = ["OK", "WARN", "ERROR", "WAIT_WARN_S", "Counters", "Status", "simulator_status", "RateMeter",
           "Reporter"]

#: diagnostic_msgs/DiagnosticStatus levels (the byte values, as ints).
OK, WARN, ERROR = 0, 1, 2
#: Wall seconds a lockstep sample may wait for its answer before the status says so (a
#: healthy loop answers within milliseconds; the first answer takes up to ~0.2 s).
WAIT_WARN_S = 0.5
SECOND_NS = 1_000_000_000


@dataclass(frozen=True)
class Counters:
    """The node's side of the story (everything the Simulator does not know).

    ``mode`` is the time mode's state: ``running`` (free running), or lockstep's ``sync``,
    ``grace``, ``wait``, ``go``, ``free`` (see :class:`twor_sim.pacing.Lockstep`);
    ``waiting_s`` the wall seconds the current lockstep sample has waited for its answer
    (0 when not waiting); ``fell_behind`` whether simulated time was dropped since the
    last report, ``dropped_s`` how much in all; ``achieved_rtf`` simulated seconds per
    wall second since the last report (None: not measured yet); ``real_time_factor`` the
    target (0: as fast as possible).
    """

    paused: bool = False
    lockstep: bool = False
    mode: str = "running"
    waiting_s: float = 0.0
    lockstep_timeouts: int = 0
    fell_behind: bool = False
    dropped_s: float = 0.0
    achieved_rtf: float | None = None
    real_time_factor: float = 1.0


@dataclass(frozen=True)
class Status:
    level: int
    message: str
    values: tuple[tuple[str, str], ...]

    @property
    def headline(self) -> tuple[int, str]:
        """What a change is judged by (the values change at every step)."""
        return self.level, self.message


def _headline(sim: Simulator, c: Counters) -> tuple[int, str]:
    if sim.fault is not None:
        return ERROR, "non-finite state: paused until ~/reset"
    if c.paused:
        return OK, "paused"
    if c.lockstep and c.mode in ("sync", "wait") and c.waiting_s >= WAIT_WARN_S:
        return WARN, "waiting for the controller"
    if c.lockstep and c.mode == "free":
        return WARN, "running without the controller (no answer within lockstep_timeout)"
    if c.fell_behind:
        return WARN, "fell behind real time"
    if sim.command_status == CommandStatus.TIMED_OUT:
        return WARN, f"no valid command for {sim.config.command_timeout:g} s (simulated): zero torque"
    if sim.command_status == CommandStatus.HELD:
        return OK, "held until the first command"
    return OK, "running"


def simulator_status(sim: Simulator, counters: Counters) -> Status:
    """The simulator's status now (call with its lock held, for a consistent reading).

    >>> from twor_sim.simulation import SimConfig
    >>> s = simulator_status(Simulator(SimConfig(wait_for_command=True)), Counters(paused=False))
    >>> s.message, dict(s.values)["command status"]
    ('held until the first command', 'held')
    """
    c = counters
    level, message = _headline(sim, c)
    kinetic, potential = sim.energy()
    rtf = "n/a" if c.achieved_rtf is None else f"{c.achieved_rtf:.4g}"
    target = "as fast as possible" if c.real_time_factor == 0.0 else f"{c.real_time_factor:g}"
    values = (
        ("simulated time (s)", f"{sim.time:.6f}"),
        ("achieved real-time factor", rtf),
        ("target real-time factor", target),
        ("command status", sim.command_status),
        ("applied effort (N*m)", f"[{sim.applied_effort[0]:.6g}, {sim.applied_effort[1]:.6g}]"),
        ("lockstep", c.mode if c.lockstep else "off"),
        ("lockstep timeouts", str(c.lockstep_timeouts)),
        ("dropped simulated time (s)", f"{c.dropped_s:.6g}"),
        ("total energy (J)", f"{kinetic + potential:.9g}"),
        ("fault", sim.fault or ""),
    )
    return Status(level, message, values)


class RateMeter:
    """Simulated seconds per wall second between two readings.

    >>> m = RateMeter()
    >>> m.read(0, 0) is None, m.read(2 * SECOND_NS, SECOND_NS)
    (True, 0.5)
    """

    def __init__(self) -> None:
        self._last: tuple[int, int] | None = None

    def read(self, wall_ns: int, sim_ns: int) -> float | None:
        """The rate since the previous reading (None at the first, or for no wall time)."""
        last, self._last = self._last, (wall_ns, sim_ns)
        if last is None or wall_ns <= last[0]:
            return None
        return (sim_ns - last[1]) / (wall_ns - last[0])


class Reporter:
    """When to send the status: once per ``period_ns`` of wall time, and at once when its
    level or message changes.

    >>> r = Reporter()
    >>> r.due(0, (0, "running")), r.due(1, (0, "running")), r.due(2, (0, "paused"))
    (True, False, True)
    >>> r.due(2 + SECOND_NS, (0, "paused"))
    True
    """

    def __init__(self, period_ns: int = SECOND_NS) -> None:
        self._period = period_ns
        self._sent_ns: int | None = None
        self._sent: tuple[int, str] | None = None

    def due(self, now_ns: int, headline: tuple[int, str]) -> bool:
        """True if a status with this headline is to be sent now (and counts it as sent)."""
        if self._sent_ns is not None and headline == self._sent and now_ns - self._sent_ns < self._period:
            return False
        self._sent_ns, self._sent = now_ns, headline
        return True

    def next_ns(self) -> int | None:
        """Wall time of the next periodic report (None before the first)."""
        return None if self._sent_ns is None else self._sent_ns + self._period
