# twor_sim: one robot model shared by every node (/**), then each node's own settings under
# /**/<node name>, so that they apply in any namespace (ros2 launch ... arms:=N: /arm0/simulator, ...).
/**:
  ros__parameters:
    masses: [1.0, 1.0]        # m1, m2 (kg), > 0
    lengths: [1.0, 1.0]       # L1, L2 (m), > 0
    gravity: 9.81             # m/s^2, along -y of the base frame
    joint_names: [joint1, joint2]

/**/simulator:
  ros__parameters:
    physics_rate: 1000.0      # integration steps per simulated second
    publish_rate: 100.0       # joint_states per simulated second
    integrator: rk4           # rk4 | symplectic_euler
    initial_positions: [0.3, -0.5]
    initial_velocities: [0.0, 0.0]
    damping: [0.0, 0.0]
    effort_limits: [100.0, 100.0]
    command_timeout: 0.5
    wait_for_command: true    # brakes on until the controller's first command
    real_time_factor: 1.0
    publish_clock: false

/**/gravity_compensation:
  ros__parameters:
    kp: [0.0, 0.0]
    kd: [0.0, 0.0]
    target_positions: []

/**/computed_torque:
  ros__parameters:
    kp: [100.0, 100.0]        # 1/s^2: natural frequency of the error dynamics sqrt(kp) = 10 rad/s
    kd: [20.0, 20.0]          # 1/s: damping ratio kd / (2 sqrt(kp)) = 1, critically damped
    ki: [0.0, 0.0]            # 1/s^3: no integral term
    effort_limits: [100.0, 100.0]  # N*m, commands clamped to +-limit
