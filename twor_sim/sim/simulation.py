"""A ROS-free simulator of one 2R arm: state, simulated time, commands, limits, stepping.

The ROS node (:mod:`twor_sim.ros.simulator_node`) is a thin shell over :class:`Simulator`;
everything that decides what the arm does lives here, so it can be tested without ROS.

Time is an integer count of fixed steps of ``dt = 1 / physics_rate``; simulated time is
derived from that count (exactly, in integer nanoseconds), never accumulated in floats.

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

Finite or nothing:

* :class:`SimConfig` refuses a step too long for the arm (``physics_rate`` too low for its
  masses, lengths, gravity and damping; see :func:`fastest_rate`): such a configuration
  cannot be integrated stably, whatever the commands.
* :meth:`Simulator.step` checks the state once per chunk of steps: a result that is not
  finite, or whose joint speed exceeds :data:`MAX_SPEED`, is never kept. The simulator keeps
  the last good state and time (the whole ``step(n)`` call is refused), records
  :attr:`Simulator.fault` (a sentence naming the command and parameters that led there),
  raises :class:`StateDiverged`, and refuses to step until :meth:`Simulator.reset`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from fractions import Fraction

from ..model.dynamics import ArmParams, energy
from ..model.integrators import INTEGRATORS, make_stepper
from ..validation import InvalidValue, real_number, real_pair, torque_pair

__all__ = ["CommandRejected", "StateDiverged", "SimConfig", "Simulator", "CommandStatus", "MAX_SPEED",
           "STIFFNESS_LIMIT", "MAX_CONDITION", "fastest_rate", "condition_bound"]

#: Joint speed (rad/s) above which a state is taken as diverged, not physics: 1e6 rad/s is
#: 160 000 revolutions per second, far beyond any arm, and far below where the
#: integrators overflow (a state past it would be garbage within a few steps anyway).
MAX_SPEED = 1e6
#: Largest accepted ``fastest_rate · dt``. The explicit schemes are stable up to about 2
#: (symplectic Euler's oscillation limit; RK4's are 2.8 on both axes), and
#: :func:`fastest_rate` may overestimate by 2-3x, so 1 refuses every unstable step and
#: accepts everything with ten steps or more per period of the fastest motion.
STIFFNESS_LIMIT = 1.0


#: Largest accepted bound on the condition number of M(θ) (:func:`condition_bound`): past
#: it, det M = M11 M22 − M12² loses more than 6 of its 16 digits to cancellation.
MAX_CONDITION = 1e10


class CommandRejected(ValueError):
    """A torque command that was not applied; the message says why."""


class StateDiverged(ValueError):
    """A step whose result was not finite or absurd (|θ̇| > :data:`MAX_SPEED`): the
    simulator kept its last good state and steps no more until :meth:`Simulator.reset`.
    The message says which command and parameters led there."""


def _mass_bounds(p: ArmParams) -> tuple[float, float]:
    """(the smallest det M, the largest tr M) over all poses (θ2 = 0 and θ2 = 0 resp.)."""
    det = p.m1 * p.m2 * p.l1 * p.l1 * p.l2 * p.l2  # det M = L1² L2² m2 (m1 + m2 sin² θ2)
    trace = p.m1 * p.l1 * p.l1 + p.m2 * ((p.l1 + p.l2) ** 2 + p.l2 * p.l2)
    return det, trace


def condition_bound(params: ArmParams) -> float:
    """An upper bound on the condition number of M(θ) over all poses: tr² / det (the
    ratio of its eigenvalues is below (λ1 + λ2)² / (λ1 λ2)).

    >>> condition_bound(ArmParams(1.0, 1.0, 1.0, 1.0))
    36.0
    """
    det, trace = _mass_bounds(params)
    return trace * trace / det


def fastest_rate(params: ArmParams, damping: Sequence[float] = (0.0, 0.0)) -> float:
    """An upper bound (1/s) on the fastest motion of the arm at rest, for any pose:
    ω + σ with ω the fastest small oscillation under gravity and σ the fastest decay by
    damping. A fixed-step scheme needs ``fastest_rate · dt`` well below 1 to be stable.

    With μ a lower bound of the smallest eigenvalue of M(θ) (det M / tr M, over θ2),
    K = ∂G/∂θ and B = diag(damping):

        μ = m1 m2 L1² L2² / (m1 L1² + m2 ((L1 + L2)² + L2²))
        ω² ≤ ‖M⁻¹ K‖ ≤ ‖K‖_F / μ,   ‖K‖_F ≤ |g| √((a + b)² + 3 b²),
        a = (m1 + m2) L1,  b = m2 L2
        σ ≤ ‖M⁻¹ B‖ ≤ max(b1, b2) / μ

    >>> round(fastest_rate(ArmParams(1.0, 1.0, 1.0, 1.0)), 2)  # the default arm (exact ω: 5.79)
    14.28
    """
    m1, m2, l1, l2, g = params.m1, params.m2, params.l1, params.l2, abs(params.g)
    det, trace = _mass_bounds(params)
    mu = det / trace
    a, b = (m1 + m2) * l1 * g, m2 * l2 * g
    omega = math.sqrt(math.sqrt((a + b) ** 2 + 3.0 * b * b) / mu)
    return omega + max(float(damping[0]), float(damping[1])) / mu


class CommandStatus:
    """What drives the arm now (see :attr:`Simulator.command_status`)."""

    HELD = "held"  # wait_for_command and no valid command yet: brakes on
    NONE = "none"  # no command yet: zero torque
    ACTIVE = "active"  # a valid command in force
    TIMED_OUT = "timed_out"  # the last command is older than command_timeout: zero torque


@dataclass(frozen=True)
class SimConfig:
    """Everything a :class:`Simulator` is configured with, validated on construction.

    Raises :class:`~twor_sim.validation.InvalidValue` (a ``ValueError``) naming the
    offending field, which is also the name of the ROS parameter it comes from (the ROS
    layer phrases it with :meth:`~twor_sim.validation.InvalidValue.as_parameter`).
    """

    params: ArmParams = ArmParams(1.0, 1.0, 1.0, 1.0)
    physics_rate: float = 1000.0
    integrator: str = "rk4"
    initial_positions: tuple[float, float] = (0.0, 0.0)
    initial_velocities: tuple[float, float] = (0.0, 0.0)
    damping: tuple[float, float] = (0.0, 0.0)
    effort_limits: tuple[float, float] = (100.0, 100.0)
    command_timeout: float = 0.5
    wait_for_command: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.params, ArmParams):
            raise InvalidValue("params", "must be an ArmParams")
        object.__setattr__(self, "physics_rate",
                           real_number("physics_rate", self.physics_rate, minimum=0.0, strict=True))
        if self.integrator not in INTEGRATORS:
            raise InvalidValue("integrator",
                               f"must be one of {', '.join(INTEGRATORS)} (got {self.integrator!r})")
        for name in ("initial_positions", "initial_velocities"):
            object.__setattr__(self, name, real_pair(name, getattr(self, name)))
        object.__setattr__(self, "damping", real_pair("damping", self.damping, nonnegative=True))
        object.__setattr__(self, "effort_limits",
                           real_pair("effort_limits", self.effort_limits, positive=True, allow_inf=True))
        object.__setattr__(self, "command_timeout",
                           real_number("command_timeout", self.command_timeout, minimum=0.0))
        if not isinstance(self.wait_for_command, bool):
            raise InvalidValue("wait_for_command", f"must be true or false (got {self.wait_for_command!r})")
        p = self.params
        cond = condition_bound(p)
        if not cond <= MAX_CONDITION:
            masses_apart = max(p.m1, p.m2) / min(p.m1, p.m2) >= max(p.l1, p.l2) / min(p.l1, p.l2)
            field = "masses" if masses_apart else "lengths"
            raise InvalidValue(field, (
                f"must be closer to each other: masses {_pair(p.m1, p.m2)} with lengths {_pair(p.l1, p.l2)} "
                f"make the mass matrix numerically singular (condition number up to {cond:.2g}, more than "
                f"{MAX_CONDITION:g})"))
        for v in self.initial_velocities:
            if abs(v) > MAX_SPEED:
                raise InvalidValue("initial_velocities", f"must be at most {MAX_SPEED:g} rad/s in magnitude "
                                                         f"(got {list(self.initial_velocities)})")
        rate = fastest_rate(self.params, self.damping)
        if not rate / self.physics_rate <= STIFFNESS_LIMIT:  # (an overflow to inf or nan fails too)
            raise InvalidValue("physics_rate", (
                f"must be at least {_num(rate / STIFFNESS_LIMIT)} for masses {_pair(p.m1, p.m2)}, lengths "
                f"{_pair(p.l1, p.l2)}, gravity {_num(p.g)} and damping {_pair(*self.damping)} (got "
                f"{_num(self.physics_rate)}): steps of 1/physics_rate would make the integration unstable; "
                "raise physics_rate, or use larger masses or lengths, less gravity or damping"))

    @property
    def dt(self) -> float:
        return 1.0 / self.physics_rate


def _num(x: float) -> str:
    return format(x, ".6g")


def _pair(a: float, b: float) -> str:
    return f"[{_num(a)}, {_num(b)}]"


class Simulator:
    """One simulated arm. Not thread-safe: drive it from one thread.

    >>> sim = Simulator(SimConfig(initial_positions=(-math.pi / 2, 0.0)))  # hanging down
    >>> sim.step(1000)
    >>> sim.time_ns, abs(sim.positions[0] + math.pi / 2) < 1e-12
    (1000000000, True)
    """

    def __init__(self, config: SimConfig = SimConfig()) -> None:
        self._config = config
        self._rate = Fraction(config.physics_rate)
        ns_per_step = Fraction(1_000_000_000) / self._rate  # exact
        self._ns_num, self._ns_den = ns_per_step.numerator, ns_per_step.denominator
        self._stepper = self._make_stepper(config)
        self._steps = 0
        self._last_applied = (0.0, 0.0)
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
        stepper = self._make_stepper(new)
        self._config, self._stepper = new, stepper
        self._update_applied()

    @staticmethod
    def _make_stepper(c: SimConfig):
        return make_stepper(c.integrator, c.params, c.dt, c.damping)

    # ------------------------------------------------------------------------- state
    @property
    def positions(self) -> tuple[float, float]:
        return self._state[0], self._state[1]

    @property
    def velocities(self) -> tuple[float, float]:
        return self._state[2], self._state[3]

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
        q, r = divmod(steps * self._ns_num, self._ns_den)  # round(steps · 1e9 / rate), in integers
        return q + (2 * r > self._ns_den or (2 * r == self._ns_den and q % 2 == 1))

    def energy(self) -> tuple[float, float]:
        """(T, V) of the current state."""
        return energy(self.positions, self.velocities, self._config.params)

    @property
    def command_status(self) -> str:
        return self._status

    @property
    def fault(self) -> str | None:
        """Why the simulator stopped stepping (its state diverged), or None. While set,
        :meth:`step` raises :class:`StateDiverged`; :meth:`reset` clears it."""
        return self._fault

    @property
    def last_command(self) -> tuple[float, float] | None:
        """The last valid command as received (before clamping), None after reset."""
        return self._command

    # ---------------------------------------------------------------------- commands
    def set_command(self, effort: Sequence[float]) -> tuple[float, float]:
        """Take a torque command [τ1, τ2] (N·m). Returns it as clamped for application.

        Raises :class:`CommandRejected` (and changes nothing) unless ``effort`` is exactly
        two finite numbers.
        """
        t1, t2 = torque_pair(effort, what="command", error=CommandRejected)
        self._command = (t1, t2)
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
            t1, t2 = self._command
            self._applied = (min(max(t1, -l1), l1), min(max(t2, -l2), l2))

    def _timeout_steps(self) -> int:
        """How many steps a command stays in force: ceil(command_timeout · physics_rate)."""
        return max(1, math.ceil(self._config.command_timeout * self._config.physics_rate - 1e-9))

    # ---------------------------------------------------------------------- stepping
    def step(self, n: int = 1) -> None:
        """Advance ``n`` fixed steps of dt (n ≥ 0).

        All or nothing: if the state is not finite, or moves faster than
        :data:`MAX_SPEED`, at the end of any chunk of the call (the steps up to a command
        timeout, or all ``n``), nothing of the call is kept (state, time, command status
        stay as they were before it), :attr:`fault` says why, :class:`StateDiverged` is
        raised, and nothing steps again until :meth:`reset` (it is raised at once while
        :attr:`fault` is set).
        """
        if n < 0:
            raise ValueError(f"n must be >= 0 (got {n})")
        if self._fault is not None:
            raise StateDiverged(f"not stepping until reset: {self._fault}")
        before = self._mark or (self._state, self._steps, self._last_applied, self._applied, self._status)
        bad = self._run(n)
        if bad is not None:
            command, applied = self._command, self._applied
            self._state, self._steps, self._last_applied, self._applied, self._status = before
            self._mark = None
            self._fault = self._divergence(n, bad, command, applied)
            raise StateDiverged(self._fault)

    def mark(self) -> None:
        """Until :meth:`unmark`, a step that diverges goes back to here, not to the start of
        its own call: a caller that steps one long sample in several calls (to look for a
        stop request between them) keeps time on the sample boundary after a fault."""
        self._mark = (self._state, self._steps, self._last_applied, self._applied, self._status)

    def unmark(self) -> None:
        self._mark = None

    def _run(self, n: int) -> tuple | None:
        """Step ``n`` times; the state a chunk diverged to (not kept), or None."""
        while n > 0:
            status = self._status
            if status == CommandStatus.ACTIVE and self._config.command_timeout > 0.0:
                # Steps that can run before the command times out.
                chunk = min(n, self._command_step + self._timeout_steps() - self._steps)
            else:
                chunk = n
            if status == CommandStatus.HELD:
                self._state = (self._state[0], self._state[1], 0.0, 0.0)
            else:
                s = self._state
                t1, t2 = self._applied
                step = self._stepper
                try:
                    for _ in range(chunk):
                        s = step(*s, t1, t2)
                except (ArithmeticError, ValueError):  # 1/0, math.cos(inf): diverged on the way
                    s = (math.nan,) * 4
                # Once per chunk (cheap): NaN fails every comparison, inf the speed test.
                if not (abs(s[2]) <= MAX_SPEED and abs(s[3]) <= MAX_SPEED and math.isfinite(s[0] + s[1])):
                    return s
                self._state = s
            self._last_applied = self._applied  # the torque of every step of this chunk
            self._steps += chunk
            n -= chunk
            self._update_applied()
        return None

    def _divergence(self, n: int, state: tuple, command, applied) -> str:
        """Why ``n`` steps from now diverged to ``state``: the command and parameters."""
        c, p = self._config, self._config.params
        q1, q2, v1, v2 = state
        said = "no command" if command is None else f"the command {_pair(*command)} N*m"
        return (
            f"the state diverged in the {n} step(s) after t = {self.time:.6f} s (reached positions "
            f"{_pair(q1, q2)} rad, velocities {_pair(v1, v2)} rad/s; more than {MAX_SPEED:g} rad/s or not "
            f"finite) under {said}, applied as {_pair(*applied)} N*m (effort_limits "
            f"{_pair(*c.effort_limits)}), with masses {_pair(p.m1, p.m2)}, lengths {_pair(p.l1, p.l2)}, "
            f"gravity {_num(p.g)}, damping {_pair(*c.damping)}, integrator {c.integrator} at physics_rate "
            f"{_num(c.physics_rate)}; kept the last finite state (t = {self.time:.6f} s)")

    def reset(self) -> None:
        """Back to the initial state, commands cleared (hold re-engages with
        ``wait_for_command``), :attr:`fault` cleared. Simulated time keeps running, so
        stamps stay monotonic."""
        c = self._config
        self._fault: str | None = None
        self._mark: tuple | None = None
        self._state = (*c.initial_positions, *c.initial_velocities)
        if c.wait_for_command:
            self._state = (*c.initial_positions, 0.0, 0.0)
        self._command: tuple[float, float] | None = None
        self._command_step = self._steps
        self._update_applied()
