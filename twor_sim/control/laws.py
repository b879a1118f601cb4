"""The control laws of the ``gravity_compensation`` and ``computed_torque`` nodes, without ROS.

    τ = G(θ) + Kp (θ* − θ) − Kd θ̇ + τ_ff

G is the gravity torque of the model the controller *believes* (its own
:class:`~twor_sim.model.dynamics.ArmParams`, which may differ from the simulator's); Kp and Kd
are diagonal gains; the position term is left out when there is no target; τ_ff is the
feed-forward torque other nodes add on top.

The computed-torque law (Modern Robotics ch. 11, eq. 11.35) follows a trajectory with the
whole model:

    τ = M(θ) (θ̈_d + Kp e + Ki ∫e dt + Kd ė) + C(θ, θ̇)θ̇ + G(θ),   e = θ_d − θ,

clamped to ±effort_limits (:func:`computed_torque`, configured by
:class:`ComputedTorqueConfig`); :class:`ComputedTorqueController` adds what it remembers
between samples: the trajectory being followed (:mod:`twor_sim.control.trajectory`) and the
integral of the error.

Everything here is a pure function of its inputs, plus :class:`FeedforwardHold`, a small
value object for the latest feed-forward and its age, and the computed-torque controller's
memory. Input that cannot be used raises :class:`Rejected` with the reason, in words meant
for a log line. No rclpy import, by design: the nodes
(:mod:`twor_sim.ros.gravity_compensation_node`, :mod:`twor_sim.ros.computed_torque_node`) are thin
shells over this.

>>> law = ControlConfig(ArmParams(1.0, 1.0, 1.0, 1.0, g=10.0))
>>> q, dq = match_joints(law.joint_names, ["joint2", "joint1"], [0.0, 0.0], [])
>>> control_effort(law, q, dq)
(30.0, 10.0)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

from ..model.dynamics import ArmParams, make_gravity, make_manipulator
from ..validation import InvalidValue, is_sequence, joint_name_pair, real_number, real_pair, torque_pair
from .trajectory import Desired, Trajectory, TrajectoryFollower

__all__ = [
    "ControlConfig",
    "Rejected",
    "match_joints",
    "validate_feedforward",
    "control_effort",
    "FeedforwardHold",
    "ComputedTorqueConfig",
    "ComputedTorque",
    "computed_torque",
    "ErrorIntegral",
    "ComputedTorqueController",
]

Pair = tuple[float, float]


class Rejected(ValueError):
    """An input the controller does not use (no command is computed); the message says why."""


@dataclass(frozen=True)
class ControlConfig:
    """What the controller is configured with, validated on construction.

    ``params`` is the model used for G(θ); ``kp`` (N·m/rad) and ``kd`` (N·m·s/rad) are
    the diagonal gains, ≥ 0; ``target_positions`` (rad) is None for no position term;
    ``feedforward_timeout`` (s of JointState time, 0 disables) is how long a feed-forward
    stays in force. Raises :class:`~twor_sim.validation.InvalidValue` (a ``ValueError``)
    naming the field, which is the node's parameter of the same name.
    """

    params: ArmParams
    joint_names: tuple[str, str] = ("joint1", "joint2")
    kp: Pair = (0.0, 0.0)
    kd: Pair = (0.0, 0.0)
    target_positions: Pair | None = None
    feedforward_timeout: float = 0.5
    gravity_torque: Callable[[float, float], Pair] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.params, ArmParams):
            raise InvalidValue("params", "must be an ArmParams")
        object.__setattr__(self, "joint_names",
                           joint_name_pair("joint_names", self.joint_names))
        object.__setattr__(self, "kp", real_pair("kp", self.kp, nonnegative=True))
        object.__setattr__(self, "kd", real_pair("kd", self.kd, nonnegative=True))
        target = self.target_positions
        if target is not None:
            empty = is_sequence(target) and len(target) == 0  # an empty list: no target either
            target = None if empty else real_pair("target_positions", target)
            object.__setattr__(self, "target_positions", target)
        object.__setattr__(self, "feedforward_timeout",
                           real_number("feedforward_timeout", self.feedforward_timeout, minimum=0.0,
                                       hint="0 disables the timeout"))
        object.__setattr__(self, "gravity_torque", make_gravity(self.params))

    @property
    def feedforward_timeout_ns(self) -> int:
        """``feedforward_timeout`` in integer nanoseconds, the unit of JointState stamps."""
        return round(self.feedforward_timeout * 1e9)


def match_joints(joint_names: Sequence[str], names: Sequence[str], positions: Sequence[float],
                 velocities: Sequence[float]) -> tuple[Pair, Pair | None]:
    """θ and θ̇ of the configured joints, found by *name* in a JointState's arrays.

    Extra joints in the message are ignored. ``velocities`` may be empty (no velocity
    measured: returns None for θ̇), as sensor_msgs/JointState allows; otherwise every
    array must have one entry per name. Raises :class:`Rejected` for a configured joint
    missing or named twice, arrays of the wrong length, or a NaN/±inf value.

    >>> match_joints(("a", "b"), ["x", "b", "a"], [1.0, 2.0, 3.0], [4.0, 5.0, 6.0])
    ((3.0, 2.0), (6.0, 5.0))
    >>> match_joints(("a", "b"), ["a"], [0.0], [])
    Traceback (most recent call last):
    ...
    twor_sim.control.laws.Rejected: joint 'b' is missing (JointState names: ['a'])
    """
    n = len(names)
    if len(positions) != n:
        raise Rejected(f"JointState has {n} names but {len(positions)} positions")
    if len(velocities) not in (0, n):
        raise Rejected(f"JointState has {n} names but {len(velocities)} velocities")
    names = list(names)
    idx = []
    for j in joint_names:
        count = names.count(j)
        if count == 0:
            raise Rejected(f"joint '{j}' is missing (JointState names: {names})")
        if count > 1:
            raise Rejected(f"joint '{j}' appears {count} times (JointState names: {names})")
        idx.append(names.index(j))
    q = (float(positions[idx[0]]), float(positions[idx[1]]))
    for j, v in zip(joint_names, q):
        if not math.isfinite(v):
            raise Rejected(f"position of joint '{j}' is {v}")
    if not velocities:
        return q, None
    dq = (float(velocities[idx[0]]), float(velocities[idx[1]]))
    for j, v in zip(joint_names, dq):
        if not math.isfinite(v):
            raise Rejected(f"velocity of joint '{j}' is {v}")
    return q, dq


def validate_feedforward(data: Sequence[float]) -> Pair:
    """A feed-forward torque [τ1, τ2] (N·m) in joint_names order, as two floats.

    The same rule as the simulator's effort commands
    (:func:`twor_sim.validation.torque_pair`): exactly two finite numbers, else
    :class:`Rejected`.

    >>> validate_feedforward([1.0, -2.0])
    (1.0, -2.0)
    >>> validate_feedforward([1.0, float("nan")])
    Traceback (most recent call last):
    ...
    twor_sim.control.laws.Rejected: feed-forward torques must be finite (got [1.0, nan])
    """
    return torque_pair(data, what="feed-forward", error=Rejected)


def control_effort(config: ControlConfig, q: Pair, dq: Pair | None, feedforward: Pair = (0.0, 0.0)) -> Pair:
    """τ = G(θ) + Kp (θ* − θ) − Kd θ̇ + τ_ff, componentwise (diagonal gains).

    No position term when ``config.target_positions`` is None; ``dq`` may be None only
    when Kd = 0. With zero gains and no feed-forward the result is G(θ) exactly (the same
    floating-point value as :func:`twor_sim.model.dynamics.gravity`). Raises :class:`Rejected`
    if θ̇ is needed but missing, or the result is not finite.

    >>> cfg = ControlConfig(ArmParams(1.0, 1.0, 1.0, 1.0, g=0.0), kp=(2.0, 3.0), kd=(1.0, 1.0),
    ...                     target_positions=(1.0, 1.0))
    >>> control_effort(cfg, (0.5, 0.0), (0.25, -1.0), (0.0, 0.5))
    (0.75, 4.5)
    """
    try:
        t1, t2 = config.gravity_torque(q[0], q[1])
    except ValueError:  # math.cos(inf): finite positions whose sum θ1 + θ2 overflows
        raise Rejected(f"positions [{q[0]}, {q[1]}] are too large for cos(theta1 + theta2)") from None
    target = config.target_positions
    if target is not None:
        kp1, kp2 = config.kp
        t1 += kp1 * (target[0] - q[0])
        t2 += kp2 * (target[1] - q[1])
    kd1, kd2 = config.kd
    if kd1 != 0.0 or kd2 != 0.0:
        if dq is None:
            raise Rejected("JointState has no velocities, but kd is not zero")
        t1 -= kd1 * dq[0]
        t2 -= kd2 * dq[1]
    t1 += feedforward[0]
    t2 += feedforward[1]
    if not (math.isfinite(t1) and math.isfinite(t2)):
        raise Rejected(f"computed effort is not finite ([{t1}, {t2}])")
    return t1, t2


class FeedforwardHold:
    """The latest feed-forward torque and how old it is, in *measurement time*.

    Age is counted on the JointState stamps (the arm's own clock: simulated time from the
    simulator), not on the wall clock, so a timeout means the same in every time mode of
    the simulator and tests are deterministic. A feed-forward is stamped with the latest
    JointState time the controller had when it arrived (or, if none yet, with the next
    one), so its age has a resolution of one sample. It is *stale* once its age exceeds
    ``timeout_ns`` (0: never), or if the JointState time jumps backwards (a new time
    base: the old feed-forward is dropped); stale feed-forward counts as zero.

    >>> ff = FeedforwardHold()
    >>> ff.set((1.0, 2.0), now_ns=0)
    >>> ff.value_at(500_000_000, timeout_ns=500_000_000), ff.value_at(500_000_001, 500_000_000)
    ((1.0, 2.0), (0.0, 0.0))
    """

    ZERO: Pair = (0.0, 0.0)

    def __init__(self) -> None:
        self._value: Pair = self.ZERO
        self._stamp_ns: int | None = None
        self._active = False

    @property
    def active(self) -> bool:
        """True while a feed-forward has been set and has not gone stale."""
        return self._active

    def set(self, value: Pair, now_ns: int | None) -> None:
        """Take a new feed-forward at measurement time ``now_ns`` (None: not known yet)."""
        self._value, self._stamp_ns, self._active = value, now_ns, True

    def clear(self) -> None:
        self._value, self._stamp_ns, self._active = self.ZERO, None, False

    def value_at(self, now_ns: int, timeout_ns: int) -> Pair:
        """The feed-forward in force at measurement time ``now_ns``."""
        if not self._active:
            return self.ZERO
        if self._stamp_ns is None:
            self._stamp_ns = now_ns
        age = now_ns - self._stamp_ns
        if age < 0 or (timeout_ns > 0 and age > timeout_ns):
            self.clear()
            return self.ZERO
        return self._value


# ------------------------------------------------------------------- computed torque


@dataclass(frozen=True)
class ComputedTorqueConfig:
    """The computed-torque controller's configuration, validated on construction.

    ``params`` is the model it believes (M, C, G); ``kp`` (1/s²), ``kd`` (1/s) and ``ki``
    (1/s³) are diagonal gains on the error *acceleration* (they are multiplied by M), ≥ 0:
    with an exact model the error obeys ë + Kd ė + Kp e = 0, critically damped at
    kd = 2 sqrt(kp) with natural frequency ωn = sqrt(kp). ``effort_limits`` (N·m, > 0,
    ``inf`` for none) clamp the output. Raises
    :class:`~twor_sim.validation.InvalidValue` naming the field (the node's parameter).
    """

    params: ArmParams
    joint_names: tuple[str, str] = ("joint1", "joint2")
    kp: Pair = (100.0, 100.0)
    kd: Pair = (20.0, 20.0)
    ki: Pair = (0.0, 0.0)
    effort_limits: Pair = (100.0, 100.0)
    manipulator: Callable = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.params, ArmParams):
            raise InvalidValue("params", "must be an ArmParams")
        object.__setattr__(self, "joint_names", joint_name_pair("joint_names", self.joint_names))
        for name in ("kp", "kd", "ki"):
            object.__setattr__(self, name, real_pair(name, getattr(self, name), nonnegative=True))
        object.__setattr__(self, "effort_limits",
                           real_pair("effort_limits", self.effort_limits, positive=True, allow_inf=True))
        object.__setattr__(self, "manipulator", make_manipulator(self.params))


class ComputedTorque(NamedTuple):
    """One answer of the law: ``effort`` the command (clamped), ``feedforward`` the
    model's part M(θ) θ̈_d + h(θ, θ̇) (h = Cθ̇ + G), ``saturated`` whether it was clamped."""

    effort: Pair
    feedforward: Pair
    saturated: bool


def computed_torque(config: ComputedTorqueConfig, q: Pair, dq: Pair, desired: Desired,
                    integral: Pair = (0.0, 0.0)) -> ComputedTorque:
    """τ = M(θ) (θ̈_d + Kp (θ_d − θ) + Ki ∫e dt + Kd (θ̇_d − θ̇)) + C(θ, θ̇)θ̇ + G(θ),
    each component clamped to ±effort_limits; ``integral`` is ∫e dt (rad·s).

    M and h come from :func:`twor_sim.model.dynamics.make_manipulator` (the kernels of the
    dynamics). Raises :class:`Rejected` if the result is not finite.

    >>> cfg = ComputedTorqueConfig(ArmParams(1.0, 1.0, 1.0, 1.0, g=0.0), kp=(4.0, 0.0), kd=(0.0, 0.0))
    >>> computed_torque(cfg, (0.0, 0.0), (0.0, 0.0), Desired((0.5, 0.0), (0.0, 0.0), (0.0, 1.0)))
    ComputedTorque(effort=(12.0, 5.0), feedforward=(2.0, 1.0), saturated=False)
    """
    try:
        (m11, m12, m22), (h1, h2) = config.manipulator(q[0], q[1], dq[0], dq[1])
    except ValueError:  # math.cos(inf): finite positions whose sum θ1 + θ2 overflows
        raise Rejected(f"positions [{q[0]}, {q[1]}] are too large for cos(theta1 + theta2)") from None
    (qd1, qd2), (vd1, vd2), (ad1, ad2) = desired
    kp, kd, ki = config.kp, config.kd, config.ki
    a1 = ad1 + kp[0] * (qd1 - q[0]) + ki[0] * integral[0] + kd[0] * (vd1 - dq[0])
    a2 = ad2 + kp[1] * (qd2 - q[1]) + ki[1] * integral[1] + kd[1] * (vd2 - dq[1])
    t1, t2 = m11 * a1 + m12 * a2 + h1, m12 * a1 + m22 * a2 + h2
    if not (math.isfinite(t1) and math.isfinite(t2)):
        raise Rejected(f"computed effort is not finite ([{t1}, {t2}])")
    ff = (m11 * ad1 + m12 * ad2 + h1, m12 * ad1 + m22 * ad2 + h2)
    lim1, lim2 = config.effort_limits
    c1, c2 = min(max(t1, -lim1), lim1), min(max(t2, -lim2), lim2)
    return ComputedTorque((c1, c2), ff, c1 != t1 or c2 != t2)


class ErrorIntegral:
    """∫e dt over the sample times (integer ns): I_k = I_(k−1) + e_k (t_k − t_(k−1)),
    0 at the first sample. :meth:`propose` gives the candidate I_k, :meth:`accept` keeps
    it (the controller does not when the command saturated: no wind-up). Time going
    backwards starts again from 0.

    >>> integral = ErrorIntegral()
    >>> integral.accept(integral.propose((1.0, -2.0), 0), 0)
    >>> integral.propose((1.0, -2.0), 500_000_000)
    (0.5, -1.0)
    """

    def __init__(self) -> None:
        self.value: Pair = (0.0, 0.0)
        self._t_ns: int | None = None

    def propose(self, error: Pair, t_ns: int) -> Pair:
        if self._t_ns is None or t_ns < self._t_ns:
            return (0.0, 0.0)
        dt = (t_ns - self._t_ns) / 1e9
        return (self.value[0] + error[0] * dt, self.value[1] + error[1] * dt)

    def accept(self, value: Pair, t_ns: int) -> None:
        self.value, self._t_ns = value, t_ns

    def hold(self, t_ns: int) -> None:
        """Keep the integral as it was, at time ``t_ns``."""
        if self._t_ns is None or t_ns < self._t_ns:
            self.value = (0.0, 0.0)
        self._t_ns = t_ns


class ComputedTorqueController:
    """The computed-torque controller between samples: the law with its configuration,
    the trajectory follower and the error integral. :meth:`step` answers one sample.

    A sample time earlier than the previous one is a new time base (the simulator
    restarted): the controller starts again as at start-up (holds the pose it measures,
    forgets the trajectory and the integral).

    >>> ctl = ComputedTorqueController(ComputedTorqueConfig(ArmParams(1.0, 1.0, 1.0, 1.0, g=10.0)))
    >>> out, desired = ctl.step(0, (0.0, 0.0), (0.0, 0.0))
    >>> out.effort, desired.positions  # at start-up: hold the measured pose (τ = G)
    ((30.0, 10.0), (0.0, 0.0))
    """

    def __init__(self, config: ComputedTorqueConfig) -> None:
        self.config = config
        self.follower = TrajectoryFollower()
        self.integral = ErrorIntegral()
        self.latest_ns: int | None = None

    def reconfigure(self, config: ComputedTorqueConfig) -> None:
        """A new configuration; with other joint names the trajectory is dropped."""
        if config.joint_names != self.config.joint_names:
            self.follower.reset()
            self.integral = ErrorIntegral()
        self.config = config

    def submit(self, trajectory: Trajectory) -> None:
        """Follow ``trajectory`` from its start time (raises InvalidTrajectory if it ends
        before the latest sample)."""
        self.follower.submit(trajectory, self.latest_ns)

    def step(self, t_ns: int, q: Pair, dq: Pair | None) -> tuple[ComputedTorque, Desired]:
        """The command for the sample (θ, θ̇) at time ``t_ns``, and the desired state used.
        Raises :class:`Rejected` (no command for this sample) without velocities or for a
        non-finite result."""
        if dq is None:
            raise Rejected("JointState has no velocities (computed torque needs them)")
        restarted = self.latest_ns is not None and t_ns < self.latest_ns
        if restarted:
            self.follower.reset()
            self.integral = ErrorIntegral()
        desired = self.follower.desired(t_ns, q)
        ki = self.config.ki
        if ki[0] == 0.0 and ki[1] == 0.0:
            out = computed_torque(self.config, q, dq, desired)
            self.integral.hold(t_ns)
        else:
            error = (desired.positions[0] - q[0], desired.positions[1] - q[1])
            integral = self.integral.propose(error, t_ns)
            out = computed_torque(self.config, q, dq, desired, integral)
            if out.saturated:
                self.integral.hold(t_ns)
            else:
                self.integral.accept(integral, t_ns)
        self.latest_ns = t_ns
        return out, desired
