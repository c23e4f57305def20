<?xml version="1.0"?>
<!--
  The paper's planar 2-DOF arm (Table 1) as a URDF: both joints turn about
  z, so gravity along z does no work and the arm moves as in a horizontal
  plane. The closed form of eq. (2) fixes only three combinations of the
  link parameters:
    p1 = m1 lc1^2 + I1 + m2 (l1^2 + lc2^2) + I2 = 3.473
    p2 = m2 lc2^2 + I2                          = 0.193
    p3 = m2 l1 lc2                              = 0.242
  This file takes l1 = 1 m, m1 = 2 kg at lc1 = 0.5 m, m2 = 1 kg at
  lc2 = 0.242 m, so I2 = 0.193 - 0.242^2 = 0.134436 and
  I1 = 3.473 - 0.5 - 1.058564 - 0.134436 = 1.78 (kg m^2, about z through
  each centre of mass). The moments about x and y cannot affect planar
  motion; they are those of a rod along x. Friction is a spec setting.
-->
<robot name="paper-2dof">
  <link name="base"/>
  <joint name="joint1" type="continuous">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="1.78" iyz="0" izz="1.78"/>
    </inertial>
  </link>
  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.242 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.134436" iyz="0" izz="0.134436"/>
    </inertial>
  </link>
</robot>
