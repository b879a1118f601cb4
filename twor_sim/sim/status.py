"""What the simulator says about itself on ``/diagnostics``, without ROS.

:func:`simulator_status` turns the Simulator and the node's :class:`Counters` into one :class:`Status` (a
level, a message, key/value pairs); :class:`StatusMonitor` says when to send one (once per wall second,
and at once on a change) and measures the achieved real-time factor between reports.

>>> from twor_sim.sim.simulation import Simulator
>>> s = simulator_status(Simulator(), Counters())
>>> s.level, s.message, s.values[0]
(0, 'running', ('simulated time (s)', '0.000000'))
"""

from __future__ import annotations

from dataclasses import dataclass

from ..stamps import NS_PER_SEC
from .command_input import CommandStatus
from .simulation import Simulator
from .time_modes import LockstepState as _S

__all__ = ["OK", "WARN", "ERROR", "WAIT_WARN_S", "FELL_BEHIND_NS", "Counters", "Status", "simulator_status",
           "RateMeter", "StatusMonitor", "command_status_log", "plan_warnings"]

#: diagnostic_msgs/DiagnosticStatus levels (the byte values, as ints).
OK, WARN, ERROR = 0, 1, 2
#: Wall seconds a lockstep sample may wait for its answer before the status says so.
WAIT_WARN_S = 0.5
#: How long "fell behind real time" is reported after simulated time was last dropped.
FELL_BEHIND_NS = 2 * NS_PER_SEC


@dataclass(frozen=True)
class Counters:
    """The node's side of the story (everything the Simulator does not know).

    ``mode`` is the time mode's state (:class:`~twor_sim.sim.time_modes.LockstepState`);
    ``waiting_s`` the wall seconds the current lockstep sample has waited for its answer (0
    when not waiting); ``fell_behind`` whether simulated time was dropped within the last
    :data:`FELL_BEHIND_NS`, ``dropped_s`` how much in all; ``achieved_rtf`` simulated seconds
    per wall second since the last report (None: not measured yet); ``real_time_factor`` the
    target (0: as fast as possible).
    """

    paused: bool = False
    lockstep: bool = False
    mode: str = _S.RUNNING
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
    if c.lockstep and c.mode in (_S.SYNC, _S.WAIT) and c.waiting_s >= WAIT_WARN_S:
        return WARN, "waiting for the controller"
    if c.lockstep and c.mode == _S.FREE:
        return WARN, "running without the controller (no answer within lockstep_timeout)"
    if c.fell_behind:
        return WARN, "fell behind real time"
    if sim.command_status == CommandStatus.TIMED_OUT:
        return WARN, f"no valid command for {sim.config.command_timeout:g} s (simulated): zero torque"
    if sim.command_status == CommandStatus.HELD:
        return OK, "held until the first command"
    return OK, "running"


def simulator_status(sim: Simulator, counters: Counters) -> Status:
    """The simulator's status now (call with its lock held, for a consistent reading): the
    level (diagnostic_msgs': OK 0, WARN 1, ERROR 2) and message of the first state that
    applies, and the key/values, as docs/interface.md ("Diagnostics") tabulates them.

    >>> from twor_sim.sim.config import SimConfig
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
    ) + _imperfection_values(sim)
    return Status(level, message, values)


def _imperfection_values(sim: Simulator) -> tuple[tuple[str, str], ...]:
    """The joints' friction and stop torques, which joint is at a stop, and the delayed
    commands waiting: only for the imperfections that are on (none at defaults).

    >>> from twor_sim.sim.simulation import SimConfig
    >>> sim = Simulator(SimConfig(position_limits=(-1.0, 1.0, -1.0, 1.0), initial_positions=(-1.0, 0.0)))
    >>> sim.step(100)  # from joint 1's lower stop, gravity presses it in
    >>> dict(_imperfection_values(sim))["at a stop"]
    'joint1 lower'
    """
    c = sim.config
    joints, out = c.joints, []
    friction, stops = sim.joint_torques() if (joints.has_friction or joints.has_limits) else (None, None)
    if joints.has_friction:
        out.append(("friction torque (N*m)", f"[{friction[0]:.6g}, {friction[1]:.6g}]"))
    if joints.has_limits:
        out.append(("limit torque (N*m)", f"[{stops[0]:.6g}, {stops[1]:.6g}]"))
        lims, (q1, q2) = joints.position_limits, sim.positions
        at = [f"joint{i + 1} {'lower' if q < lims[2 * i] else 'upper'}"
              for i, q in enumerate((q1, q2)) if not lims[2 * i] <= q <= lims[2 * i + 1]]
        out.append(("at a stop", ", ".join(at) or "none"))
    if c.command_delay:
        out.append(("delayed commands waiting", str(sim.pending_commands)))
    return tuple(out)


class RateMeter:
    """Simulated seconds per wall second between two readings.

    >>> m = RateMeter()
    >>> m.read(0, 0) is None, m.read(2 * NS_PER_SEC, NS_PER_SEC)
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


