<?xml version="1.0"?>
<!--
  FANUC M-16iB/20 class 6-joint arm for ilcan.

  Kinematics (joint origins, axes, limits, velocity limits) from the ROS-Industrial
  fanuc_m16ib_support description (m16ib20 macro), see ../shared/reference/facts.md:
  joint origins are relative to the previous link [m]; tool0 coincides with link_6.

  Masses, centres of mass and inertias are ASSUMED (no public source gives them): each link is
  modelled as a uniform solid body of plausible size and mass for a 20 kg-payload arm of about
  220 kg total; inertias are those of boxes/cylinders about their centres of mass, in the link
  frame. The payload (tool + part) is carried by link_6 and is a configuration parameter of the
  simulator's mismatch, not part of this nominal file. Joint "effort" is the rated load-side
  torque [Nm] (assumed) and is not used by the dynamics.
-->
<robot name="fanuc_m16ib20">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="60"/>
      <inertia ixx="1.2" ixy="0" ixz="0" iyy="1.2" iyz="0" izz="1.5"/>
    </inertial>
  </link>
  <!-- turret: 0.45 m x 0.45 m x 0.45 m, 55 kg -->
  <link name="link_1">
    <inertial>
      <origin xyz="0.05 0 0.2" rpy="0 0 0"/>
      <mass value="55"/>
      <inertia ixx="1.86" ixy="0" ixz="0" iyy="1.86" iyz="0" izz="1.86"/>
    </inertial>
  </link>
  <!-- lower arm: 0.77 m long along z, 0.2 m x 0.25 m section, 35 kg -->
  <link name="link_2">
    <inertial>
      <origin xyz="0 0 0.385" rpy="0 0 0"/>
      <mass value="35"/>
      <inertia ixx="1.911" ixy="0" ixz="0" iyy="1.846" iyz="0" izz="0.299"/>
    </inertial>
  </link>
  <!-- elbow housing with the wrist motors: 0.35 m x 0.3 m x 0.3 m, 30 kg -->
  <link name="link_3">
    <inertial>
      <origin xyz="0.05 0 0.1" rpy="0 0 0"/>
      <mass value="30"/>
      <inertia ixx="0.45" ixy="0" ixz="0" iyy="0.531" iyz="0" izz="0.531"/>
    </inertial>
  </link>
  <!-- forearm: 0.556 m long along x, 0.15 m diameter, 15 kg -->
  <link name="link_4">
    <inertial>
      <origin xyz="0.28 0 0" rpy="0 0 0"/>
      <mass value="15"/>
      <inertia ixx="0.042" ixy="0" ixz="0" iyy="0.407" iyz="0" izz="0.407"/>
    </inertial>
  </link>
  <!-- wrist: 0.12 m cube, 5 kg -->
  <link name="link_5">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.012" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.012"/>
    </inertial>
  </link>
  <!-- flange: 0.1 m diameter disc, 0.03 m thick, 1 kg -->
  <link name="link_6">
    <inertial>
      <origin xyz="0.015 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.00125" ixy="0" ixz="0" iyy="0.0007" iyz="0" izz="0.0007"/>
    </inertial>
  </link>
  <link name="tool0"/>

  <joint name="joint_1" type="revolute">
    <origin xyz="0 0 0.245" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link_1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" effort="2000" velocity="2.8798"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <origin xyz="0.15 0.18759 0.28" rpy="0 0 0"/>
    <parent link="link_1"/>
    <child link="link_2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="2.7925" effort="2000" velocity="2.8798"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <origin xyz="0 -0.18759 0.77" rpy="0 0 0"/>
    <parent link="link_2"/>
    <child link="link_3"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.9671" upper="5.0615" effort="800" velocity="3.0543"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <origin xyz="0.18425 0 0.1" rpy="0 0 0"/>
    <parent link="link_3"/>
    <child link="link_4"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.4907" upper="3.4907" effort="100" velocity="6.1087"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <origin xyz="0.55575 0 0" rpy="0 0 0"/>
    <parent link="link_4"/>
    <child link="link_5"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.4435" upper="2.4435" effort="100" velocity="5.9341"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <parent link="link_5"/>
    <child link="link_6"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-7.854" upper="7.854" effort="50" velocity="9.0757"/>
  </joint>
  <joint name="joint_6-tool0" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link_6"/>
    <child link="tool0"/>
  </joint>
</robot>
