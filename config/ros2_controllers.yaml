# An example ros2_control configuration for twor_sim's arm (README, "With ros2_control and RViz"):
# the controller manager drives the simulator through ros2_control's topic hardware interface,
# the <ros2_control> block of `python3 -m twor_sim.urdf --ros2-control` (launch file:
# twor_sim_ros2_control.launch.py). The joint names are the simulator's joint_names
# (config/twor_sim.yaml). Needs the apt packages ros-<distro>-ros2-control,
# -ros2-controllers and -joint-state-topic-hardware-interface (none are on PyPI).
controller_manager:
  ros__parameters:
    update_rate: 100  # Hz: read joint states, update the controllers, send the efforts
    joint_state_broadcaster:  # joint_states (/joint_states) for robot_state_publisher and RViz
      type: joint_state_broadcaster/JointStateBroadcaster
    effort_controller:  # torques straight through: publish on /effort_controller/commands
      type: effort_controllers/JointGroupEffortController
    joint_trajectory_controller:  # trajectories (follow_joint_trajectory, joint_trajectory)
      type: joint_trajectory_controller/JointTrajectoryController

effort_controller:
  ros__parameters:
    joints: [joint1, joint2]

joint_trajectory_controller:
  ros__parameters:
    joints: [joint1, joint2]
    command_interfaces: [effort]
    state_interfaces: [position, velocity]
    # effort = p e + i (integral of e) + d (v_desired - v), e = position error, at update_rate.
    # No gravity feed-forward here: on activation the arm sags (up to ~0.3 rad) until the
    # integral takes its weight, then holds the pose (test/model/test_ros2_control_config.py
    # simulates this law with 10-20 ms of loop delay). The elbow's gains are low because its
    # effective inertia is small (about 0.26 kg m^2 for the default arm).
    gains:
      joint1: {p: 150.0, i: 150.0, d: 40.0, ff_velocity_scale: 0.0}
      joint2: {p: 40.0, i: 40.0, d: 4.0, ff_velocity_scale: 0.0}
