<?xml version="1.0"?>
<!-- Barrett WAM 7-DOF after its published DH table (standard DH:
     A_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)), built from primitives for mlicut.
     a = 0 0 .045 -.045 0 0 0; d = 0 0 .55 0 .3 0 .06; alpha = -pi/2 pi/2 -pi/2 pi/2 -pi/2 pi/2 0.
     Link frame i is DH frame i-1 rotated by q_i about z (joint i on z); the joint-(i+1)
     origin sits at (a_i, 0, d_i) with rpy (alpha_i, 0, 0). wam_flange is DH frame 7.
     Masses near the WAM's; inertias are those of one solid cylinder per link (plausible,
     not Barrett's tensors). Rotor inertia and gear ratio give the reflected inertia
     I_r N^2 that keeps the light wrist stable at a 1 ms discrete step. -->
<!-- No collision geometry: the blade's contact with the MLI is modelled by
     systems/mli_contact_plant.py, and Drake's own contact would fight it (and cost about
     8 us per 1 ms step in SceneGraph queries). -->
<robot name="wam7" xmlns:drake="http://drake.mit.edu">
  <material name="wam_white"><color rgba="0.85 0.85 0.85 1"/></material>
  <material name="wam_dark"><color rgba="0.25 0.25 0.28 1"/></material>
  <link name="wam_base">
    <inertial><origin xyz="0 0 0.1"/><mass value="9.97"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.08"/></inertial>
    <visual name="base_visual">
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.2"/></geometry>
        <material name="wam_dark"/>
    </visual>
  </link>
  <link name="wam_link1">
    <inertial>
      <origin xyz="0 0 -0.04"/>
      <mass value="10.77"/>
      <inertia ixx="0.062825" ixy="0" ixz="0" iyy="0.062825" iyz="0" izz="0.05385"/>
    </inertial>
    <visual name="link1_visual">
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="0.2"/></geometry>
        <material name="wam_white"/>
    </visual>
  </link>
  <link name="wam_link2">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="3.87"/>
      <inertia ixx="0.0158912" ixy="0" ixz="0" iyy="0.0158912" iyz="0" izz="0.0108844"/>
    </inertial>
    <visual name="link2_visual">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.18"/></geometry>
        <material name="wam_dark"/>
    </visual>
  </link>
  <link name="wam_link3">
    <inertial>
      <origin xyz="0 0 0.25"/>
      <mass value="1.8"/>
      <inertia ixx="0.0384113" ixy="0" ixz="0" iyy="0.0384113" iyz="0" izz="0.0018225"/>
    </inertial>
    <visual name="link3_visual">
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.5"/></geometry>
        <material name="wam_white"/>
    </visual>
    <visual name="link3_visual_0">
      <origin xyz="0.045 0 0.54" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.08"/></geometry>
        <material name="wam_dark"/>
    </visual>
  </link>
  <link name="wam_link4">
    <inertial>
      <origin xyz="-0.045 -0.135 0"/>
      <mass value="2.4"/>
      <inertia ixx="0.01554" ixy="0" ixz="0" iyy="0.00192" iyz="0" izz="0.01554"/>
    </inertial>
    <visual name="link4_visual">
      <origin xyz="-0.045 -0.135 0" rpy="1.5707963267948966 -0 0"/>
      <geometry><cylinder radius="0.04" length="0.27"/></geometry>
        <material name="wam_dark"/>
    </visual>
    <visual name="link4_visual_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.12"/></geometry>
        <material name="wam_dark"/>
    </visual>
  </link>
  <link name="wam_link5">
    <inertial>
      <origin xyz="0 0 0.275"/>
      <mass value="0.124"/>
      <inertia ixx="6.38083e-05" ixy="0" ixz="0" iyy="6.38083e-05" iyz="0" izz="7.595e-05"/>
    </inertial>
    <visual name="link5_visual">
      <origin xyz="0 0 0.275" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.05"/></geometry>
        <material name="wam_white"/>
    </visual>
  </link>
  <link name="wam_link6">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.418"/>
      <inertia ixx="0.000390133" ixy="0" ixz="0" iyy="0.000390133" iyz="0" izz="0.0003344"/>
    </inertial>
    <visual name="link6_visual">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
        <material name="wam_dark"/>
    </visual>
  </link>
  <link name="wam_link7">
    <inertial>
      <origin xyz="0 0 0.0275"/>
      <mass value="0.069"/>
      <inertia ixx="4.49937e-05" ixy="0" ixz="0" iyy="4.49937e-05" iyz="0" izz="5.52e-05"/>
    </inertial>
    <visual name="link7_visual">
      <origin xyz="0 0 0.0275" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.055"/></geometry>
        <material name="wam_white"/>
    </visual>
  </link>
  <joint name="wam_j1" type="revolute">
    <parent link="wam_base"/>
    <child link="wam_link1"/>
    <origin xyz="0 0 0.346" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="77.3" velocity="2.0"/>
    <dynamics damping="1.0"/>
  </joint>
  <joint name="wam_j2" type="revolute">
    <parent link="wam_link1"/>
    <child link="wam_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" effort="160.6" velocity="2.0"/>
    <dynamics damping="1.0"/>
  </joint>
  <joint name="wam_j3" type="revolute">
    <parent link="wam_link2"/>
    <child link="wam_link3"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="95.6" velocity="4.0"/>
    <dynamics damping="0.5"/>
  </joint>
  <joint name="wam_j4" type="revolute">
    <parent link="wam_link3"/>
    <child link="wam_link4"/>
    <origin xyz="0.045 0 0.55" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.9" upper="3.1" effort="29.4" velocity="4.0"/>
    <dynamics damping="0.5"/>
  </joint>
  <joint name="wam_j5" type="revolute">
    <parent link="wam_link4"/>
    <child link="wam_link5"/>
    <origin xyz="-0.045 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.76" upper="1.24" effort="11.6" velocity="6.0"/>
    <dynamics damping="0.1"/>
  </joint>
  <joint name="wam_j6" type="revolute">
    <parent link="wam_link5"/>
    <child link="wam_link6"/>
    <origin xyz="0 0 0.3" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6" upper="1.6" effort="11.6" velocity="6.0"/>
    <dynamics damping="0.1"/>
  </joint>
  <joint name="wam_j7" type="revolute">
    <parent link="wam_link6"/>
    <child link="wam_link7"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="2.7" velocity="6.0"/>
    <dynamics damping="0.05"/>
  </joint>
  <!-- DH frame 7: the tool flange (cutter mounts here). -->
  <link name="wam_flange"/>
  <joint name="wam_flange_weld" type="fixed">
    <parent link="wam_link7"/>
    <child link="wam_flange"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
  </joint>
  <transmission type="SimpleTransmission" name="wam_t1">
    <joint name="wam_j1"/>
    <actuator name="wam_m1">
      <drake:rotor_inertia value="0.00011"/>
      <drake:gear_ratio value="42.0"/>
    </actuator>
  </transmission>
  <transmission type="SimpleTransmission" name="wam_t2">
    <joint name="wam_j2"/>
    <actuator name="wam_m2">
      <drake:rotor_inertia value="0.00011"/>
      <drake:gear_ratio value="28.25"/>
    </actuator>
  </transmission>
  <transmission type="SimpleTransmission" name="wam_t3">
    <joint name="wam_j3"/>
    <actuator name="wam_m3">
      <drake:rotor_inertia value="0.00011"/>
      <drake:gear_ratio value="28.25"/>
    </actuator>
  </transmission>
  <transmission type="SimpleTransmission" name="wam_t4">
    <joint name="wam_j4"/>
    <actuator name="wam_m4">
      <drake:rotor_inertia value="0.00011"/>
      <drake:gear_ratio value="18.0"/>
    </actuator>
  </transmission>
  <transmission type="SimpleTransmission" name="wam_t5">
    <joint name="wam_j5"/>
    <actuator name="wam_m5">
      <drake:rotor_inertia value="0.0001"/>
      <drake:gear_ratio value="9.48"/>
    </actuator>
  </transmission>
  <transmission type="SimpleTransmission" name="wam_t6">
    <joint name="wam_j6"/>
    <actuator name="wam_m6">
      <drake:rotor_inertia value="0.0001"/>
      <drake:gear_ratio value="9.48"/>
    </actuator>
  </transmission>
  <transmission type="SimpleTransmission" name="wam_t7">
    <joint name="wam_j7"/>
    <actuator name="wam_m7">
      <drake:rotor_inertia value="2e-05"/>
      <drake:gear_ratio value="14.93"/>
    </actuator>
  </transmission>
  <!-- The crude cylinders of neighbouring links overlap by design: no self-collision. -->
</robot>
