<?xml version="1.0"?>
<!-- A Panda-like 7-joint arm for the real-loop studies of issue 13. Kinematics: the Franka Panda's
     published frames (modified DH: d1 = 0.333, d3 = 0.316, a4 = 0.0825, a5 = -0.0825, d5 = 0.384,
     a7 = 0.088, flange 0.107 m). Joint position, effort (87 / 12 N m) and velocity limits: the
     Panda's datasheet. Link masses: the identified Panda of Gaz et al. (RA-L 2019), rounded.
     Centres of mass and inertias are NOT the Panda's: each link is a solid cylinder of radius
     0.06 m and length 0.2 m about a centre of mass placed by hand. Damping and friction are
     illustrative values. Gravity (not in URDF): (0, 0, -9.81) m/s^2. -->
<robot name="arm7">
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.333" rpy="0.000000 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
    <dynamics damping="0.1" friction="0.2"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="4.97"/>
      <inertia ixx="0.021040" ixy="0" ixz="0" iyy="0.021040" iyz="0" izz="0.008946"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="-1.570796 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
    <dynamics damping="0.1" friction="0.2"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 -0.1 0" rpy="0 0 0"/>
      <mass value="0.65"/>
      <inertia ixx="0.002752" ixy="0" ixz="0" iyy="0.002752" iyz="0" izz="0.001170"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 -0.316 0" rpy="1.570796 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
    <dynamics damping="0.1" friction="0.2"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.04 0 -0.08" rpy="0 0 0"/>
      <mass value="3.23"/>
      <inertia ixx="0.013674" ixy="0" ixz="0" iyy="0.013674" iyz="0" izz="0.005814"/>
    </inertial>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0825 0 0" rpy="1.570796 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
    <dynamics damping="0.1" friction="0.2"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="-0.04 0.1 0" rpy="0 0 0"/>
      <mass value="3.59"/>
      <inertia ixx="0.015198" ixy="0" ixz="0" iyy="0.015198" iyz="0" izz="0.006462"/>
    </inertial>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.570796 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
    <dynamics damping="0.05" friction="0.1"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 0.05 -0.12" rpy="0 0 0"/>
      <mass value="1.23"/>
      <inertia ixx="0.005207" ixy="0" ixz="0" iyy="0.005207" iyz="0" izz="0.002214"/>
    </inertial>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0" rpy="1.570796 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/>
    <dynamics damping="0.05" friction="0.1"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0.04 0 0" rpy="0 0 0"/>
      <mass value="1.67"/>
      <inertia ixx="0.007070" ixy="0" ixz="0" iyy="0.007070" iyz="0" izz="0.003006"/>
    </inertial>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0.088 0 0" rpy="1.570796 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
    <dynamics damping="0.05" friction="0.1"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <mass value="0.74"/>
      <inertia ixx="0.003133" ixy="0" ixz="0" iyy="0.003133" iyz="0" izz="0.001332"/>
    </inertial>
  </link>
  <joint name="flange" type="fixed">
    <parent link="link7"/>
    <child link="flange"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <link name="flange"/>
</robot>
