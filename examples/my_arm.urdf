<?xml version="1.0"?>
<!-- A small user arm for the README's "your own URDF" example: three revolute joints (shoulder
     about z, elbow and wrist about y), aluminium-tube-like links, effort and velocity limits.
     Masses [kg], lengths [m], inertias [kg m^2] about each link's centre of mass. -->
<robot name="my_arm">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.05"/><mass value="2.0"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.0025"/></inertial>
  </link>
  <joint name="shoulder_joint" type="revolute">
    <parent link="base_link"/><child link="upper_arm"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="60" velocity="2.0"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0 0 0.15"/><mass value="1.5"/>
      <inertia ixx="0.0115" ixy="0" ixz="0" iyy="0.0115" iyz="0" izz="0.0012"/></inertial>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="40" velocity="2.5"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0 0 0.125"/><mass value="1.0"/>
      <inertia ixx="0.0053" ixy="0" ixz="0" iyy="0.0053" iyz="0" izz="0.0006"/></inertial>
  </link>
  <joint name="wrist_joint" type="revolute">
    <parent link="forearm"/><child link="hand"/>
    <origin xyz="0 0 0.25"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="10" velocity="3.0"/>
  </joint>
  <link name="hand">
    <inertial><origin xyz="0 0 0.04"/><mass value="0.4"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0002"/></inertial>
  </link>
</robot>
