"""How short a step and how well-conditioned an arm the fixed-step integrators need.

Model math, bounds over every pose of the arm (no state, no time): :func:`condition_bound`
bounds the condition number of M(θ), :func:`fastest_rate` the fastest motion a step must
resolve. :func:`check_conditioning` and :func:`check_step` turn them into refusals naming
the parameter to change; :class:`~twor_sim.sim.config.SimConfig` calls both, so a
configuration that cannot be integrated stably is refused before it runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..validation import InvalidValue, shown_number, shown_pair
from .dynamics import ArmParams
from .joint_loads import JointLoads

__all__ = ["STIFFNESS_LIMIT", "MAX_CONDITION", "condition_bound", "fastest_rate", "check_conditioning",
           "check_step"]

#: Largest accepted ``fastest_rate · dt``. The explicit schemes are stable up to about 2
#: (symplectic Euler's oscillation limit; RK4's are 2.8 on both axes), and
#: :func:`fastest_rate` may overestimate by 2-3x, so 1 refuses every unstable step and
#: accepts everything with ten steps or more per period of the fastest motion.
STIFFNESS_LIMIT = 1.0

#: Largest accepted bound on the condition number of M(θ) (:func:`condition_bound`): past
#: it, det M = M11 M22 − M12² loses more than 6 of its 16 digits to cancellation.
MAX_CONDITION = 1e10


def _mass_bounds(params: ArmParams) -> tuple[float, float]:
    """(the smallest det M, the largest tr M) over all poses (both at θ2 = 0)."""
    m1, m2, l1, l2 = params.m1, params.m2, params.l1, params.l2
    det = m1 * m2 * l1 * l1 * l2 * l2  # det M = L1² L2² m2 (m1 + m2 sin² θ2)
    trace = m1 * l1 * l1 + m2 * ((l1 + l2) ** 2 + l2 * l2)
    return det, trace


def condition_bound(params: ArmParams) -> float:
    """An upper bound on the condition number of M(θ) over all poses: tr² / det (the
    ratio of its eigenvalues is below (λ1 + λ2)² / (λ1 λ2)).

    >>> condition_bound(ArmParams(1.0, 1.0, 1.0, 1.0))
    36.0
    """
    det, trace = _mass_bounds(params)
    return trace * trace / det


def fastest_rate(params: ArmParams, damping: Sequence[float] = (0.0, 0.0),
                 joints: JointLoads | None = None) -> float:
    """An upper bound (1/s) on the fastest motion of the arm at rest, for any pose:
    ω + σ with ω the fastest small oscillation under gravity and σ the fastest decay by
    damping. A fixed-step scheme needs ``fastest_rate · dt`` well below 1 to be stable.
    With ``joints`` (which then carry the damping), the stops' spring k adds to the
    stiffness and their damping d, with the friction's slope Fc / v_s at rest, to the decay.

    With μ a lower bound of the smallest eigenvalue of M(θ) (det M / tr M, over θ2),
    K = ∂G/∂θ and B = diag(damping):

        μ = m1 m2 L1² L2² / (m1 L1² + m2 ((L1 + L2)² + L2²))
        ω² ≤ ‖M⁻¹ K‖ ≤ ‖K‖_F / μ,   ‖K‖_F ≤ |g| √((a + b)² + 3 b²),
        a = (m1 + m2) L1,  b = m2 L2
        σ ≤ ‖M⁻¹ B‖ ≤ max(b1, b2) / μ

    and with joints, k and d counted only when some stop is finite:

        ω² ≤ (‖K‖_F + k) / μ,   σ ≤ maxᵢ(bᵢ + Fcᵢ / v_s + d) / μ

    >>> round(fastest_rate(ArmParams(1.0, 1.0, 1.0, 1.0)), 2)  # the default arm (exact ω: 5.79)
    14.28
    """
    m1, m2, l1, l2, g = params.m1, params.m2, params.l1, params.l2, abs(params.g)
    det, trace = _mass_bounds(params)
    mu = det / trace
    a, b = (m1 + m2) * l1 * g, m2 * l2 * g
    stiffness = math.sqrt((a + b) ** 2 + 3.0 * b * b)
    decay = [float(damping[0]), float(damping[1])]
    if joints is not None:
        stop = joints.has_limits
        stiffness += joints.limit_stiffness if stop else 0.0
        decay = [joints.damping[i] + joints.coulomb_friction[i] / joints.friction_velocity
                 + (joints.limit_damping if stop else 0.0) for i in range(2)]
    return math.sqrt(stiffness / mu) + max(decay) / mu


def check_conditioning(params: ArmParams) -> None:
    """Raise :class:`~twor_sim.validation.InvalidValue` naming ``masses`` or ``lengths``
    (whichever lie further apart) when M(θ) can be numerically singular
    (:func:`condition_bound` above :data:`MAX_CONDITION`).

    >>> check_conditioning(ArmParams(1e-6, 1e6, 1.0, 1.0))
    Traceback (most recent call last):
    ...
    twor_sim.validation.InvalidValue: masses must be closer to each other: masses [1e-06, 1e+06] with \
