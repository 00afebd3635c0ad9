<?xml version="1.0"?>
<!-- planar_2r: a planar 2R arm moving in the world xy plane (joint axes = z),
     box links, for C-space pictures and grid search (manipplan/planning/grid.py). -->
<robot name="planar_2r">
  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.06"/>
      <geometry><box size="0.12 0.12 0.06"/></geometry>
      <material name="base_mat"><color rgba="0.3 0.3 0.3 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 -0.06"/>
      <geometry><box size="0.12 0.12 0.06"/></geometry>
    </collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.000417" ixy="0" ixz="0" iyy="0.021" iyz="0" izz="0.021"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0"/>
      <geometry><box size="0.5 0.05 0.05"/></geometry>
      <material name="link1_mat"><color rgba="0.85 0.45 0.15 1"/></material>
    </visual>
    <collision>
      <origin xyz="0.25 0 0"/>
      <geometry><box size="0.5 0.05 0.05"/></geometry>
    </collision>
  </link>
  <joint name="joint1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="20" velocity="2.0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.2 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.000213" ixy="0" ixz="0" iyy="0.0108" iyz="0" izz="0.0108"/>
    </inertial>
    <visual>
      <origin xyz="0.2 0 0"/>
      <geometry><box size="0.4 0.04 0.04"/></geometry>
      <material name="link2_mat"><color rgba="0.2 0.5 0.85 1"/></material>
    </visual>
    <collision>
      <origin xyz="0.2 0 0"/>
      <geometry><box size="0.4 0.04 0.04"/></geometry>
    </collision>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="20" velocity="2.0"/>
  </joint>
  <link name="tool"/>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.4 0 0"/>
  </joint>
</robot>
