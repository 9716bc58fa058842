<?xml version="1.0"?>
<!--
  The two-link planar arm of the paper (section IV), built so that Pinocchio's CRBA / RNEA
  reproduce the paper's closed-form M(q), V(q, dq) and G(q) exactly, with g = 9.8 m/s^2.

  Conventions: the arm swings in the x-z plane about +y axes; q = 0 hangs straight down
  (links along -z), so the potential is -m g l cos(q) and G = m g l sin(q), as printed.

  Paper constants (g = 9.8):
    h  = m2 l1 lc2        = 0.51    (the cos(q2) coefficient of M12, half that of M11)
    b  = m2 lc2           = 0.63    (6.174 / 9.8)
    a  = m1 lc1 + m2 l1   = 7.6     (74.48 / 9.8)
  A bare rigid chain forces M12 - M22 = h cos(q2); the paper's constants differ by
  0.76 - 0.62 = 0.14. The extra term comes from a geared rotor carried by link 1 on the
  joint-1 axis, driven from joint 2 at ratio r (joint "rotor_joint", a <mimic> of joint2):
  its kinetic energy 1/2 Ir (dq1 + r dq2)^2 adds Ir to M11, Ir r to M12 and Ir r^2 to M22,
  and nothing to V or G (axisymmetric, on a fixed axis). With r = 0.5 and Ir = 0.56:
    Ir r (1 - r) = 0.14.
  Numbers chosen (every other one follows):
    lc2 = 0.5           -> m2 = b / lc2 = 1.26 kg,  l1 = h / b = 17/21 = 0.8095238095238095 m
    I2  = M22 - Ir r^2 - m2 lc2^2 = 0.62 - 0.14 - 0.315 = 0.165 kg m^2       (link 2, about y)
    lc1 = 0.8           -> m1 = (a - m2 l1) / lc1 = (7.6 - 1.02) / 0.8 = 8.225 kg
    I1  = M11(const) - Ir - (I2 + m2 lc2^2) - m2 l1^2 - m1 lc1^2
        = 8.77 - 0.56 - 0.48 - 0.8257142857142857 - 5.264 = 1.6402857142857143 kg m^2
  Check: M11 = 8.77 + 2 h cos(q2) = 8.77 + 1.02 cos(q2); M12 = 0.48 + 0.28 + h cos(q2) = 0.76 + 0.51 cos(q2);
         M22 = 0.48 + 0.14 = 0.62.
  The rotor's mass (4 kg) sits on the joint-1 axis, so it changes neither M nor G.
  Joint <dynamics>: damping = the paper's viscous sigma1 = (1, 1) N m s/rad and
  friction = the paper's Coulomb Fc = (5, 1) N m, read by pidrobust's static friction model.
-->
<robot name="paper_two_link">
  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><box size="0.3 0.3 0.16"/></geometry>
      <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="10"/>
    <dynamics damping="1" friction="5"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0 0 -0.8" rpy="0 0 0"/>
      <mass value="8.225"/>
      <inertia ixx="1.6402857142857143" ixy="0" ixz="0"
               iyy="1.6402857142857143" iyz="0" izz="0.05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.40476190476190477" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.8095238095238095"/></geometry>
      <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 -0.8095238095238095" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.07" length="0.12"/></geometry>
      <material name="dark"><color rgba="0.2 0.2 0.2 1"/></material>
    </visual>
  </link>

  <joint name="rotor_joint" type="revolute">
    <parent link="link1"/>
    <child link="rotor"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="10"/>
    <mimic joint="joint2" multiplier="0.5" offset="0"/>
  </joint>

  <link name="rotor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.3" ixy="0" ixz="0" iyy="0.56" iyz="0" izz="0.3"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.12 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.2" length="0.04"/></geometry>
      <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 -0.12 -0.12" rpy="0 0 0"/>
      <geometry><box size="0.03 0.045 0.03"/></geometry>
      <material name="dark"><color rgba="0.2 0.2 0.2 1"/></material>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 -0.8095238095238095" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="10"/>
    <dynamics damping="1" friction="1"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <mass value="1.26"/>
      <inertia ixx="0.165" ixy="0" ixz="0" iyy="0.165" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="1.0"/></geometry>
      <material name="green"><color rgba="0.2 0.7 0.3 1"/></material>
    </visual>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0 0 -1.0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
