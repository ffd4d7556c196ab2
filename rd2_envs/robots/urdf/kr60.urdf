<?xml version="1.0"?>
<!-- KUKA KR 60-3, simple geometry. Joint origins at the zero pose (base frame axes), from the public
     kinematics: A1 (0,0,0) about -z, A2 (0.35,0,0.815) about +y, A3 (0.85,0,0) about +y, A4 (0.465,0,0.145)
     about -x, A5 (0.355,0,0) about +y, A6 (0.17,0,0) about -x; tool0 (flange) rotated +90 deg about y.
     Ranges A1 +-185, A2 -135/+35, A3 -120/+158, A4 +-350, A5 +-119, A6 +-350 deg; speeds 128 102 128 260 245
     322 deg/s (datasheet). Masses split an approximate 665 kg robot; torques are estimates. -->
<robot name="kr60">
  <material name="grey"><color rgba="0.55 0.57 0.6 1"/></material>
  <material name="blue"><color rgba="0.25 0.45 0.75 1"/></material>
  <material name="orange"><color rgba="0.95 0.45 0.05 1"/></material>
  <material name="dark"><color rgba="0.2 0.2 0.2 1"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="150"/>
      <inertia ixx="4.5" ixy="0" ixz="0" iyy="4.5" iyz="0" izz="6.75"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.3" length="0.3"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.3" length="0.3"/></geometry>
    </collision>
  </link>
  <joint name="joint_a1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.22886" upper="3.22886" effort="12000" velocity="2.23402"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="link_1">
    <inertial>
      <origin xyz="0.175 0 0.5575" rpy="0 0.596911 0"/>
      <mass value="180"/>
      <inertia ixx="7.99387" ixy="0" ixz="0" iyy="7.99387" iyz="0" izz="4.356"/>
    </inertial>
    <visual>
      <origin xyz="0.175 0 0.5575" rpy="0 0.596911 0"/>
      <geometry><cylinder radius="0.22" length="0.622676"/></geometry>
      <material name="orange"/>
    </visual>
    <collision>
      <origin xyz="0.175 0 0.5575" rpy="0 0.596911 0"/>
      <geometry><cylinder radius="0.22" length="0.622676"/></geometry>
    </collision>
  </link>
  <joint name="joint_a2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.35 0 0.815" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.35619" upper="0.610865" effort="12000" velocity="1.78024"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="link_2">
    <inertial>
      <origin xyz="0.425 0 0" rpy="0 1.5708 0"/>
      <mass value="120"/>
      <inertia ixx="7.993" ixy="0" ixz="0" iyy="7.993" iyz="0" izz="1.536"/>
    </inertial>
    <visual>
      <origin xyz="0.425 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.16" length="0.85"/></geometry>
      <material name="orange"/>
    </visual>
    <collision>
      <origin xyz="0.425 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.16" length="0.85"/></geometry>
    </collision>
  </link>
  <joint name="joint_a3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.85 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0944" upper="2.75762" effort="6000" velocity="2.23402"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="link_3">
    <inertial>
      <origin xyz="0.2325 0 0.0725" rpy="0 1.26852 0"/>
      <mass value="110"/>
      <inertia ixx="2.71379" ixy="0" ixz="0" iyy="2.71379" iyz="0" izz="1.078"/>
    </inertial>
    <visual>
      <origin xyz="0.2325 0 0.0725" rpy="0 1.26852 0"/>
      <geometry><cylinder radius="0.14" length="0.487083"/></geometry>
      <material name="orange"/>
    </visual>
    <collision>
      <origin xyz="0.2325 0 0.0725" rpy="0 1.26852 0"/>
      <geometry><cylinder radius="0.14" length="0.487083"/></geometry>
    </collision>
  </link>
  <joint name="joint_a4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.465 0 0.145" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.10865" upper="6.10865" effort="1200" velocity="4.53786"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="link_4">
    <inertial>
      <origin xyz="0.1775 0 0" rpy="0 1.5708 0"/>
      <mass value="45"/>
      <inertia ixx="0.585094" ixy="0" ixz="0" iyy="0.585094" iyz="0" izz="0.225"/>
    </inertial>
    <visual>
      <origin xyz="0.1775 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.1" length="0.355"/></geometry>
      <material name="orange"/>
    </visual>
    <collision>
      <origin xyz="0.1775 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.1" length="0.355"/></geometry>
    </collision>
  </link>
  <joint name="joint_a5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.355 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.07694" upper="2.07694" effort="1200" velocity="4.27606"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="link_5">
    <inertial>
      <origin xyz="0.085 0 0" rpy="0 1.5708 0"/>
      <mass value="25"/>
      <inertia ixx="0.100208" ixy="0" ixz="0" iyy="0.100208" iyz="0" izz="0.08"/>
    </inertial>
    <visual>
      <origin xyz="0.085 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.08" length="0.17"/></geometry>
      <material name="orange"/>
    </visual>
    <collision>
      <origin xyz="0.085 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.08" length="0.17"/></geometry>
    </collision>
  </link>
  <joint name="joint_a6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.17 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.10865" upper="6.10865" effort="600" velocity="5.61996"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="link_6">
    <inertial>
      <origin xyz="0.01 0 0" rpy="0 1.5708 0"/>
      <mass value="5"/>
      <inertia ixx="0.00629167" ixy="0" ixz="0" iyy="0.00629167" iyz="0" izz="0.01225"/>
    </inertial>
    <visual>
      <origin xyz="0.01 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.07" length="0.02"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0.01 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.07" length="0.02"/></geometry>
    </collision>
  </link>
  <joint name="link_6-tool0" type="fixed">
    <parent link="link_6"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 1.5708 0"/>
  </joint>
  <link name="tool0">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
</robot>