class StatusMonitor:
    """The simulator node's health, ROS-free: fed what happens (:meth:`dropped`), asked at
    every event that may change the status and once per wall second (:meth:`check`);
    returns the :class:`Status` to send, or None when there is nothing new to say.

    ``mode`` is the node's time mode (:class:`twor_sim.sim.time_modes.FreeRunning` or
    :class:`~twor_sim.sim.time_modes.Lockstep`): its ``state``, ``timeouts`` and, in lockstep,
    ``waiting_since_ns`` are read. "Fell behind" lasts :data:`FELL_BEHIND_NS` after the last
    drop of simulated time, so that the status does not flicker.

    >>> from twor_sim.sim.time_modes import Timing
    >>> from twor_sim.sim.simulation import Simulator
    >>> timing = Timing(1000.0)
    >>> h, sim, mode = StatusMonitor(), Simulator(), timing.mode(0)
    >>> h.check(0, sim, mode, timing, paused=False, periodic=True).message
    'running'
    >>> h.check(1, sim, mode, timing, paused=False) is None  # nothing new
    True
    >>> h.check(2, sim, mode, timing, paused=True).message  # a change: at once
    'paused'
    """

    def __init__(self) -> None:
        self._meter = RateMeter()
        self._rtf: float | None = None
        self._dropped_steps = 0
        self._dropped_ns: int | None = None
        self._sent: tuple[int, str] | None = None

    def dropped(self, now_ns: int, steps: int) -> None:
        """``steps`` of simulated time were dropped (fell behind real time) at ``now_ns``."""
        if steps > 0:
            self._dropped_steps += steps
            self._dropped_ns = now_ns

    def counters(self, now_ns: int, sim: Simulator, mode, timing, paused: bool) -> Counters:
        lockstep = bool(timing.lockstep)
        waiting = 0.0
        if lockstep and mode.state in (_S.SYNC, _S.WAIT):
            waiting = (now_ns - mode.waiting_since_ns) * 1e-9
        return Counters(
            paused=paused, lockstep=lockstep, mode=mode.state, waiting_s=waiting,
            lockstep_timeouts=mode.timeouts,
            fell_behind=self._dropped_ns is not None and now_ns - self._dropped_ns < FELL_BEHIND_NS,
            dropped_s=self._dropped_steps / sim.config.physics_rate, achieved_rtf=self._rtf,
            real_time_factor=timing.real_time_factor)

    def check(self, now_ns: int, sim: Simulator, mode, timing, paused: bool,
              periodic: bool = False) -> Status | None:
        """The status to send now: always when ``periodic`` (then the achieved real-time
        factor is measured since the previous periodic check), else only if its level or
        message changed since the last one sent."""
        if periodic:
            self._rtf = self._meter.read(now_ns, sim.time_ns)
        counters = self.counters(now_ns, sim, mode, timing, paused)
        headline = _headline(sim, counters)
        if not periodic and headline == self._sent:
            return None
        self._sent = headline
        return simulator_status(sim, counters)


def command_status_log(previous: str, status: str, command_timeout: float) -> tuple[str, str] | None:
    """The log line (severity, text) for a change of the command status, or None.

    >>> command_status_log("active", "timed_out", 0.5)
    ('warning', 'no valid effort command for 0.5 s (simulated): applying zero torque')
    >>> command_status_log("held", "active", 0.5)
    ('info', 'first effort command received: releasing the hold')
    """
    if status == CommandStatus.TIMED_OUT:
        return "warning", (f"no valid effort command for {command_timeout:g} s (simulated): "
                           "applying zero torque")
    if status == CommandStatus.ACTIVE and previous == CommandStatus.TIMED_OUT:
        return "info", "effort commands resumed"
    if status == CommandStatus.ACTIVE and previous == CommandStatus.HELD:
        return "info", "first effort command received: releasing the hold"
    return None


def plan_warnings(plan, physics_rate: float, lockstep_timeout: float) -> list[str]:
    """The warnings a :class:`twor_sim.sim.time_modes.Plan` calls for (the node throttles them).

    >>> from twor_sim.sim.time_modes import Plan
    >>> plan_warnings(Plan(dropped=500), 1000.0, 1.0)  # doctest: +ELLIPSIS
    ['simulation fell behind real time: skipped 0.500 s of simulated time (machine ...)']
    """
    said = []
    if plan.dropped:
        said.append(f"simulation fell behind real time: skipped {plan.dropped / physics_rate:.3f} s "
                    "of simulated time (machine overloaded or process stalled)")
    if plan.timed_out:
        said.append(f"lockstep: no answer from the controller for {lockstep_timeout:g} s (wall); going on "
                    "without waiting until commands come again")
    return said
