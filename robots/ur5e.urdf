<?xml version="1.0"?>
<!-- Universal Robots UR5e, mesh-free, written by robots/ur5e.py from the published
     DH, mass, centre-of-mass, torque and speed data; cylinder inertias (see there). -->
<robot name="ur5e">
  <link name="base_link"/>
  <link name="link1">
    <inertial><origin xyz="0 -0.00193 -0.02561"/><mass value="3.761"/>
      <inertia ixx="0.01544360625" iyy="0.01544360625" izz="0.0105778125" ixy="0" ixz="0" iyz="-2.979439371e-19"/></inertial>
  </link>
  <link name="link2">
    <inertial><origin xyz="-0.2125 0 -0.02464"/><mass value="8.058"/>
      <inertia ixx="0.0145044" iyy="0.1285418875" izz="0.1285418875" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="link3">
    <inertial><origin xyz="-0.2422 0 -0.1115"/><mass value="2.846"/>
      <inertia ixx="0.002881575" iyy="0.03788476617" izz="0.03788476617" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="link4">
    <inertial><origin xyz="0 -0.01634 0.1245"/><mass value="1.37"/>
      <inertia ixx="0.0023375625" iyy="0.0023375625" izz="0.001387125" ixy="0" ixz="0" iyz="-5.819751211e-20"/></inertial>
  </link>
  <link name="link5">
    <inertial><origin xyz="0 0.01634 0.0979"/><mass value="1.3"/>
      <inertia ixx="0.002218125" iyy="0.002218125" izz="0.00131625" ixy="0" ixz="0" iyz="5.52239166e-20"/></inertial>
  </link>
  <link name="link6">
    <inertial><origin xyz="0 0 0.098441"/><mass value="0.365"/>
      <inertia ixx="0.0002220416667" iyy="0.0002220416667" izz="0.000292" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="flange"/>
  <link name="tool0"/>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 -0 0.1625" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150" velocity="3.141592654"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 -0.138 8.450062914e-18" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150" velocity="3.141592654"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="-0.425 -0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592654" upper="3.141592654" effort="150" velocity="3.141592654"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="-0.3922 -0 -0.131" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28" velocity="3.141592654"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 -0 0.1263" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28" velocity="3.141592654"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0 0 0.0997" rpy="-1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28" velocity="3.141592654"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <parent link="link6"/><child link="flange"/>
    <origin xyz="0 0 0.0996" rpy="0 0 0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="flange"/><child link="tool0"/>
    <origin xyz="0 0 0.1"/>
  </joint>
</robot>
