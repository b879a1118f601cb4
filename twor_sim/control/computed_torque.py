"""The ``computed_torque`` node's control law and its memory between samples, without ROS.

The computed-torque law (Modern Robotics ch. 11, eq. 11.35) follows a trajectory with the
whole model (τ in N·m, clamped to ±effort_limits):

    τ = M(θ) (θ̈_d + Kp e + Ki ∫e dt + Kd ė) + C(θ, θ̇)θ̇ + G(θ),   e = θ_d − θ

:func:`computed_torque` is the law; :class:`ComputedTorqueController` adds the trajectory
followed and the error's integral. Input it cannot use raises
:class:`~twor_sim.control.joints.Rejected` with the reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

from ..defaults import DEFAULT_EFFORT_LIMITS, DEFAULT_JOINT_NAMES
from ..model.dynamics import ArmParams, make_manipulator
from ..validation import InvalidValue, joint_name_pair, real_pair
from .joints import Rejected
from .trajectory import Trajectory
from .trajectory_follower import Desired, TrajectoryFollower

__all__ = ["ComputedTorqueConfig", "ComputedTorque", "computed_torque", "ErrorIntegral",
           "ComputedTorqueController"]

Pair = tuple[float, float]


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
    joint_names: tuple[str, str] = DEFAULT_JOINT_NAMES
    kp: Pair = (100.0, 100.0)
    kd: Pair = (20.0, 20.0)
    ki: Pair = (0.0, 0.0)
    effort_limits: Pair = DEFAULT_EFFORT_LIMITS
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
    tau1, tau2 = m11 * a1 + m12 * a2 + h1, m12 * a1 + m22 * a2 + h2
    if not (math.isfinite(tau1) and math.isfinite(tau2)):
        raise Rejected(f"computed effort is not finite ([{tau1}, {tau2}])")
    ff = (m11 * ad1 + m12 * ad2 + h1, m12 * ad1 + m22 * ad2 + h2)
    lim1, lim2 = config.effort_limits
    c1, c2 = min(max(tau1, -lim1), lim1), min(max(tau2, -lim2), lim2)
    return ComputedTorque((c1, c2), ff, c1 != tau1 or c2 != tau2)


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

    def freeze(self, t_ns: int) -> None:
        """Keep the integral as it was, at time ``t_ns`` (no term this sample, no wind-up)."""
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
        if self.latest_ns is not None and t_ns < self.latest_ns:  # a new time base
            self.follower.reset()
            self.integral = ErrorIntegral()
        desired = self.follower.desired(t_ns, q)
        ki = self.config.ki
        if ki[0] == 0.0 and ki[1] == 0.0:
            out = computed_torque(self.config, q, dq, desired)
            self.integral.freeze(t_ns)
        else:
            error = (desired.positions[0] - q[0], desired.positions[1] - q[1])
            integral = self.integral.propose(error, t_ns)
            out = computed_torque(self.config, q, dq, desired, integral)
            if out.saturated:
                self.integral.freeze(t_ns)
            else:
                self.integral.accept(integral, t_ns)
        self.latest_ns = t_ns
        return out, desired
