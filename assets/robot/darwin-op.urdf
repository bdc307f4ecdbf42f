<?xml version="1.0"?>
<!--
  DARwIn-OP (ROBOTIS OP) robot description for capwalk, written from the numbers collected in
  reference/darwin-op.md (not copied from any model file). Plain URDF: no xacro, no meshes.

  Frames: x forward, y left, z up. Link frames are the ROBOTIS-OP2 joint frames (darwin-op.md §1.2);
  body_link is the torso, its origin the torso origin (hips 0.1222 m below it).
  Joint axes are the servo-positive directions, so a joint angle q (rad) is the right-handed
  rotation about the axis and the servo goal is 2048 + q·4096/(2π) ticks with no extra sign.
  Limits: the firmware CW/CCW limits of darwin-op.md §1.4 in rad (shoulder pitches have none: ±π).
  effort 2.5 N·m and velocity 5.65 rad/s for every joint (MX-28 at 12 V).
  Inertials (kg, m, kg·m², about the CoM in the link frame): darwin-op.md §1.5 (Webots data in the
  ROBOTIS frames). Caveats: the body CoM (−0.05, 0, −0.08) is the least certain number; the head
  table values are used unchanged in the 33° ROBOTIS head frame (Webots uses 45°); the right
  shoulder-pitch CoM z (0.010241) differs from the left (0.012641) in the source and is kept.
  Total mass 2.9253 kg.
  Geometry: boxes only (collision = visual). The feet are 0.105 (x) × 0.066 (y) × 0.013 (z) plates
  with the sole plane 0.0335 m below the ankle axis, centred 0.011 m outboard and 0.001 m back.
  l_sole / r_sole are the foot frames of SPEC §2 (ankle axis projected onto the sole). They carry
  no inertial and no geometry on purpose: they are frames only, and rapier3d-urdf drops such empty
  leaves by default (squeeze_empty_fixed_links), so they add no massless bodies to the simulation.
