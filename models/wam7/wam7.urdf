<?xml version="1.0"?>
<!--
  Barrett WAM, 7 degrees of freedom (no hand), with a pen on the tool plate.
  Written for drake_flowfield from Barrett's public numbers (the sources are
  listed in models/README.md; "the sheet" below is that collection); no file
  of Barrett's or of any other model is copied. SI units throughout (m, kg, kg m^2, rad, N m, s).

  Kinematics: Barrett's standard (Spong) DH table (MAN Table 5 / libbarrett
  wam7w.conf), written with the sheet's section 1.3 recipe: joint i origin =
  (a_{i-1}, 0, d_{i-1}) with rpy (alpha_{i-1}, 0, 0), every axis = +z of the
  child link, so the URDF link i frame is DH frame i-1 rotated by theta_i.
    * base_link origin = the base mounting plane; the shoulder centre (DH
      frame 0, where the J1 and J2 axes meet) is 0.346 m above it.
    * Tool plate at d7 = 0.0609 m past the wrist centre (libbarrett HEAD and
      btclient; Barrett's manual prints 0.06, 0.9 mm shorter). Frame
      "tool_plate" sits there; its axes are DH frame 7 (alpha7 = 0).
    * A pen (link "pen", 0.12 m long, 0.020 kg) is welded to the tool plate
      along its +z axis; frame "pen_tip" is at the pen's end, axes = tool plate.

  Inertials: the sheet's recommended data set, libbarrett wam7w.conf "From
  inertial specifications Sept 2008" (sheet section 2.2 table (A), already in
  these URDF link frames; COM in the link frame, inertia about the COM with
  axes parallel to the link frame). Links 1..7 total 19.459 kg.
  base_link carries the AC02 base mass 9.97059584 kg with its COM 0.080 m
  above the mounting plane; Barrett does not state the frame of its base
  inertia, so the AC02 numbers are used as if about the COM in base_link
  axes. The base is welded to the world, so none of it enters the dynamics.

  Limits (one comment block per choice, see also models/README.md):
    * position: Barrett's mechanical stops (MAN Table 6 = libbarrett
      autotension.conf), with the J4 upper stop widened from 3.1 to pi so the
      folded home posture (J4 = 3.13 .. 3.14) is legal.
    * velocity: OpenRAVE wam7 maxvel (sheet 3.2); Barrett publishes no joint
      speed limits.
    * effort: continuous joint torques derived from Barrett's motor spec
      (max continuous motor torque x transmission, sheet 3.3):
      62.6, 84.2, 50.1, 26.8, 6.9, 6.9, 1.36 N m. The J2/J3 and J5/J6 pairs
      share their motors through differentials, so each value holds only when
      the paired joint carries no torque; they are the conservative choice.
      The gravity torques in the drawing postures are well below them (see
      models/README.md for the numbers).
  Rotor inertias: the reflected (joint-side) values of btclient rotorI
  (sheet 2.3), 0.201, 0.182, 0.067, 0.034, 0.0033224, 0.0033224,
  0.000466939 kg m^2, written as drake:rotor_inertia = reflected / N^2 with
  drake:gear_ratio = N (btclient N = 42, 28.25, 28.25, 18, 9.7, 9.7, 14.93),
  so Drake adds N^2 * rotor_inertia = the reflected value to the mass matrix
  diagonal. (Drake's actuation input is the joint torque; the gear ratio
  enters only the reflected inertia.)
  Damping: viscous, b_i = 4 s^-1 x reflected rotor inertia (rounded to two
  digits), i.e. a rotor-only decay time constant of 0.25 s. Barrett publishes
  no friction model; this stands in for the cable drive's dissipation so that
  a released arm in gravity compensation comes to rest, while staying small
  against the controller's own damping. Drake ignores the URDF friction
  attribute, so none is given.
  Geometry: simple cylinders, spheres and boxes (no meshes). AddArm() filters
  all collisions within the arm; the pen's tip is a 4 mm sphere whose front
  point is the pen_tip frame.
