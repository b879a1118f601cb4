"""Start the simulator and the gravity-compensation controller with config/twor_sim.yaml.

    ros2 launch twor_sim twor_sim.launch.py

Both nodes read the same file: the robot model under ``/**`` (so they share one model),
each node's own settings under its name. Change settings in a copy of the file, or at run
time with ``ros2 param set /gravity_compensation kp "[20.0, 10.0]"``.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("twor_sim"), "config", "twor_sim.yaml")
    return LaunchDescription([
        Node(package="twor_sim", executable="simulator_node", name="simulator",
             parameters=[config], output="screen"),
        Node(package="twor_sim", executable="gravity_compensation_node", name="gravity_compensation",
             parameters=[config], output="screen"),
    ])