-->
<robot name="darwin-op">
  <material name="body"><color rgba="0.25 0.25 0.28 1"/></material>
  <material name="servo"><color rgba="0.1 0.1 0.1 1"/></material>
  <material name="foot"><color rgba="0.55 0.55 0.6 1"/></material>

  <link name="body_link">
    <inertial>
      <origin xyz="-0.05 0.0 -0.08" rpy="0 0 0"/>
      <mass value="0.975599"/>
      <inertia ixx="0.0053316" ixy="0.002032" ixz="0.0001642" iyy="0.0031082" iyz="-0.0002546" izz="0.0063788"/>
    </inertial>
    <!-- torso shell (own estimate) -->
    <visual>
      <origin xyz="-0.015 0.0 -0.035" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.09 0.114 0.11"/></geometry>
      <material name="body"/>
    </visual>
    <collision>
      <origin xyz="-0.015 0.0 -0.035" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.09 0.114 0.11"/></geometry>
    </collision>
  </link>
  <link name="head_pan_link">
    <inertial>
      <origin xyz="-0.000713 0.001424 0.013432" rpy="0 0 0"/>
      <mass value="0.0243577"/>
      <inertia ixx="1.138e-05" ixy="-2.473e-08" ixz="-1.922e-07" iyy="5.1411e-06" iyz="-5.753e-07" izz="8.1916e-06"/>
    </inertial>
    <!-- neck bracket (own estimate) -->
    <visual>
      <origin xyz="0.0 0.0 0.015" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.03 0.04 0.03"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.015" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.03 0.04 0.03"/></geometry>
    </collision>
  </link>
  <link name="head_tilt_link">
    <inertial>
      <origin xyz="0.007667 6.4e-05 0.018565" rpy="0 0 0"/>
      <mass value="0.158042"/>
      <inertia ixx="0.00011584" ixy="-7.646e-08" ixz="1.22e-05" iyy="0.00012397" iyz="7.849e-07" izz="0.00011784"/>
    </inertial>
    <!-- head, centred on the CoM (own estimate, Webots: capsule r 0.042) -->
    <visual>
      <origin xyz="0.0077 0.0 0.0186" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.084 0.09 0.084"/></geometry>
      <material name="body"/>
    </visual>
    <collision>
      <origin xyz="0.0077 0.0 0.0186" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.084 0.09 0.084"/></geometry>
    </collision>
  </link>
  <link name="l_sho_pitch_link">
    <inertial>
      <origin xyz="0.001394 0.010977 0.012641" rpy="0 0 0"/>
      <mass value="0.025913"/>
      <inertia ixx="5.4768e-06" ixy="-4.517e-07" ixz="3.341e-07" iyy="9.7758e-06" iyz="1.691e-06" izz="1.0511e-05"/>
    </inertial>
    <!-- shoulder bracket (own estimate) -->
    <visual>
      <origin xyz="0.0 0.0125 -0.008" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.03 0.025 0.04"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.0125 -0.008" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.03 0.025 0.04"/></geometry>
    </collision>
  </link>
  <link name="l_sho_roll_link">
    <inertial>
      <origin xyz="0.000734 0.00066 -0.036239" rpy="0 0 0"/>
      <mass value="0.168377"/>
      <inertia ixx="0.00011341" ixy="-8.814e-07" ixz="1.825e-06" iyy="0.00012203" iyz="-2.081e-06" izz="3.8088e-05"/>
    </inertial>
    <!-- upper arm with elbow servo (own estimate) -->
    <visual>
      <origin xyz="0.006 0.0 -0.03" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.04 0.036 0.08"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="0.006 0.0 -0.03" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.04 0.036 0.08"/></geometry>
    </collision>
  </link>
  <link name="l_el_link">
    <inertial>
      <origin xyz="-0.01349 0.006666 -0.045838" rpy="0 0 0"/>
      <mass value="0.0592885"/>
      <inertia ixx="8.6845e-05" ixy="4.364e-07" ixz="-6.486e-06" iyy="8.6855e-05" iyz="5.302e-06" izz="2.1192e-05"/>
    </inertial>
    <!-- forearm (Webots: centre -0.073, length 0.113) -->
    <visual>
      <origin xyz="-0.0135 0.0 -0.073" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.03 0.035 0.113"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="-0.0135 0.0 -0.073" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.03 0.035 0.113"/></geometry>
    </collision>
  </link>
  <link name="r_sho_pitch_link">
    <inertial>
      <origin xyz="0.001394 -0.010977 0.010241" rpy="0 0 0"/>
      <mass value="0.025913"/>
      <inertia ixx="5.4768e-06" ixy="4.517e-07" ixz="3.341e-07" iyy="9.7758e-06" iyz="-1.691e-06" izz="1.0511e-05"/>
    </inertial>
    <!-- shoulder bracket (own estimate) -->
    <visual>
      <origin xyz="0.0 -0.0125 -0.008" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.03 0.025 0.04"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="0.0 -0.0125 -0.008" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.03 0.025 0.04"/></geometry>
    </collision>
  </link>
  <link name="r_sho_roll_link">
    <inertial>
      <origin xyz="0.000734 -0.00066 -0.036239" rpy="0 0 0"/>
      <mass value="0.168377"/>
      <inertia ixx="0.00011341" ixy="8.814e-07" ixz="1.825e-06" iyy="0.00012203" iyz="2.081e-06" izz="3.8088e-05"/>
    </inertial>
    <!-- upper arm with elbow servo (own estimate) -->
    <visual>
      <origin xyz="0.006 0.0 -0.03" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.04 0.036 0.08"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="0.006 0.0 -0.03" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.04 0.036 0.08"/></geometry>
    </collision>
  </link>
  <link name="r_el_link">
    <inertial>
      <origin xyz="-0.01349 -0.006666 -0.045838" rpy="0 0 0"/>
      <mass value="0.0592885"/>
      <inertia ixx="8.6845e-05" ixy="-4.364e-07" ixz="-6.486e-06" iyy="8.6855e-05" iyz="-5.302e-06" izz="2.1192e-05"/>
    </inertial>
    <!-- forearm (Webots: centre -0.073, length 0.113) -->
    <visual>
      <origin xyz="-0.0135 0.0 -0.073" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.03 0.035 0.113"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="-0.0135 0.0 -0.073" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.03 0.035 0.113"/></geometry>
    </collision>
  </link>
  <link name="l_hip_yaw_link">
    <inertial>
      <origin xyz="0.00048 0.0 -0.013063" rpy="0 0 0"/>
      <mass value="0.0270692"/>
      <inertia ixx="6.1826e-06" ixy="0.0" ixz="-7.335e-07" iyy="1.5019e-05" iyz="0.0" izz="1.1329e-05"/>
    </inertial>
    <!-- hip-yaw bracket (Webots) -->
    <visual>
      <origin xyz="0.001 0.0 -0.0145" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.05 0.022 0.028"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="0.001 0.0 -0.0145" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.05 0.022 0.028"/></geometry>
    </collision>
  </link>
  <link name="l_hip_roll_link">
    <inertial>
      <origin xyz="-0.018242 8e-05 -0.013873" rpy="0 0 0"/>
      <mass value="0.167108"/>
      <inertia ixx="4.1878e-05" ixy="8.114e-07" ixz="-7.164e-06" iyy="0.0001226" iyz="7.113e-07" izz="0.00011067"/>
    </inertial>
    <!-- hip roll/pitch servo block (Webots) -->
    <visual>
      <origin xyz="-0.023 0.0 -0.0105" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.077 0.036 0.043"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="-0.023 0.0 -0.0105" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.077 0.036 0.043"/></geometry>
    </collision>
  </link>
  <link name="l_hip_pitch_link">
    <inertial>
      <origin xyz="0.000692 -0.000323 -0.062965" rpy="0 0 0"/>
      <mass value="0.119043"/>
      <inertia ixx="0.00011494" ixy="-2.122e-07" ixz="-1.947e-06" iyy="9.795e-05" iyz="1.212e-06" izz="3.2848e-05"/>
    </inertial>
    <!-- thigh (Webots) -->
    <visual>
      <origin xyz="0.006 0.0 -0.058" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.042 0.053 0.035"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="0.006 0.0 -0.058" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.042 0.053 0.035"/></geometry>
    </collision>
  </link>
  <link name="l_knee_link">
    <inertial>
      <origin xyz="0.006548 -0.000592 -0.053955" rpy="0 0 0"/>
      <mass value="0.0703098"/>
      <inertia ixx="0.00011352" ixy="-2.399e-07" ixz="-1.286e-05" iyy="9.337e-05" iyz="-9.357e-07" izz="4.6296e-05"/>
    </inertial>
    <!-- shank (Webots) -->
    <visual>
      <origin xyz="-0.001 0.0 -0.058" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.041 0.064 0.034"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="-0.001 0.0 -0.058" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.041 0.064 0.034"/></geometry>
    </collision>
    <!-- knee servo (Webots) -->
    <visual>
      <origin xyz="0.016 0.0 -0.02" rpy="0.0 0.04 0.0"/>
      <geometry><box size="0.027 0.062 0.073"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="0.016 0.0 -0.02" rpy="0.0 0.04 0.0"/>
      <geometry><box size="0.027 0.062 0.073"/></geometry>
    </collision>
  </link>
  <link name="l_ank_pitch_link">
    <inertial>
      <origin xyz="-0.018536 -0.000214 0.013873" rpy="0 0 0"/>
      <mass value="0.167108"/>
      <inertia ixx="4.1871e-05" ixy="-3.932e-07" ixz="7.077e-06" iyy="0.00012079" iyz="-7.978e-07" izz="0.00010885"/>
    </inertial>
    <!-- ankle servo block (Webots) -->
    <visual>
      <origin xyz="-0.0205 0.0 0.01" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.083 0.036 0.045"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="-0.0205 0.0 0.01" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.083 0.036 0.045"/></geometry>
    </collision>
  </link>
  <link name="l_ank_roll_link">
    <inertial>
      <origin xyz="-0.000503 0.009506 -0.025995" rpy="0 0 0"/>
      <mass value="0.0794462"/>
      <inertia ixx="3.5841e-05" ixy="2.187e-07" ixz="9.762e-07" iyy="6.8326e-05" iyz="2.533e-06" izz="8.7891e-05"/>
    </inertial>
    <!-- foot plate: sole plane 0.0335 below the ankle axis -->
    <visual>
      <origin xyz="-0.001 0.011 -0.027" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.105 0.066 0.013"/></geometry>
      <material name="foot"/>
    </visual>
    <collision>
      <origin xyz="-0.001 0.011 -0.027" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.105 0.066 0.013"/></geometry>
    </collision>
  </link>
  <link name="r_hip_yaw_link">
    <inertial>
      <origin xyz="0.00048 0.0 -0.013063" rpy="0 0 0"/>
      <mass value="0.0270692"/>
      <inertia ixx="6.1826e-06" ixy="0.0" ixz="-7.335e-07" iyy="1.5019e-05" iyz="0.0" izz="1.1329e-05"/>
    </inertial>
    <!-- hip-yaw bracket (Webots) -->
    <visual>
      <origin xyz="0.001 0.0 -0.0145" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.05 0.022 0.028"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="0.001 0.0 -0.0145" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.05 0.022 0.028"/></geometry>
    </collision>
  </link>
  <link name="r_hip_roll_link">
    <inertial>
      <origin xyz="-0.018242 -8e-05 -0.013873" rpy="0 0 0"/>
      <mass value="0.167108"/>
      <inertia ixx="4.1878e-05" ixy="-8.114e-07" ixz="-7.164e-06" iyy="0.0001226" iyz="-7.113e-07" izz="0.00011067"/>
    </inertial>
    <!-- hip roll/pitch servo block (Webots) -->
    <visual>
      <origin xyz="-0.023 0.0 -0.0105" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.077 0.036 0.043"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="-0.023 0.0 -0.0105" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.077 0.036 0.043"/></geometry>
    </collision>
  </link>
  <link name="r_hip_pitch_link">
    <inertial>
      <origin xyz="0.000692 0.000323 -0.062965" rpy="0 0 0"/>
      <mass value="0.119043"/>
      <inertia ixx="0.00011494" ixy="2.122e-07" ixz="-1.947e-06" iyy="9.795e-05" iyz="-1.212e-06" izz="3.2848e-05"/>
    </inertial>
    <!-- thigh (Webots) -->
    <visual>
      <origin xyz="0.006 0.0 -0.058" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.042 0.053 0.035"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="0.006 0.0 -0.058" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.042 0.053 0.035"/></geometry>
    </collision>
  </link>
  <link name="r_knee_link">
    <inertial>
      <origin xyz="0.006548 0.000592 -0.053955" rpy="0 0 0"/>
      <mass value="0.0703098"/>
      <inertia ixx="0.00011352" ixy="2.399e-07" ixz="-1.286e-05" iyy="9.337e-05" iyz="9.357e-07" izz="4.6296e-05"/>
    </inertial>
    <!-- shank (Webots) -->
    <visual>
      <origin xyz="-0.001 0.0 -0.058" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.041 0.064 0.034"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="-0.001 0.0 -0.058" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.041 0.064 0.034"/></geometry>
    </collision>
    <!-- knee servo (Webots) -->
    <visual>
      <origin xyz="0.016 0.0 -0.02" rpy="0.0 0.04 0.0"/>
      <geometry><box size="0.027 0.062 0.073"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="0.016 0.0 -0.02" rpy="0.0 0.04 0.0"/>
      <geometry><box size="0.027 0.062 0.073"/></geometry>
    </collision>
  </link>
  <link name="r_ank_pitch_link">
    <inertial>
      <origin xyz="-0.018536 0.000214 0.013873" rpy="0 0 0"/>
      <mass value="0.167108"/>
      <inertia ixx="4.1871e-05" ixy="3.932e-07" ixz="7.077e-06" iyy="0.00012079" iyz="7.978e-07" izz="0.00010885"/>
    </inertial>
    <!-- ankle servo block (Webots) -->
    <visual>
      <origin xyz="-0.0205 0.0 0.01" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.083 0.036 0.045"/></geometry>
      <material name="servo"/>
    </visual>
    <collision>
      <origin xyz="-0.0205 0.0 0.01" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.083 0.036 0.045"/></geometry>
    </collision>
  </link>
  <link name="r_ank_roll_link">
    <inertial>
      <origin xyz="-0.000503 -0.009506 -0.025995" rpy="0 0 0"/>
      <mass value="0.0794462"/>
      <inertia ixx="3.5841e-05" ixy="-2.187e-07" ixz="9.762e-07" iyy="6.8326e-05" iyz="-2.533e-06" izz="8.7891e-05"/>
    </inertial>
    <!-- foot plate: sole plane 0.0335 below the ankle axis -->
    <visual>
      <origin xyz="-0.001 -0.011 -0.027" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.105 0.066 0.013"/></geometry>
      <material name="foot"/>
    </visual>
    <collision>
      <origin xyz="-0.001 -0.011 -0.027" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.105 0.066 0.013"/></geometry>
    </collision>
  </link>
  <link name="l_sole"/>
  <link name="r_sole"/>

  <!-- ID 1, FW limits (deg): none: ±180 -->
  <joint name="r_sho_pitch" type="revolute">
    <parent link="body_link"/>
    <child link="r_sho_pitch_link"/>
    <origin xyz="0.0 -0.0575 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 2, FW limits (deg): none: ±180 -->
  <joint name="l_sho_pitch" type="revolute">
    <parent link="body_link"/>
    <child link="l_sho_pitch_link"/>
    <origin xyz="0.0 0.0575 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 3, FW limits (deg): -75 … 135 -->
  <joint name="r_sho_roll" type="revolute">
    <parent link="r_sho_pitch_link"/>
    <child link="r_sho_roll_link"/>
    <origin xyz="0.0 -0.0245 -0.016" rpy="-0.7853981633974483 0.0 0.0"/>
    <axis xyz="-1.0 0.0 0.0"/>
    <limit lower="-1.3089969389957472" upper="2.356194490192345" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 4, FW limits (deg): -135 … 75 -->
  <joint name="l_sho_roll" type="revolute">
    <parent link="l_sho_pitch_link"/>
    <child link="l_sho_roll_link"/>
    <origin xyz="0.0 0.0245 -0.016" rpy="0.7853981633974483 0.0 0.0"/>
    <axis xyz="-1.0 0.0 0.0"/>
    <limit lower="-2.356194490192345" upper="1.3089969389957472" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 5, FW limits (deg): -95 … 70 -->
  <joint name="r_el" type="revolute">
    <parent link="r_sho_roll_link"/>
    <child link="r_el_link"/>
    <origin xyz="0.016 0.0 -0.06" rpy="0.0 -1.5707963267948966 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-1.6580627893946132" upper="1.2217304763960306" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 6, FW limits (deg): -70 … 95 -->
  <joint name="l_el" type="revolute">
    <parent link="l_sho_roll_link"/>
    <child link="l_el_link"/>
    <origin xyz="0.016 0.0 -0.06" rpy="0.0 -1.5707963267948966 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-1.2217304763960306" upper="1.6580627893946132" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 7, FW limits (deg): -123 … 53 -->
  <joint name="r_hip_yaw" type="revolute">
    <parent link="body_link"/>
    <child link="r_hip_yaw_link"/>
    <origin xyz="-0.005 -0.037 -0.0907" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 -1.0"/>
    <limit lower="-2.1467549799530254" upper="0.9250245035569946" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 8, FW limits (deg): -53 … 123 -->
  <joint name="l_hip_yaw" type="revolute">
    <parent link="body_link"/>
    <child link="l_hip_yaw_link"/>
    <origin xyz="-0.005 0.037 -0.0907" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 -1.0"/>
    <limit lower="-0.9250245035569946" upper="2.1467549799530254" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 9, FW limits (deg): -45 … 59 -->
  <joint name="r_hip_roll" type="revolute">
    <parent link="r_hip_yaw_link"/>
    <child link="r_hip_roll_link"/>
    <origin xyz="0.0 0.0 -0.0315" rpy="0.0 0.0 0.0"/>
    <axis xyz="-1.0 0.0 0.0"/>
    <limit lower="-0.7853981633974483" upper="1.0297442586766545" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 10, FW limits (deg): -59 … 45 -->
  <joint name="l_hip_roll" type="revolute">
    <parent link="l_hip_yaw_link"/>
    <child link="l_hip_roll_link"/>
    <origin xyz="0.0 0.0 -0.0315" rpy="0.0 0.0 0.0"/>
    <axis xyz="-1.0 0.0 0.0"/>
    <limit lower="-1.0297442586766545" upper="0.7853981633974483" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 11, FW limits (deg): -100 … 29 -->
  <joint name="r_hip_pitch" type="revolute">
    <parent link="r_hip_roll_link"/>
    <child link="r_hip_pitch_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-1.7453292519943295" upper="0.5061454830783556" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 12, FW limits (deg): -29 … 100 -->
  <joint name="l_hip_pitch" type="revolute">
    <parent link="l_hip_roll_link"/>
    <child link="l_hip_pitch_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-0.5061454830783556" upper="1.7453292519943295" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 13, FW limits (deg): -6 … 130 -->
  <joint name="r_knee" type="revolute">
    <parent link="r_hip_pitch_link"/>
    <child link="r_knee_link"/>
    <origin xyz="0.0 0.0 -0.093" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-0.10471975511965978" upper="2.2689280275926285" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 14, FW limits (deg): -130 … 6 -->
  <joint name="l_knee" type="revolute">
    <parent link="l_hip_pitch_link"/>
    <child link="l_knee_link"/>
    <origin xyz="0.0 0.0 -0.093" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-2.2689280275926285" upper="0.10471975511965978" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 15, FW limits (deg): -72 … 80 -->
  <joint name="r_ank_pitch" type="revolute">
    <parent link="r_knee_link"/>
    <child link="r_ank_pitch_link"/>
    <origin xyz="0.0 0.0 -0.093" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-1.2566370614359172" upper="1.3962634015954636" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 16, FW limits (deg): -80 … 72 -->
  <joint name="l_ank_pitch" type="revolute">
    <parent link="l_knee_link"/>
    <child link="l_ank_pitch_link"/>
    <origin xyz="0.0 0.0 -0.093" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-1.3962634015954636" upper="1.2566370614359172" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 17, FW limits (deg): -44 … 63 -->
  <joint name="r_ank_roll" type="revolute">
    <parent link="r_ank_pitch_link"/>
    <child link="r_ank_roll_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-0.767944870877505" upper="1.0995574287564276" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 18, FW limits (deg): -63 … 44 -->
  <joint name="l_ank_roll" type="revolute">
    <parent link="l_ank_pitch_link"/>
    <child link="l_ank_roll_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-1.0995574287564276" upper="0.767944870877505" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 19, FW limits (deg): -90 … 90 -->
  <joint name="head_pan" type="revolute">
    <parent link="body_link"/>
    <child link="head_pan_link"/>
    <origin xyz="0.0 0.0 0.0205" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- ID 20, FW limits (deg): -25 … 55 -->
  <joint name="head_tilt" type="revolute">
    <parent link="head_pan_link"/>
    <child link="head_tilt_link"/>
    <origin xyz="0.0 0.0 0.03" rpy="0.0 0.5759586531581288 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-0.4363323129985824" upper="0.9599310885968813" effort="2.5" velocity="5.65"/>
  </joint>
  <!-- Foot frames (SPEC §2): origin at the ankle axis projected onto the sole, axes as the foot. -->
  <joint name="l_sole_joint" type="fixed">
    <parent link="l_ank_roll_link"/>
    <child link="l_sole"/>
    <origin xyz="0 0 -0.0335" rpy="0 0 0"/>
  </joint>
  <joint name="r_sole_joint" type="fixed">
    <parent link="r_ank_roll_link"/>
    <child link="r_sole"/>
    <origin xyz="0 0 -0.0335" rpy="0 0 0"/>
  </joint>
</robot>