lengths [1, 1] make the mass matrix numerically singular (condition number up to 2.5e+13, more than 1e+10)
    """
    cond = condition_bound(params)
    if cond <= MAX_CONDITION:
        return
    m1, m2, l1, l2 = params.m1, params.m2, params.l1, params.l2
    field = "masses" if max(m1, m2) / min(m1, m2) >= max(l1, l2) / min(l1, l2) else "lengths"
    raise InvalidValue(field, (
        f"must be closer to each other: masses {shown_pair(m1, m2)} with lengths {shown_pair(l1, l2)} "
        f"make the mass matrix numerically singular (condition number up to {cond:.2g}, more than "
        f"{MAX_CONDITION:g})"))


def check_step(params: ArmParams, damping: Sequence[float], physics_rate: float,
               joints: JointLoads | None = None) -> None:
    """Raise :class:`~twor_sim.validation.InvalidValue` naming ``physics_rate`` when steps
    of 1 / ``physics_rate`` are too long for the arm (``fastest_rate · dt`` above
    :data:`STIFFNESS_LIMIT`; an overflow to inf or nan fails too).

    >>> check_step(ArmParams(1.0, 1.0, 1.0, 1.0), (0.0, 0.0), 10.0)
    Traceback (most recent call last):
    ...
    twor_sim.validation.InvalidValue: physics_rate must be at least 14.2793 for masses [1, 1], lengths \
[1, 1], gravity 9.81 and damping [0, 0] (got 10): steps of 1/physics_rate would make the integration \
unstable; raise physics_rate, or use larger masses or lengths, less gravity or damping
    """
    rate = fastest_rate(params, damping, joints)
    if rate / physics_rate <= STIFFNESS_LIMIT:
        return
    pair, num = shown_pair, shown_number
    arm = (f"must be at least {num(rate / STIFFNESS_LIMIT)} for masses {pair(params.m1, params.m2)}, "
           f"lengths {pair(params.l1, params.l2)}, gravity {num(params.g)}")
    unstable = f" (got {num(physics_rate)}): steps of 1/physics_rate would make the integration unstable"
    j = joints
    if j is None or not (j.has_friction or j.has_limits):
        raise InvalidValue("physics_rate", f"{arm} and damping {pair(*damping)}{unstable}; raise "
                           "physics_rate, or use larger masses or lengths, less gravity or damping")
    stops = (f", position_limits with limit_stiffness {num(j.limit_stiffness)} and limit_damping "
             f"{num(j.limit_damping)}" if j.has_limits else "")
    raise InvalidValue("physics_rate", (
        f"{arm}, damping {pair(*j.damping)}, coulomb_friction {pair(*j.coulomb_friction)} with "
        f"friction_velocity {num(j.friction_velocity)}{stops}{unstable}; raise physics_rate or "
        "friction_velocity, or use less friction, softer or less damped stops"))
