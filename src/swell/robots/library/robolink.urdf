<?xml version="1.0"?>
<!--
  swell's approximation of the igus Robolink 6-DOF arm used on SPIR v2.0 (thesis Section 6.4.2).

  What is from the thesis (Table 6.3): link masses 0.57, 0.87, 0.12, 0.27, 0.12, 0.35 kg and
  joint torque limits 10, 20, 12, 5, 12, 5 N m.
  What is NOT from the thesis (authored here, plausible for a small igus arm, an approximation):
  the kinematics (yaw-pitch-pitch-roll-pitch-roll, base column 0.12 m, shoulder 0.08 m, upper arm
  0.35 m, elbow 0.05 m, forearm 0.25 m, wrist 0.05 m), each link as a uniform solid cylinder of
  radius 0.03 m with its centre of mass at mid-length, the tightly limited joint ranges and the
  joint speed limits (1.0-1.5 rad/s, worm-gear drives are slow).
  Frame "link6_tool" is the nozzle outlet, frame {6} of Fig. 6.9: 0.08 m along link 6 and 0.03 m
  to its side, so a reaction force along its z axis loads the wrist.
-->
<robot name="robolink">
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.35" upper="2.35" velocity="1.0" effort="10.0"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="0.57"/>
      <inertia ixx="0.00043225" ixy="0" ixz="0" iyy="0.00043225" iyz="0" izz="0.0002565"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.4" upper="1.4" velocity="1.0" effort="20.0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.175" rpy="0 0 0"/>
      <mass value="0.87"/>
      <inertia ixx="0.009077" ixy="0" ixz="0" iyy="0.009077" iyz="0" izz="0.0003915"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.35" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" velocity="1.0" effort="12.0"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="5.2e-05" ixy="0" ixz="0" iyy="5.2e-05" iyz="0" izz="5.4e-05"/>
    </inertial>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.35" upper="2.35" velocity="1.2" effort="5.0"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <mass value="0.27"/>
      <inertia ixx="0.001467" ixy="0" ixz="0" iyy="0.001467" iyz="0" izz="0.0001215"/>
    </inertial>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.9" upper="1.9" velocity="1.2" effort="12.0"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="5.2e-05" ixy="0" ixz="0" iyy="5.2e-05" iyz="0" izz="5.4e-05"/>
    </inertial>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.35" upper="2.35" velocity="1.5" effort="5.0"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="0.000265417" ixy="0" ixz="0" iyy="0.000265417" iyz="0" izz="0.0001575"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link6"/>
    <child link="link6_tool"/>
    <origin xyz="0.03 0 0.08" rpy="0 0 0"/>
  </joint>
  <link name="link6_tool"/>
</robot>
