<?xml version="1.0"?>
<!-- modelac crawler: a low, flat four-legged crawler (DESIGN 2). Units: metres, kilograms, radians.
     Body 0.3 x 0.16 x 0.04 m, 1.0 kg. Each leg: hip (revolute about z, swings the
     leg forward/back), thigh 0.08 m horizontal and outward, knee (revolute about the leg-local x axis,
     rotating the shin outward and up lifts the foot), shin 0.06 m pointing down, foot sphere r 0.012 m
     on a fixed joint (the touch sensor link). Generated once by a script; edit by hand freely. -->
<robot name="modelac_crawler">
  <material name="body"><color rgba="0.85 0.45 0.15 1"/></material>
  <material name="leg"><color rgba="0.25 0.25 0.3 1"/></material>
  <material name="foot"><color rgba="0.1 0.6 0.2 1"/></material>
  <link name="body">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="2.266667e-03" ixy="0" ixz="0" iyy="7.633333e-03" iyz="0" izz="9.633333e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.3 0.16 0.04"/></geometry>
      <material name="body"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.3 0.16 0.04"/></geometry>
    </collision>
    <contact><lateral_friction value="0.6"/></contact>
  </link>
  <link name="fl_thigh">
    <inertial>
      <origin xyz="0 0.04 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="3.312500e-05" ixy="0" ixz="0" iyy="3.125000e-06" iyz="0" izz="3.400000e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0.04 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.08 0.015"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0.04 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.08 0.015"/></geometry>
    </collision>
  </link>
  <joint name="fl_hip" type="revolute">
    <parent link="body"/>
    <child link="fl_thigh"/>
    <origin xyz="0.12 0.08 0.01" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.2" upper="1.2" effort="5" velocity="10"/>
  </joint>
  <link name="fl_shin">
    <inertial>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="1.275000e-05" ixy="0" ixz="0" iyy="1.275000e-05" iyz="0" izz="1.500000e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.015 0.015 0.06"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.015 0.015 0.06"/></geometry>
    </collision>
  </link>
  <joint name="fl_knee" type="revolute">
    <parent link="fl_thigh"/>
    <child link="fl_shin"/>
    <origin xyz="0 0.08 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.6" upper="2.6" effort="5" velocity="10"/>
  </joint>
  <link name="fl_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="5.760000e-07" ixy="0" ixz="0" iyy="5.760000e-07" iyz="0" izz="5.760000e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="foot"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
    </collision>
    <contact><lateral_friction value="1.0"/></contact>
  </link>
  <joint name="fl_ankle" type="fixed">
    <parent link="fl_shin"/>
    <child link="fl_foot"/>
    <origin xyz="0 0 -0.06" rpy="0 0 0"/>
  </joint>
  <link name="fr_thigh">
    <inertial>
      <origin xyz="0 -0.04 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="3.312500e-05" ixy="0" ixz="0" iyy="3.125000e-06" iyz="0" izz="3.400000e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.04 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.08 0.015"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 -0.04 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.08 0.015"/></geometry>
    </collision>
  </link>
  <joint name="fr_hip" type="revolute">
    <parent link="body"/>
    <child link="fr_thigh"/>
    <origin xyz="0.12 -0.08 0.01" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.2" upper="1.2" effort="5" velocity="10"/>
  </joint>
  <link name="fr_shin">
    <inertial>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="1.275000e-05" ixy="0" ixz="0" iyy="1.275000e-05" iyz="0" izz="1.500000e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.015 0.015 0.06"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.015 0.015 0.06"/></geometry>
    </collision>
  </link>
  <joint name="fr_knee" type="revolute">
    <parent link="fr_thigh"/>
    <child link="fr_shin"/>
    <origin xyz="0 -0.08 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.6" upper="2.6" effort="5" velocity="10"/>
  </joint>
  <link name="fr_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="5.760000e-07" ixy="0" ixz="0" iyy="5.760000e-07" iyz="0" izz="5.760000e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="foot"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
    </collision>
    <contact><lateral_friction value="1.0"/></contact>
  </link>
  <joint name="fr_ankle" type="fixed">
    <parent link="fr_shin"/>
    <child link="fr_foot"/>
    <origin xyz="0 0 -0.06" rpy="0 0 0"/>
  </joint>
  <link name="bl_thigh">
    <inertial>
      <origin xyz="0 0.04 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="3.312500e-05" ixy="0" ixz="0" iyy="3.125000e-06" iyz="0" izz="3.400000e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0.04 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.08 0.015"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0.04 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.08 0.015"/></geometry>
    </collision>
  </link>
  <joint name="bl_hip" type="revolute">
    <parent link="body"/>
    <child link="bl_thigh"/>
    <origin xyz="-0.12 0.08 0.01" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.2" upper="1.2" effort="5" velocity="10"/>
  </joint>
  <link name="bl_shin">
    <inertial>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="1.275000e-05" ixy="0" ixz="0" iyy="1.275000e-05" iyz="0" izz="1.500000e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.015 0.015 0.06"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.015 0.015 0.06"/></geometry>
    </collision>
  </link>
  <joint name="bl_knee" type="revolute">
    <parent link="bl_thigh"/>
    <child link="bl_shin"/>
    <origin xyz="0 0.08 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.6" upper="2.6" effort="5" velocity="10"/>
  </joint>
  <link name="bl_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="5.760000e-07" ixy="0" ixz="0" iyy="5.760000e-07" iyz="0" izz="5.760000e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="foot"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
    </collision>
    <contact><lateral_friction value="1.0"/></contact>
  </link>
  <joint name="bl_ankle" type="fixed">
    <parent link="bl_shin"/>
    <child link="bl_foot"/>
    <origin xyz="0 0 -0.06" rpy="0 0 0"/>
  </joint>
  <link name="br_thigh">
    <inertial>
      <origin xyz="0 -0.04 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="3.312500e-05" ixy="0" ixz="0" iyy="3.125000e-06" iyz="0" izz="3.400000e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.04 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.08 0.015"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 -0.04 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.08 0.015"/></geometry>
    </collision>
  </link>
  <joint name="br_hip" type="revolute">
    <parent link="body"/>
    <child link="br_thigh"/>
    <origin xyz="-0.12 -0.08 0.01" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.2" upper="1.2" effort="5" velocity="10"/>
  </joint>
  <link name="br_shin">
    <inertial>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="1.275000e-05" ixy="0" ixz="0" iyy="1.275000e-05" iyz="0" izz="1.500000e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.015 0.015 0.06"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.015 0.015 0.06"/></geometry>
    </collision>
  </link>
  <joint name="br_knee" type="revolute">
    <parent link="br_thigh"/>
    <child link="br_shin"/>
    <origin xyz="0 -0.08 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.6" upper="2.6" effort="5" velocity="10"/>
  </joint>
  <link name="br_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="5.760000e-07" ixy="0" ixz="0" iyy="5.760000e-07" iyz="0" izz="5.760000e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="foot"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
    </collision>
    <contact><lateral_friction value="1.0"/></contact>
  </link>
  <joint name="br_ankle" type="fixed">
    <parent link="br_shin"/>
    <child link="br_foot"/>
    <origin xyz="0 0 -0.06" rpy="0 0 0"/>
  </joint>
</robot>
