<?xml version="1.0"?>
<!-- A small arm with a prismatic joint, for the export's schema test: a vertical linear axis
     (lift, prismatic along z, against gravity), then a shoulder about z and an elbow about y.
     Masses [kg], lengths [m], inertias [kg m^2] about each link's centre of mass. -->
<robot name="lift_arm">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.05"/><mass value="5.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <joint name="lift_joint" type="prismatic">
    <parent link="base_link"/><child link="carriage"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.5" effort="200" velocity="0.5"/>
  </joint>
  <link name="carriage">
    <inertial><origin xyz="0 0 0.05"/><mass value="3.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="shoulder_joint" type="revolute">
    <parent link="carriage"/><child link="upper_arm"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="60" velocity="2.0"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0.15 0 0"/><mass value="1.5"/>
      <inertia ixx="0.0012" ixy="0" ixz="0" iyy="0.0115" iyz="0" izz="0.0115"/></inertial>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="40" velocity="2.5"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0.125 0 0"/><mass value="1.0"/>
      <inertia ixx="0.0006" ixy="0" ixz="0" iyy="0.0053" iyz="0" izz="0.0053"/></inertial>
  </link>
</robot>
