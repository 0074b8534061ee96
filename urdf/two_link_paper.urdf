<?xml version="1.0"?>
<!--
  The two-link direct-drive arm of Lucibello & Panzieri, Section 4.

  Both joints rotate about z, the gravity axis, so gravity does no work.
  Link lengths l1 = 0.3 m, l2 = 0.7 m.
  J1 = 0.447 kg m^2 is link 1's inertia about joint 1, J2 = 0.303 kg m^2 is link 2's
  inertia about joint 2; static moments S1 = 0.1114 kg m, S2 = 0.5369 kg m; m2 = 1.8 kg.
  The paper does not give m1, and m1 does not enter the planar dynamics (joint 1 is
  fixed in the base): we choose m1 = 0.5 kg, so the centre of mass of link 1 lies at
  S1/m1 = 0.2228 m. Link 2's centre of mass lies at S2/m2 = 0.29827778 m.
  URDF inertias are about the centre of mass:
    Izz1 = J1 - m1 (S1/m1)^2 = 0.447 - 0.1114^2/0.5 = 0.42218008
    Izz2 = J2 - S2^2/m2      = 0.303 - 0.5369^2/1.8 = 0.14285466
  Ixx and Iyy do not enter the planar motion; they are set to satisfy the triangle inequality.
  Then B11 = J1 + J2 + m2 l1^2 + 2 l1 S2 cos q2, B12 = J2 + l1 S2 cos q2, B22 = J2.
  Limits: +-pi rad, 10 rad/s, 50 N m (our choice; the paper gives none).
-->
<robot name="two_link_paper">
  <material name="grey"><color rgba="0.6 0.6 0.65 1"/></material>
  <material name="orange"><color rgba="0.95 0.5 0.1 1"/></material>
  <material name="blue"><color rgba="0.2 0.4 0.85 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.1"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265358979" upper="3.14159265358979" effort="50" velocity="10"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.2228 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.2532" ixy="0" ixz="0" iyy="0.2532" iyz="0" izz="0.42218008"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.025" length="0.3"/></geometry>
      <material name="orange"/>
    </visual>
    <visual>
      <origin xyz="0.3 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.06"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265358979" upper="3.14159265358979" effort="50" velocity="10"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.29827778 0 0" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.0857" ixy="0" ixz="0" iyy="0.0857" iyz="0" izz="0.14285466"/>
    </inertial>
    <visual>
      <origin xyz="0.35 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.02" length="0.7"/></geometry>
      <material name="blue"/>
    </visual>
  </link>

  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.7 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip">
    <visual>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
</robot>
