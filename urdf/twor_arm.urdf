<?xml version="1.0"?>
<!-- The 2R planar arm of Modern Robotics ch. 8 with the default parameters of
     config/twor_sim.yaml (m1 = m2 = 1 kg, L1 = L2 = 1 m): joints about +z, massless
     links, point masses at the link ends. For visualisation (robot_state_publisher +
     RViz with twor_sim's joint_states); the simulator itself takes its model from its
     parameters, not from this file. The base frame is the plane of motion; gravity
     acts along -y of base_link. -->
<robot name="twor_arm">
  <link name="base_link"/>
  <joint name="joint1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="link1">
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="1.0"/></geometry>
    </visual>
  </link>
  <joint name="mass1_fixed" type="fixed">
    <parent link="link1"/>
    <child link="mass1"/>
    <origin xyz="1.0 0 0"/>
  </joint>
  <link name="mass1">
    <inertial>
      <mass value="1.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual><geometry><sphere radius="0.06"/></geometry></visual>
  </link>
  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="link2">
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="1.0"/></geometry>
    </visual>
  </link>
  <joint name="mass2_fixed" type="fixed">
    <parent link="link2"/>
    <child link="mass2"/>
    <origin xyz="1.0 0 0"/>
  </joint>
  <link name="mass2">
    <inertial>
      <mass value="1.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual><geometry><sphere radius="0.06"/></geometry></visual>
  </link>
</robot>
