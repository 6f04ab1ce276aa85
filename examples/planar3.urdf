<?xml version="1.0"?>
<robot name="planar3">
<link name="base"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
<link name="link1"><inertial><origin xyz="0.25 0 0"/><mass value="0.5"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.010516666666666665" iyz="0" izz="0.010516666666666665"/></inertial></link>
<link name="link2"><inertial><origin xyz="0.2 0 0"/><mass value="0.4"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.005433333333333335" iyz="0" izz="0.005433333333333335"/></inertial></link>
<link name="link3"><inertial><origin xyz="0.15 0 0"/><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.0015999999999999999" iyz="0" izz="0.0015999999999999999"/></inertial></link>
<joint name="joint1" type="revolute"><parent link="base"/><child link="link1"/><origin xyz="0.0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="40.0" velocity="3"/></joint>
<joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0.5 0 0"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="20.0" velocity="3"/></joint>
<joint name="joint3" type="revolute"><parent link="link2"/><child link="link3"/><origin xyz="0.4 0 0"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="8.0" velocity="3"/></joint>
</robot>
