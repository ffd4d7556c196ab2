<?xml version="1.0"?>
<!-- Universal Robots UR10 (CB3), simple geometry. Link frames follow the standard DH table
     (d1 0.1273, a2 -0.612, a3 -0.5723, d4 0.163941, d5 0.1157, d6 0.0922, alpha pi/2 0 0 pi/2 -pi/2 0):
     joint i+1 sits at Tz(d_i) Tx(a_i) Rx(alpha_i) in link i; tool0 is DH frame 6 (z out of the flange).
     Masses from the UR10 spec (7.778 12.93 3.87 1.96 1.96 0.202 kg); inertias of solid cylinders.
     Joint range +-2 pi, speeds 2.09 / 3.14 rad/s, torques 330 330 150 56 56 56 Nm. -->
<robot name="ur10">
  <material name="grey"><color rgba="0.55 0.57 0.6 1"/></material>
  <material name="blue"><color rgba="0.25 0.45 0.75 1"/></material>
  <material name="orange"><color rgba="0.95 0.45 0.05 1"/></material>
  <material name="dark"><color rgba="0.2 0.2 0.2 1"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 -0.005" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.00813333" ixy="0" ixz="0" iyy="0.00813333" iyz="0" izz="0.0162"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.005" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.01"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.005" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.01"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28319" upper="6.28319" effort="330" velocity="2.094"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0 0.06365" rpy="0 0 0"/>
      <mass value="7.778"/>
      <inertia ixx="0.0214415" ixy="0" ixz="0" iyy="0.0214415" iyz="0" izz="0.0218756"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.06365" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.1273"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.06365" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.1273"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0.1273" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28319" upper="6.28319" effort="330" velocity="2.094"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="-0.306 0 0" rpy="0 1.5708 3.14159"/>
      <mass value="12.93"/>
      <inertia ixx="0.415208" ixy="0" ixz="0" iyy="0.415208" iyz="0" izz="0.023274"/>
    </inertial>
    <visual>
      <origin xyz="-0.306 0 0" rpy="0 1.5708 3.14159"/>
      <geometry><cylinder radius="0.06" length="0.612"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="-0.306 0 0" rpy="0 1.5708 3.14159"/>
      <geometry><cylinder radius="0.06" length="0.612"/></geometry>
    </collision>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.612 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28319" upper="6.28319" effort="150" velocity="3.142"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="forearm_link">
    <inertial>
      <origin xyz="-0.28615 0 0" rpy="0 1.5708 3.14159"/>
      <mass value="3.87"/>
      <inertia ixx="0.107857" ixy="0" ixz="0" iyy="0.107857" iyz="0" izz="0.00445824"/>
    </inertial>
    <visual>
      <origin xyz="-0.28615 0 0" rpy="0 1.5708 3.14159"/>
      <geometry><cylinder radius="0.048" length="0.5723"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="-0.28615 0 0" rpy="0 1.5708 3.14159"/>
      <geometry><cylinder radius="0.048" length="0.5723"/></geometry>
    </collision>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.5723 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28319" upper="6.28319" effort="56" velocity="3.142"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 0 0.0819705" rpy="0 0 0"/>
      <mass value="1.96"/>
      <inertia ixx="0.0053821" ixy="0" ixz="0" iyy="0.0053821" iyz="0" izz="0.0019845"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0819705" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.163941"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0819705" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.163941"/></geometry>
    </collision>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0 0.163941" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28319" upper="6.28319" effort="56" velocity="3.142"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0 0.05785" rpy="0 0 0"/>
      <mass value="1.96"/>
      <inertia ixx="0.00317871" ixy="0" ixz="0" iyy="0.00317871" iyz="0" izz="0.0019845"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05785" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.1157"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.05785" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.1157"/></geometry>
    </collision>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.1157" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28319" upper="6.28319" effort="56" velocity="3.142"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0 0.0461" rpy="0 0 0"/>
      <mass value="0.202"/>
      <inertia ixx="0.00024536" ixy="0" ixz="0" iyy="0.00024536" iyz="0" izz="0.000204525"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0461" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.0922"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0461" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.0922"/></geometry>
    </collision>
  </link>
  <joint name="wrist_3_link-tool0_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0 0.0922" rpy="0 0 0"/>
  </joint>
  <link name="tool0">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
</robot>
