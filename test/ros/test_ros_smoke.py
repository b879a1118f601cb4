"""rclpy imports and a node can be created and destroyed in this environment."""

import os


def test_network_rule_is_set():
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert 0 <= int(os.environ["ROS_DOMAIN_ID"]) <= 232  # the largest Fast DDS allows


def test_create_and_destroy_node(ros_context):
    from rclpy.node import Node

    node = Node("twor_sim_smoke", context=ros_context)
    assert node.get_name() == "twor_sim_smoke"
    node.destroy_node()