-->
<robot name="wam7" xmlns:drake="http://drake.mit.edu">

  <material name="wam_white"><color rgba="0.9 0.9 0.9 1"/></material>
  <material name="wam_grey"><color rgba="0.5 0.5 0.5 1"/></material>
  <material name="pen_blue"><color rgba="0.1 0.2 0.8 1"/></material>

  <!-- Base: AC02 mass; welded to the world by AddArm, so its inertia is inert. -->
  <link name="base_link">
    <inertial>
      <origin xyz="-0.02017671 0 0.07995294" rpy="0 0 0"/>
      <mass value="9.97059584"/>
      <inertia ixx="0.10916849" ixy="0.00640270" ixz="0.02557874"
               iyy="0.18294303" iyz="0.00161433" izz="0.11760385"/>
    </inertial>
    <visual>
      <origin xyz="-0.02 0 0.09" rpy="0 0 0"/>
      <geometry><box size="0.30 0.26 0.18"/></geometry>
      <material name="wam_grey"/>
    </visual>
    <collision name="base_link_collision">
      <origin xyz="-0.02 0 0.09" rpy="0 0 0"/>
      <geometry><box size="0.30 0.26 0.18"/></geometry>
    </collision>
  </link>

  <!-- L1: shoulder yaw (the large shoulder housing below the shoulder centre). -->
  <link name="shoulder_yaw_link">
    <inertial>
      <origin xyz="-0.00443 -0.00066 -0.12189" rpy="0 0 0"/>
      <mass value="10.7677"/>
      <inertia ixx="0.13488033" ixy="-0.00012485" ixz="0.00213041"
               iyy="0.09046330" iyz="-0.00068555" izz="0.11328369"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.10" length="0.16"/></geometry>
      <material name="wam_white"/>
    </visual>
    <collision name="shoulder_yaw_link_collision">
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.10" length="0.16"/></geometry>
    </collision>
  </link>

  <!-- L2: shoulder pitch. -->
  <link name="shoulder_pitch_link">
    <inertial>
      <origin xyz="-0.00237 -0.01542 0.03106" rpy="0 0 0"/>
      <mass value="3.8749"/>
      <inertia ixx="0.02140958" ixy="-0.00002461" ixz="0.00027172"
               iyy="0.01558906" iyz="0.00181920" izz="0.01377875"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.085"/></geometry>
      <material name="wam_white"/>
    </visual>
    <collision name="shoulder_pitch_link_collision">
      <geometry><sphere radius="0.085"/></geometry>
    </collision>
  </link>

  <!-- L3: upper arm (frame at the shoulder centre, +z along the upper arm). -->
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="0.00674 0.00003 0.34249" rpy="0 0 0"/>
      <mass value="1.8023"/>
      <inertia ixx="0.05911077" ixy="0.00000738" ixz="0.00249612"
               iyy="0.05927043" iyz="0.00001767" izz="0.00324550"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.31" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.40"/></geometry>
      <material name="wam_white"/>
    </visual>
    <collision name="upper_arm_link_collision">
      <origin xyz="0 0 0.31" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.40"/></geometry>
    </collision>
  </link>

  <!-- L4: forearm (frame at the elbow; the forearm runs along -y). -->
  <link name="forearm_link">
    <inertial>
      <origin xyz="-0.03947 -0.11928 0.00007" rpy="0 0 0"/>
      <mass value="2.17266212"/>
      <inertia ixx="0.01067491" ixy="0.00135557" ixz="0.00004503"
               iyy="0.00282036" iyz="0.00011002" izz="0.01058659"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="wam_white"/>
    </visual>
    <visual>
      <origin xyz="-0.045 -0.15 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.20"/></geometry>
      <material name="wam_white"/>
    </visual>
    <collision name="forearm_link_collision">
      <geometry><sphere radius="0.06"/></geometry>
    </collision>
    <collision name="forearm_link_collision2">
      <origin xyz="-0.045 -0.15 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.20"/></geometry>
    </collision>
  </link>

  <!-- L5: wrist yaw (frame at the elbow end of the forearm, +z along it;
       the wrist centre is at z = 0.30). -->
  <link name="wrist_yaw_link">
    <inertial>
      <origin xyz="0.00005 0.00148 0.27114" rpy="0 0 0"/>
      <mass value="0.35655692"/>
      <inertia ixx="0.00037112" ixy="-0.00000003" ixz="0.00000008"
               iyy="0.00038209" iyz="0.00001613" izz="0.00019434"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.26" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.04"/></geometry>
      <material name="wam_grey"/>
    </visual>
    <collision name="wrist_yaw_link_collision">
      <origin xyz="0 0 0.26" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.04"/></geometry>
    </collision>
  </link>

  <!-- L6: wrist pitch (frame at the wrist centre). -->
  <link name="wrist_pitch_link">
    <inertial>
      <origin xyz="-0.00006 -0.02419 -0.01686" rpy="0 0 0"/>
      <mass value="0.40915886"/>
      <inertia ixx="0.00054889" ixy="0.00000010" ixz="0.00000019"
               iyy="0.00045133" iyz="0.00004430" izz="0.00023846"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="wam_grey"/>
    </visual>
    <collision name="wrist_pitch_link_collision">
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
  </link>

  <!-- L7: palm (frame at the wrist centre, +z towards the tool plate). -->
  <link name="wrist_palm_link">
    <inertial>
      <origin xyz="0.00015 0.00007 0.05755" rpy="0 0 0"/>
      <mass value="0.07548270"/>
      <inertia ixx="0.00003911" ixy="0.00000019" ixz="0"
               iyy="0.00003877" iyz="0" izz="0.00007614"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.0218"/></geometry>
      <material name="wam_grey"/>
    </visual>
    <collision name="wrist_palm_link_collision">
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.0218"/></geometry>
    </collision>
  </link>

  <!-- Pen: a 0.12 m rod of 20 g on the tool plate, along the tool +z axis.
       Inertia of a solid rod (radius 6 mm) about its COM. -->
  <link name="pen">
    <inertial>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <mass value="0.020"/>
      <inertia ixx="2.418e-05" ixy="0" ixz="0" iyy="2.418e-05" iyz="0" izz="3.6e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.11"/></geometry>
      <material name="pen_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.116" rpy="0 0 0"/>
      <geometry><sphere radius="0.004"/></geometry>
      <material name="pen_blue"/>
    </visual>
    <collision name="pen_collision">
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.11"/></geometry>
    </collision>
    <collision name="pen_collision2">
      <origin xyz="0 0 0.116" rpy="0 0 0"/>
      <geometry><sphere radius="0.004"/></geometry>
    </collision>
  </link>

  <!-- Joints. Position limits: Barrett stops (MAN Table 6), J4 upper = pi.
       velocity: OpenRAVE maxvel. effort: continuous torque from the motor
       spec. damping: 4 s^-1 x reflected rotor inertia. -->
  <joint name="j1" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_yaw_link"/>
    <origin xyz="0 0 0.346" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" velocity="1.5708" effort="62.6"/>
    <dynamics damping="0.80"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="shoulder_yaw_link"/>
    <child link="shoulder_pitch_link"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" velocity="1.0472" effort="84.2"/>
    <dynamics damping="0.73"/>
  </joint>
  <joint name="j3" type="revolute">
    <parent link="shoulder_pitch_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" velocity="2.0944" effort="50.1"/>
    <dynamics damping="0.27"/>
  </joint>
  <joint name="j4" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0.045 0 0.55" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.9" upper="3.141592653589793" velocity="2.0944" effort="26.8"/>
    <dynamics damping="0.14"/>
  </joint>
  <joint name="j5" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_yaw_link"/>
    <origin xyz="-0.045 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.76" upper="1.24" velocity="4.1888" effort="6.9"/>
    <dynamics damping="0.013"/>
  </joint>
  <joint name="j6" type="revolute">
    <parent link="wrist_yaw_link"/>
    <child link="wrist_pitch_link"/>
    <origin xyz="0 0 0.30" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6" upper="1.6" velocity="4.1888" effort="6.9"/>
    <dynamics damping="0.013"/>
  </joint>
  <joint name="j7" type="revolute">
    <parent link="wrist_pitch_link"/>
    <child link="wrist_palm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" velocity="1.0472" effort="1.36"/>
    <dynamics damping="0.0019"/>
  </joint>
  <joint name="pen_mount" type="fixed">
    <parent link="wrist_palm_link"/>
    <child link="pen"/>
    <origin xyz="0 0 0.0609" rpy="0 0 0"/>
  </joint>

  <!-- Frames: the tool plate (d7 = 0.0609 m) and the pen tip (0.12 m further). -->
  <frame name="tool_plate" link="wrist_palm_link" xyz="0 0 0.0609" rpy="0 0 0"/>
  <frame name="pen_tip" link="pen" xyz="0 0 0.12" rpy="0 0 0"/>

  <!-- Transmissions: one actuator per joint. rotor_inertia = reflected / N^2. -->
  <transmission type="SimpleTransmission" name="j1_trans">
    <actuator name="j1_motor">
      <drake:rotor_inertia value="1.139455782e-04"/>
      <drake:gear_ratio value="42"/>
    </actuator>
    <joint name="j1"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="j2_trans">
    <actuator name="j2_motor">
      <drake:rotor_inertia value="2.280523142e-04"/>
      <drake:gear_ratio value="28.25"/>
    </actuator>
    <joint name="j2"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="j3_trans">
    <actuator name="j3_motor">
      <drake:rotor_inertia value="8.395332446e-05"/>
      <drake:gear_ratio value="28.25"/>
    </actuator>
    <joint name="j3"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="j4_trans">
    <actuator name="j4_motor">
      <drake:rotor_inertia value="1.049382716e-04"/>
      <drake:gear_ratio value="18"/>
    </actuator>
    <joint name="j4"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="j5_trans">
    <actuator name="j5_motor">
      <drake:rotor_inertia value="3.531087257e-05"/>
      <drake:gear_ratio value="9.7"/>
    </actuator>
    <joint name="j5"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="j6_trans">
    <actuator name="j6_motor">
      <drake:rotor_inertia value="3.531087257e-05"/>
      <drake:gear_ratio value="9.7"/>
    </actuator>
    <joint name="j6"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="j7_trans">
    <actuator name="j7_motor">
      <drake:rotor_inertia value="2.094790200e-06"/>
      <drake:gear_ratio value="14.93"/>
    </actuator>
    <joint name="j7"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
</robot>
