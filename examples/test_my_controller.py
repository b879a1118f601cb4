"""Testing your own controller against the simulated arm: copy this file, swap in your node.

``MyController`` is a user's PD + gravity-compensation controller, written here from the
textbook (Modern Robotics ch. 8: point masses at the link ends), importing nothing from
twor_sim: on every ``joint_states`` sample it publishes one ``effort_commands`` answer

    τ = G(θ) + Kp (θ* − θ) − Kd θ̇.

The fixture ``twor_arm`` (twor_sim's pytest plugin) gives each test an isolated simulated
arm in lockstep: the simulator waits for the controller's answer to every sample, so a run
is deterministic, and faster than real time. Run with ``pytest examples/``.
"""

import math

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray


class MyController(Node):
    def __init__(self, target, kp=(150.0, 100.0), kd=(40.0, 10.0), masses=(1.0, 1.0), lengths=(1.0, 1.0),
                 g=9.81, **kwargs):
        super().__init__("my_controller", **kwargs)
        self.target, self.kp, self.kd = target, kp, kd
        self.m, self.l, self.g = masses, lengths, g
        self.pub = self.create_publisher(Float64MultiArray, "effort_commands", 10)
        self.create_subscription(JointState, "joint_states", self.on_state, 10)

    def gravity(self, q1, q2):
        (m1, m2), (l1, l2), g = self.m, self.l, self.g
        g2 = m2 * g * l2 * math.cos(q1 + q2)
        return (m1 + m2) * g * l1 * math.cos(q1) + g2, g2

    def on_state(self, msg):
        q, dq = msg.position, msg.velocity
        tau = [G + kp * (qt - qi) - kd * dqi
               for G, kp, kd, qt, qi, dqi in zip(self.gravity(*q), self.kp, self.kd, self.target, q, dq)]
        self.pub.publish(Float64MultiArray(data=tau))


def test_reaches_the_target_and_stays(twor_arm):
    arm = twor_arm(initial_positions=[0.3, -0.5], effort_limits=[1000.0, 1000.0])
    arm.add_node(MyController(target=[0.8, -0.9], context=arm.context))
    arm.run(5.0)  # 5 s of simulated time: 500 samples, each answered
    assert np.max(np.abs(arm.positions - [0.8, -0.9])) < 1e-6
    assert np.max(np.abs(arm.velocities)) < 1e-6
    traj = arm.trajectory  # every sample: t, positions, velocities, efforts
    assert len(traj) == 501 and traj.t[-1] == 5.0
    assert np.all(np.abs(traj.efforts) < 1000.0)  # never saturated


def test_holds_a_pose_without_drift(twor_arm):
    arm = twor_arm(initial_positions=[1.0, 0.5])
    arm.add_node(MyController(target=[1.0, 0.5], context=arm.context))
    arm.run(2.0)
    assert np.max(np.abs(arm.trajectory.positions - [1.0, 0.5])) < 1e-9
