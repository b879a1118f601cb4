"""The ``gravity_compensation`` node's control law, without ROS (τ in N·m):

    τ = G(θ) + Kp (θ* − θ) − Kd θ̇ + τ_ff

G from the model the controller *believes* (its own ArmParams, which may differ from the
simulator's); Kp, Kd diagonal; no position term without a target θ*; τ_ff the feed-forward
other nodes add, in force while :class:`LatestFeedforward` says it is fresh. Input it cannot
use raises :class:`~twor_sim.control.joints.Rejected` with the reason.

>>> from twor_sim.control.joints import match_joints
>>> law = GravityCompensationConfig(ArmParams(1.0, 1.0, 1.0, 1.0, g=10.0))
>>> q, dq = match_joints(law.joint_names, ["joint2", "joint1"], [0.0, 0.0], [])
>>> gravity_compensation_effort(law, q, dq)
(30.0, 10.0)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from ..defaults import DEFAULT_JOINT_NAMES
from ..model.dynamics import ArmParams, make_gravity
from ..validation import InvalidValue, is_sequence, joint_name_pair, real_number, real_pair, torque_pair
from .joints import Rejected

__all__ = ["GravityCompensationConfig", "gravity_compensation_effort", "validate_feedforward",
           "LatestFeedforward"]

Pair = tuple[float, float]


@dataclass(frozen=True)
class GravityCompensationConfig:
    """What the gravity-compensation controller is configured with, validated on construction.

    ``params`` is the model used for G(θ); ``kp`` (N·m/rad) and ``kd`` (N·m·s/rad) are
    the diagonal gains, ≥ 0; ``target_positions`` (rad) is None for no position term;
    ``feedforward_timeout`` (s of JointState time, 0 disables) is how long a feed-forward
    stays in force. Raises :class:`~twor_sim.validation.InvalidValue` (a ``ValueError``)
    naming the field, which is the node's parameter of the same name.
    """

    params: ArmParams
    joint_names: tuple[str, str] = DEFAULT_JOINT_NAMES
    kp: Pair = (0.0, 0.0)
    kd: Pair = (0.0, 0.0)
    target_positions: Pair | None = None
    feedforward_timeout: float = 0.5
    gravity_torque: Callable[[float, float], Pair] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.params, ArmParams):
            raise InvalidValue("params", "must be an ArmParams")
        object.__setattr__(self, "joint_names", joint_name_pair("joint_names", self.joint_names))
        for name in ("kp", "kd"):
            object.__setattr__(self, name, real_pair(name, getattr(self, name), nonnegative=True))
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
    twor_sim.control.joints.Rejected: feed-forward torques must be finite (got [1.0, nan])
    """
    return torque_pair(data, what="feed-forward", error=Rejected)


def gravity_compensation_effort(config: GravityCompensationConfig, q: Pair, dq: Pair | None,
                                feedforward: Pair = (0.0, 0.0)) -> Pair:
    """τ = G(θ) + Kp (θ* − θ) − Kd θ̇ + τ_ff, componentwise (diagonal gains).

    No position term when ``config.target_positions`` is None; ``dq`` may be None only
    when Kd = 0. With zero gains and no feed-forward the result is G(θ) exactly (the same
    floating-point value as :func:`twor_sim.model.dynamics.gravity`). Raises :class:`Rejected`
    if θ̇ is needed but missing, or the result is not finite.

    >>> cfg = GravityCompensationConfig(ArmParams(1.0, 1.0, 1.0, 1.0, g=0.0), kp=(2.0, 3.0), kd=(1.0, 1.0),
    ...                                 target_positions=(1.0, 1.0))
    >>> gravity_compensation_effort(cfg, (0.5, 0.0), (0.25, -1.0), (0.0, 0.5))
    (0.75, 4.5)
    """
    try:
        tau1, tau2 = config.gravity_torque(q[0], q[1])
    except ValueError:  # math.cos(inf): finite positions whose sum θ1 + θ2 overflows
        raise Rejected(f"positions [{q[0]}, {q[1]}] are too large for cos(theta1 + theta2)") from None
    target = config.target_positions
    if target is not None:
        kp1, kp2 = config.kp
        tau1 += kp1 * (target[0] - q[0])
        tau2 += kp2 * (target[1] - q[1])
    kd1, kd2 = config.kd
    if kd1 != 0.0 or kd2 != 0.0:
        if dq is None:
            raise Rejected("JointState has no velocities, but kd is not zero")
        tau1 -= kd1 * dq[0]
        tau2 -= kd2 * dq[1]
    tau1 += feedforward[0]
    tau2 += feedforward[1]
    if not (math.isfinite(tau1) and math.isfinite(tau2)):
        raise Rejected(f"computed effort is not finite ([{tau1}, {tau2}])")
    return tau1, tau2


class LatestFeedforward:
    """The latest feed-forward torque and how old it is, in *measurement time*.

    Age is counted on the JointState stamps (the arm's own clock: simulated time from the
    simulator), not on the wall clock, so a timeout means the same in every time mode of
    the simulator and tests are deterministic. A feed-forward is stamped with the latest
    JointState time the controller had when it arrived (or, if none yet, with the next
    one), so its age has a resolution of one sample. It is *stale* once its age exceeds
    ``timeout_ns`` (0: never), or if the JointState time jumps backwards (a new time
    base: the old feed-forward is dropped); stale feed-forward counts as zero.

    >>> ff = LatestFeedforward()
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
