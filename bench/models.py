"""The 2R arm as the competitors see it: a MuJoCo model and a Pinocchio model, built in code.

Both describe exactly the arm of docs/interface.md: two hinge joints about +z,
massless links of lengths L1, L2, a point mass at the end of each link, gravity along −y.

MuJoCo refuses a moving body with zero rotational inertia, so each point mass gets a
tiny isotropic inertia ``POINT_INERTIA`` (kg·m²) about its centre. Its effect on the
trajectory is linear in that value (1e-6 → 3e-6 rad over 1 s, 1e-12 → 3e-12 rad), so
at 1e-12 the two models are the same arm to far below any tolerance that matters; the
benchmark checks this every run (:func:`max_deviation`). Pinocchio takes a true point
mass (zero rotational inertia).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from twor_sim.model.dynamics import ArmParams

__all__ = ["POINT_INERTIA", "mujoco_xml", "mujoco_arm", "pinocchio_arm", "pinocchio_rk4", "max_deviation"]

POINT_INERTIA = 1e-12  # kg·m², the smallest inertia that keeps the comparison exact to ~1e-12 rad


def mujoco_xml(p: ArmParams, dt: float, inertia: float = POINT_INERTIA) -> str:
    """MJCF of the arm with MuJoCo's RK4 integrator at step ``dt``.

    No geoms (nothing to collide), contacts and constraints disabled: MuJoCo does only
    what this arm needs, which is the fairest (fastest) configuration for it.
    """
    i = f"{inertia!r} {inertia!r} {inertia!r}"
    return f"""
<mujoco model="twor_arm">
  <option timestep="{dt!r}" integrator="RK4" gravity="0 {-p.g!r} 0">
    <flag contact="disable" constraint="disable"/>
  </option>
  <worldbody>
    <body name="link1">
      <joint name="joint1" type="hinge" axis="0 0 1"/>
      <inertial pos="{p.l1!r} 0 0" mass="{p.m1!r}" diaginertia="{i}"/>
      <body name="link2" pos="{p.l1!r} 0 0">
        <joint name="joint2" type="hinge" axis="0 0 1"/>
        <inertial pos="{p.l2!r} 0 0" mass="{p.m2!r}" diaginertia="{i}"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def mujoco_arm(p: ArmParams, dt: float, state, tau):
    """(model, data) of the arm, data set to ``state`` = (θ1, θ2, θ̇1, θ̇2) and torque ``tau``
    (held in ``qfrc_applied``)."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(mujoco_xml(p, dt))
    data = mujoco.MjData(model)
    data.qpos[:] = state[:2]
    data.qvel[:] = state[2:]
    data.qfrc_applied[:] = tau
    mujoco.mj_forward(model, data)
    return model, data


def pinocchio_arm(p: ArmParams):
    """(model, data): two revolute-Z joints, a point mass (zero rotational inertia) at each
    link end, gravity (0, −g, 0)."""
    import pinocchio as pin

    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "joint1")
    model.appendBodyToJoint(j1, pin.Inertia(p.m1, np.array([p.l1, 0.0, 0.0]), np.zeros((3, 3))),
                            pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([p.l1, 0.0, 0.0])), "joint2")
    model.appendBodyToJoint(j2, pin.Inertia(p.m2, np.array([p.l2, 0.0, 0.0]), np.zeros((3, 3))),
                            pin.SE3.Identity())
    model.gravity.linear = np.array([0.0, -p.g, 0.0])
    return model, model.createData()


def pinocchio_rk4(p: ArmParams, dt: float) -> Callable:
    """``step(q, v, tau) -> (q, v)``: classic RK4 in (θ, θ̇) with θ̈ from Pinocchio's ``aba``,
    written the way a user would from Python (numpy vectors of shape (2,))."""
    import pinocchio as pin

    model, data = pinocchio_arm(p)
    aba = pin.aba
    h2, h6 = 0.5 * dt, dt / 6.0

    def step(q, v, tau):
        a1 = aba(model, data, q, v, tau).copy()  # aba returns data.ddq: copy before reuse
        v2 = v + h2 * a1
        a2 = aba(model, data, q + h2 * v, v2, tau).copy()
        v3 = v + h2 * a2
        a3 = aba(model, data, q + h2 * v2, v3, tau).copy()
        v4 = v + dt * a3
        a4 = aba(model, data, q + dt * v3, v4, tau)
        return q + h6 * (v + 2.0 * (v2 + v3) + v4), v + h6 * (a1 + 2.0 * (a2 + a3) + a4)

    return step


def max_deviation(p: ArmParams, dt: float, state, tau, steps: int) -> dict:
    """Largest |Δθ| (rad) and |Δθ̇| (rad/s) between twor_sim's RK4 and each competitor over
    ``steps`` steps from ``state`` under constant torque ``tau``."""
    from twor_sim.model.integrators import make_stepper

    step = make_stepper("rk4", p, dt)
    s = tuple(float(x) for x in state)
    t1, t2 = float(tau[0]), float(tau[1])
    out = {}
    traj = []
    for _ in range(steps):
        s = step(*s, t1, t2)
        traj.append(s)
    traj = np.array(traj)

    try:
        import mujoco
    except ImportError:
        out["mujoco"] = None
    else:
        m, d = mujoco_arm(p, dt, state, tau)
        mj = np.empty_like(traj)
        for k in range(steps):
            mujoco.mj_step(m, d)
            mj[k, :2], mj[k, 2:] = d.qpos, d.qvel
        out["mujoco"] = _dev(traj, mj)

    try:
        pin_step = pinocchio_rk4(p, dt)
    except ImportError:
        out["pinocchio"] = None
    else:
        q, v, tau_v = np.array(state[:2], float), np.array(state[2:], float), np.array(tau, float)
        pn = np.empty_like(traj)
        for k in range(steps):
            q, v = pin_step(q, v, tau_v)
            pn[k, :2], pn[k, 2:] = q, v
        out["pinocchio"] = _dev(traj, pn)
    return out


def _dev(a: np.ndarray, b: np.ndarray) -> dict:
    return {"position_rad": float(np.max(np.abs(a[:, :2] - b[:, :2]))),
            "velocity_rad_s": float(np.max(np.abs(a[:, 2:] - b[:, 2:])))}
