"""Node ``twor_sim_monitor``: the terminal view of ``make run``.

It prints t, θ1, θ2, θ̇1, θ̇2, the applied τ and the total energy ``rate`` times per second
(one line rewritten in place on a terminal, plain lines otherwise). With ``push`` it also
publishes that feed-forward torque on ``feedforward_efforts`` over
[PUSH_START_SIM_S, PUSH_START_SIM_S + PUSH_DURATION_SIM_S) of simulated time, then zero.
"""

from __future__ import annotations

import math
import shutil
from typing import TextIO

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ..control.joints import Rejected, match_joints
from ..model.dynamics import energy
from ..names import MONITOR
from ..stamps import stamp_to_ns
from .params.binding import ParameterBinding
from .params.robot import ROBOT_SPECS, arm_params_from, joint_names_from

__all__ = ["MonitorNode", "PUSH_START_SIM_S", "PUSH_DURATION_SIM_S"]

#: When ``push`` starts, and how long it lasts (simulated seconds).
PUSH_START_SIM_S, PUSH_DURATION_SIM_S = 1.0, 0.2


class MonitorNode(Node):
    """Shows the arm's state on ``out``; ``push`` = (τ1, τ2) or None."""

    def __init__(self, rate: float, out: TextIO, push=None, **kwargs):
        super().__init__(MONITOR, **kwargs)
        self._out = out
        self._push_torque = push
        self._binding = ParameterBinding(
            self, ROBOT_SPECS, lambda values: (arm_params_from(values), joint_names_from(values)))
        self._latest = None
        self._t0_ns = None
        self._tty = out.isatty()
        self.lines = 0
        self.create_subscription(JointState, "joint_states", self._on_js, 10)
        self._ff = self.create_publisher(Float64MultiArray, "feedforward_efforts", 10) if push else None
        self._pushed = False  # the push and its closing zero sent
        self.create_timer(1.0 / rate, self._show)

    def _push(self, t):
        if self._ff is None or self._pushed or t < PUSH_START_SIM_S:
            return
        if t < PUSH_START_SIM_S + PUSH_DURATION_SIM_S:
            tau1, tau2 = self._push_torque
            self._ff.publish(Float64MultiArray(data=[float(tau1), float(tau2)]))
        else:
            self._ff.publish(Float64MultiArray(data=[0.0, 0.0]))
            self._pushed = True

    def _on_js(self, msg):
        params, names = self._binding.config
        try:
            q, dq = match_joints(names, msg.name, msg.position, msg.velocity)
        except Rejected:
            return
        dq = dq or (0.0, 0.0)
        idx = [list(msg.name).index(n) for n in names]
        tau = [msg.effort[i] for i in idx] if len(msg.effort) == len(msg.name) else [math.nan, math.nan]
        stamp_ns = stamp_to_ns(msg.header.stamp)
        if self._t0_ns is None:
            self._t0_ns = stamp_ns
        t = (stamp_ns - self._t0_ns) * 1e-9  # simulated seconds since the first sample
        kinetic, potential = energy(q, dq, params)
        self._latest = (t, q, dq, tau, kinetic + potential)
        self._push(t)

    def _show(self):
        if self._latest is None:
            text = "waiting for joint_states ..."
        else:
            t, q, dq, tau, e = self._latest
            q, dq = [round(v, 6) + 0.0 for v in q], [round(v, 6) + 0.0 for v in dq]  # no "-0.000000"
            text = (f"t={t:8.2f} s  theta=[{q[0]:+.6f}, {q[1]:+.6f}] rad  "
                    f"dtheta=[{dq[0]:+.6f}, {dq[1]:+.6f}] rad/s  "
                    f"tau=[{tau[0]:+8.4f}, {tau[1]:+8.4f}] N*m  E={e:+.9f} J")
        if self._tty:  # one line, rewritten in place: keep it within the terminal's width
            width = shutil.get_terminal_size((200, 24)).columns
            self._out.write("\r" + text[:max(width - 1, 20)] + "\x1b[K")
        else:
            self._out.write(text + "\n")
        self._out.flush()
        self.lines += 1

    def finish(self):
        if self._tty and self.lines:
            self._out.write("\n")
            self._out.flush()
