"""The naive baseline simulator node: what one writes first, and what the real node must beat.

One RK4 step (twor_sim's own :class:`~twor_sim.sim.simulation.Simulator`, so the physics costs
the same) per tick of a 1 kHz wall timer, a fresh JointState stamped with ``clock.now()``
every 10th tick (100 Hz), spun by a SingleThreadedExecutor. Same topics as
``simulator_node``. Run: ``python -m bench.naive_node`` (no parameters).
"""

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from twor_sim.sim.simulation import CommandRejected, SimConfig, Simulator


class NaiveSimulator(Node):
    def __init__(self) -> None:
        super().__init__("naive_simulator")
        self.sim = Simulator(SimConfig())
        self.ticks = 0
        self.pub = self.create_publisher(JointState, "joint_states", 10)
        self.create_subscription(Float64MultiArray, "effort_commands", self.on_command, 10)
        self.create_timer(0.001, self.tick)

    def on_command(self, msg: Float64MultiArray) -> None:
        try:
            self.sim.set_command(msg.data)
        except CommandRejected:
            pass

    def tick(self) -> None:
        self.sim.step(1)
        self.ticks += 1
        if self.ticks % 10 == 0:
            msg = JointState()
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.name = ["joint1", "joint2"]
            msg.position = list(self.sim.positions)
            msg.velocity = list(self.sim.velocities)
            msg.effort = list(self.sim.applied_effort)
            self.pub.publish(msg)


def main() -> None:
    rclpy.init()
    node = NaiveSimulator()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
