<?xml version="1.0"?>
<!--
  The planar two-link arm of Xu & Ioannou, Section 4, eq. (86).
  Joint axes are vertical (z), so gravity (along -z) does no work and (86)
  has no gravity term.
    link 1: m1 = 1 kg, l1 = 1 m, centre of mass at lc1 = 0.5 m, I1 = 0.12 kg m^2
    link 2 (with end effector "e"): me = 2 kg, centre of mass at l_ce = 0.6 m
      and angle -delta_e = -30 deg from the link axis, I_e = 0.25 kg m^2
      (com at (0.6 cos 30, -0.6 sin 30) = (0.5196152422706632, -0.3) in the link frame,
       which gives H11 = a1 + 2 a3 cos q2 + 2 a4 sin q2 as in (86)).
  Only izz enters the planar dynamics; ixx and iyy are chosen to satisfy the
  triangle inequality of a physical body.
  Visual geometry: boxes and cylinders only, no mesh files.
  Effort limits are a choice of pinadapt (the paper gives none); the
  position limits [-pi, pi] keep nq = nv.
-->
<robot name="two_link">
  <material name="grey"><color rgba="0.6 0.6 0.65 1"/></material>
  <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>
  <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>

  <link name="base">
    <visual>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.1"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="500" velocity="15"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.12" iyz="0" izz="0.12"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <geometry><box size="1.0 0.06 0.06"/></geometry>
      <material name="blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.1"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="500" velocity="15"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.5196152422706632 -0.3 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.25" iyz="0" izz="0.25"/>
    </inertial>
    <visual>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <geometry><box size="0.8 0.05 0.05"/></geometry>
      <material name="orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.09"/></geometry>
      <material name="grey"/>
    </visual>
    <visual>
      <origin xyz="0.5196152422706632 -0.3 0" rpy="0 0 0"/>
      <geometry><box size="0.14 0.14 0.08"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
