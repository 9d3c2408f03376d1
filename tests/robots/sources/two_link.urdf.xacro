<?xml version="1.0"?>
<!-- two_link.urdf written with xacro: a property and a macro for the links. -->
<robot name="two_link" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="shoulder_height" value="0.3"/>
  <xacro:macro name="arm_link" params="name x y roll mass ixx ixy iyy izz">
    <link name="${name}">
      <inertial>
        <origin xyz="${x} ${y} ${0.02 if name == 'upper' else 0}" rpy="${roll} 0 0"/>
        <mass value="${mass}"/>
        <inertia ixx="${ixx}" ixy="${ixy}" ixz="0" iyy="${iyy}" iyz="0" izz="${izz}"/>
      </inertial>
    </link>
  </xacro:macro>
  <link name="base"/>
  <xacro:arm_link name="upper" x="0.1" y="0" roll="0" mass="1.5" ixx="0.01" ixy="0" iyy="0.02" izz="0.02"/>
  <xacro:arm_link name="fore" x="0.15" y="0.01" roll="0.3" mass="0.8" ixx="0.004" ixy="0.0001" iyy="0.01" izz="0.012"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="upper"/>
    <origin xyz="0 0 ${shoulder_height}" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="40" velocity="3"/>
    <dynamics damping="0.1" friction="0.2"/>
  </joint>
  <joint name="elbow" type="continuous">
    <parent link="upper"/>
    <child link="fore"/>
    <origin xyz="${shoulder_height} 0 0" rpy="0 0 0.2"/>
    <axis xyz="0 0 -1"/>
    <limit effort="20" velocity="4"/>
  </joint>
</robot>
