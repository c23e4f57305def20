<?xml version="1.0"?>
<!--
  The Unimation PUMA 560 with the kinematic and inertial parameters of
  B. Armstrong, O. Khatib and J. Burdick, "The explicit dynamic model and
  inertial parameters of the PUMA 560 arm", Proc. IEEE ICRA 1986,
  pp. 510-518, as tabulated in modified Denavit-Hartenberg form by
  P. I. Corke's Robotics Toolbox (puma560akb.m):

    i  alpha(i-1)  a(i-1) (m)  d(i) (m)  mass (kg)  COM r_i (m)              I_xx, I_yy, I_zz about the COM (kg m^2)
    1   0           0           0         -          -                        -, -, 0.35
    2  -pi/2        0           0.2435    17.4       ( 0.068,  0.006, -0.016)  0.13, 0.524, 0.539
    3   0           0.4318     -0.0934    4.8        ( 0,     -0.070,  0.014)  0.066, 0.0125, 0.066
    4   pi/2       -0.0203      0.4331    0.82       ( 0,      0,     -0.019)  1.8e-3, 1.8e-3, 1.3e-3
    5  -pi/2        0           0         0.34       ( 0,      0,      0)      0.3e-3, 0.3e-3, 0.4e-3
    6   pi/2        0           0         0.09       ( 0,      0,      0.032)  0.15e-3, 0.15e-3, 0.04e-3

  Each joint's origin is that DH step: xyz = (a, -sin(alpha) d, cos(alpha) d),
  rpy = (alpha, 0, 0), axis z; link i's frame is DH frame i. The paper
  gives link 1 only its moment about its (vertical, fixed) axis: its mass
  and its other moments cannot enter the dynamics. This file gives it
  1 kg at the axis and I_xx = I_yy = 0.35 so that it is a physical body;
  tests/serial.rs checks that changing them changes nothing. Motor rotor
  inertias (the paper's J_m) and joint limits are not included (joints are
  `continuous`: the dynamics do not use limits). Gravity (0, 0, -9.81) and
  friction are spec settings.
-->
<robot name="puma560-akb">
  <link name="base"/>
  <joint name="joint1" type="continuous">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.35" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0.35"/>
    </inertial>
  </link>
  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0.2435 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.068 0.006 -0.016" rpy="0 0 0"/>
      <mass value="17.4"/>
      <inertia ixx="0.13" ixy="0" ixz="0" iyy="0.524" iyz="0" izz="0.539"/>
    </inertial>
  </link>
  <joint name="joint3" type="continuous">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.4318 0 -0.0934" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 -0.070 0.014" rpy="0 0 0"/>
      <mass value="4.8"/>
      <inertia ixx="0.066" ixy="0" ixz="0" iyy="0.0125" iyz="0" izz="0.066"/>
    </inertial>
  </link>
  <joint name="joint4" type="continuous">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="-0.0203 -0.4331 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0 0 -0.019" rpy="0 0 0"/>
      <mass value="0.82"/>
      <inertia ixx="1.8e-3" ixy="0" ixz="0" iyy="1.8e-3" iyz="0" izz="1.3e-3"/>
    </inertial>
  </link>
  <joint name="joint5" type="continuous">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.34"/>
      <inertia ixx="0.3e-3" ixy="0" ixz="0" iyy="0.3e-3" iyz="0" izz="0.4e-3"/>
    </inertial>
  </link>
  <joint name="joint6" type="continuous">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.032" rpy="0 0 0"/>
      <mass value="0.09"/>
      <inertia ixx="0.15e-3" ixy="0" ixz="0" iyy="0.15e-3" iyz="0" izz="0.04e-3"/>
    </inertial>
  </link>
</robot>
