<?xml version="1.0"?>
<!--
  arm7: a generic 7-revolute-joint S-R-S arm written for drake_flowfield's
  "any arm" tests; it is not a model of any real robot. SI units.
  Layout: axes z y z y z y z (shoulder = J1..J3 meeting 0.30 m above the
  mount, elbow J4 0.45 m above the shoulder, wrist J5..J7 0.40 m above the
  elbow, flange 0.10 m past the wrist centre at q = 0, the arm straight up).
  A 0.10 m tool is welded to the flange; frame "tool_tip" is at its end, its
  +z axis along the tool. Each link is a uniform solid cylinder (inertia
  about its COM). Limits are round engineering values (see models/README.md):
  position +-2.9 / +-2.0 rad alternating, J7 +-3.0; velocity 1.5 .. 2.3 rad/s;
  effort 150, 150, 80, 80, 40, 20, 10 N m; viscous damping 0.5 .. 0.02
  N m s/rad; rotor inertias with gear ratios 160 / 100.
-->
<robot name="arm7" xmlns:drake="http://drake.mit.edu">
  <material name="arm7_orange"><color rgba="0.95 0.55 0.1 1"/></material>
  <link name="base">
    <inertial><origin xyz="0 0 0.075"/><mass value="5.0"/>
      <inertia ixx="0.0375" ixy="0" ixz="0" iyy="0.0375" iyz="0" izz="0.05625"/></inertial>
    <visual><origin xyz="0 0 0.075"/><geometry><cylinder radius="0.15" length="0.15"/></geometry><material name="arm7_orange"/></visual>
    <collision name="base_collision"><origin xyz="0 0 0.075"/><geometry><cylinder radius="0.15" length="0.15"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial><origin xyz="0 0 0.075"/><mass value="4.0"/>
      <inertia ixx="0.0124" ixy="0" ixz="0" iyy="0.0124" iyz="0" izz="0.0098"/></inertial>
    <visual><origin xyz="0 0 0.075"/><geometry><cylinder radius="0.07" length="0.15"/></geometry><material name="arm7_orange"/></visual>
    <collision name="link1_collision"><origin xyz="0 0 0.075"/><geometry><cylinder radius="0.07" length="0.15"/></geometry></collision>
  </link>
  <link name="link2">
    <inertial><origin xyz="0 0 0.1"/><mass value="3.6"/>
      <inertia ixx="0.0158025" ixy="0" ixz="0" iyy="0.0158025" iyz="0" izz="0.007605"/></inertial>
    <visual><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.065" length="0.2"/></geometry><material name="arm7_orange"/></visual>
    <collision name="link2_collision"><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.065" length="0.2"/></geometry></collision>
  </link>
  <link name="link3">
    <inertial><origin xyz="0 0 0.125"/><mass value="3.0"/>
      <inertia ixx="0.018325" ixy="0" ixz="0" iyy="0.018325" iyz="0" izz="0.0054"/></inertial>
    <visual><origin xyz="0 0 0.125"/><geometry><cylinder radius="0.06" length="0.25"/></geometry><material name="arm7_orange"/></visual>
    <collision name="link3_collision"><origin xyz="0 0 0.125"/><geometry><cylinder radius="0.06" length="0.25"/></geometry></collision>
  </link>
  <link name="link4">
    <inertial><origin xyz="0 0 0.1"/><mass value="2.6"/>
      <inertia ixx="0.0106329" ixy="0" ixz="0" iyy="0.0106329" iyz="0" izz="0.0039325"/></inertial>
    <visual><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.055" length="0.2"/></geometry><material name="arm7_orange"/></visual>
    <collision name="link4_collision"><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.055" length="0.2"/></geometry></collision>
  </link>
  <link name="link5">
    <inertial><origin xyz="0 0 0.1"/><mass value="1.9"/>
      <inertia ixx="0.00752083" ixy="0" ixz="0" iyy="0.00752083" iyz="0" izz="0.002375"/></inertial>
    <visual><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.05" length="0.2"/></geometry><material name="arm7_orange"/></visual>
    <collision name="link5_collision"><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.05" length="0.2"/></geometry></collision>
  </link>
  <link name="link6">
    <inertial><origin xyz="0 0 0.03"/><mass value="1.3"/>
      <inertia ixx="0.00104813" ixy="0" ixz="0" iyy="0.00104813" iyz="0" izz="0.00131625"/></inertial>
    <visual><origin xyz="0 0 0.03"/><geometry><cylinder radius="0.045" length="0.06"/></geometry><material name="arm7_orange"/></visual>
    <collision name="link6_collision"><origin xyz="0 0 0.03"/><geometry><cylinder radius="0.045" length="0.06"/></geometry></collision>
  </link>
  <link name="link7">
    <inertial><origin xyz="0 0 0.02"/><mass value="0.4"/>
      <inertia ixx="0.000213333" ixy="0" ixz="0" iyy="0.000213333" iyz="0" izz="0.00032"/></inertial>
    <visual><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.04" length="0.04"/></geometry><material name="arm7_orange"/></visual>
    <collision name="link7_collision"><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.04" length="0.04"/></geometry></collision>
  </link>
  <link name="tool">
    <inertial><origin xyz="0 0 0.05"/><mass value="0.05"/>
      <inertia ixx="4.25e-05" ixy="0" ixz="0" iyy="4.25e-05" iyz="0" izz="1.6e-06"/></inertial>
    <visual><origin xyz="0 0 0.046"/><geometry><cylinder radius="0.008" length="0.092"/></geometry><material name="arm7_orange"/></visual>
    <visual><origin xyz="0 0 0.095"/><geometry><sphere radius="0.005"/></geometry><material name="arm7_orange"/></visual>
    <collision name="tool_collision"><origin xyz="0 0 0.046"/><geometry><cylinder radius="0.008" length="0.092"/></geometry></collision>
    <collision name="tool_collision2"><origin xyz="0 0 0.095"/><geometry><sphere radius="0.005"/></geometry></collision>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" velocity="1.5" effort="150"/>
    <dynamics damping="0.5"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" velocity="1.5" effort="150"/>
    <dynamics damping="0.5"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" velocity="1.7" effort="80"/>
    <dynamics damping="0.3"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" velocity="1.7" effort="80"/>
    <dynamics damping="0.3"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" velocity="2.2" effort="40"/>
    <dynamics damping="0.1"/>
  </joint>
  <joint name="joint6" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" velocity="2.3" effort="20"/>
    <dynamics damping="0.05"/>
  </joint>
  <joint name="joint7" type="revolute">
    <parent link="link6"/><child link="link7"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" velocity="2.3" effort="10"/>
    <dynamics damping="0.02"/>
  </joint>
  <joint name="tool_mount" type="fixed">
    <parent link="link7"/><child link="tool"/><origin xyz="0 0 0.04" rpy="0 0 0"/>
  </joint>
  <frame name="tool_tip" link="tool" xyz="0 0 0.10" rpy="0 0 0"/>
  <transmission type="SimpleTransmission" name="joint1_trans">
    <actuator name="joint1_motor">
      <drake:rotor_inertia value="1.2e-05"/><drake:gear_ratio value="160"/>
    </actuator>
    <joint name="joint1"/><mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="joint2_trans">
    <actuator name="joint2_motor">
      <drake:rotor_inertia value="1.2e-05"/><drake:gear_ratio value="160"/>
    </actuator>
    <joint name="joint2"/><mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="joint3_trans">
    <actuator name="joint3_motor">
      <drake:rotor_inertia value="6e-06"/><drake:gear_ratio value="160"/>
    </actuator>
    <joint name="joint3"/><mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="joint4_trans">
    <actuator name="joint4_motor">
      <drake:rotor_inertia value="6e-06"/><drake:gear_ratio value="160"/>
    </actuator>
    <joint name="joint4"/><mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="joint5_trans">
    <actuator name="joint5_motor">
      <drake:rotor_inertia value="2e-06"/><drake:gear_ratio value="100"/>
    </actuator>
    <joint name="joint5"/><mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="joint6_trans">
    <actuator name="joint6_motor">
      <drake:rotor_inertia value="1e-06"/><drake:gear_ratio value="100"/>
    </actuator>
    <joint name="joint6"/><mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="joint7_trans">
    <actuator name="joint7_motor">
      <drake:rotor_inertia value="5e-07"/><drake:gear_ratio value="100"/>
    </actuator>
    <joint name="joint7"/><mechanicalReduction>1</mechanicalReduction>
  </transmission>
</robot>
