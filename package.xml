<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>twor_sim</name>
  <version>0.1.0</version>
  <description>Exact-dynamics simulator of the 2R planar arm of Modern Robotics ch. 8, with a gravity-compensation controller.</description>
  <maintainer email="twor_sim@example.com">twor_sim developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- optional at run time: the ROS simulation standard's services and action on the simulator
       (twor_sim/ros/parts/simulation_control.py); without it the simulator runs without them and says so -->
  <exec_depend>simulation_interfaces</exec_depend>
  <!-- pictures of a run (python -m twor_sim with plot); the viewer needs viser, no rosdep key: pip install viser -->
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <!-- launch/twor_sim_ros2_control.launch.py alone also starts, where installed (apt), and not
       needed otherwise: controller_manager, ros2_controllers, joint_state_topic_hardware_interface,
       robot_state_publisher, rviz2 -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-sympy</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>pinocchio</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
