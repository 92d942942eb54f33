<?xml version="1.0"?>
<!-- camtrack test data: a made-up 6R arm with general (non-coordinate, one
     unnormalised) axes, non-zero rpy everywhere (one at pitch = pi/2), fixed
     joints before, between and after the revolute joints, and branches that
     are not on the chain (a prismatic slider, a continuous sensor turret, a
     mimic finger, a second root-side frame).  tests/test_urdf.cpp has the same
     numbers in a table and checks FK against a plain product of transforms. -->
<robot name="general_axes">
  <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
  <link name="world"/>
  <link name="base_link">
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0.05"/>
      <mass value="3.5"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://camtrack_test/meshes/base_link.stl" scale="0.001 0.001 0.001"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.05" length="0.2"/>
      </geometry>
    </collision>
  </link>
  <link name="link_1">
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0.05"/>
      <mass value="3.5"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://camtrack_test/meshes/link_1.stl" scale="0.001 0.001 0.001"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.05" length="0.2"/>
      </geometry>
    </collision>
  </link>
  <link name="link_1a">
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0.05"/>
      <mass value="3.5"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://camtrack_test/meshes/link_1a.stl" scale="0.001 0.001 0.001"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.05" length="0.2"/>
      </geometry>
    </collision>
  </link>
  <link name="link_2">
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0.05"/>
      <mass value="3.5"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://camtrack_test/meshes/link_2.stl" scale="0.001 0.001 0.001"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.05" length="0.2"/>
      </geometry>
    </collision>
  </link>
  <link name="link_3">
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0.05"/>
      <mass value="3.5"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://camtrack_test/meshes/link_3.stl" scale="0.001 0.001 0.001"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.05" length="0.2"/>
      </geometry>
    </collision>
  </link>
  <link name="link_4">
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0.05"/>
      <mass value="3.5"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://camtrack_test/meshes/link_4.stl" scale="0.001 0.001 0.001"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.05" length="0.2"/>
      </geometry>
    </collision>
  </link>
  <link name="link_5">
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0.05"/>
      <mass value="3.5"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://camtrack_test/meshes/link_5.stl" scale="0.001 0.001 0.001"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.05" length="0.2"/>
      </geometry>
    </collision>
  </link>
  <link name="link_5a">
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0.05"/>
      <mass value="3.5"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://camtrack_test/meshes/link_5a.stl" scale="0.001 0.001 0.001"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.05" length="0.2"/>
      </geometry>
    </collision>
  </link>
  <link name="link_6">
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0.05"/>
      <mass value="3.5"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://camtrack_test/meshes/link_6.stl" scale="0.001 0.001 0.001"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.05" length="0.2"/>
      </geometry>
    </collision>
  </link>
  <link name="flange"/>
  <link name="tcp"/>
  <link name="base"/>
  <link name="slider"/>
  <link name="turret"/>
  <link name="finger"/>
  <joint name="world_to_base" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0.5 -0.2 0.1" rpy="0 0 0.7"/>
  </joint>
  <joint name="j1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.4" rpy="0.1 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="100" velocity="2"/>
  </joint>
  <joint name="j1_offset" type="fixed">
    <parent link="link_1"/>
    <child link="link_1a"/>
    <origin xyz="0.05 0.01 0.2" rpy="0.2 -0.3 0.4"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="link_1a"/>
    <child link="link_2"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
    <axis xyz="0.3 -0.5 0.81"/>
    <limit lower="-2" upper="1.5" effort="100" velocity="2.5"/>
  </joint>
  <joint name="j3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.6 0.02 -0.01" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.5" upper="2.5" effort="100" velocity="3"/>
  </joint>
  <joint name="j4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.1 0 0.55" rpy="0 -0.25 0.1"/>
    <axis xyz="1 1 0"/>
    <limit lower="-6" upper="6" effort="100" velocity="5"/>
    <dynamics damping="0.1" friction="0.2"/>
    <safety_controller soft_lower_limit="-5.9" soft_upper_limit="5.9" k_position="10" k_velocity="1"/>
  </joint>
  <joint name="j5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 0 0.12" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="100" velocity="5"/>
  </joint>
  <joint name="wrist_fixed" type="fixed">
    <parent link="link_5"/>
    <child link="link_5a"/>
    <origin xyz="0 0 0.01" rpy="3.14159 0.5 -2"/>
  </joint>
  <joint name="j6" type="revolute">
    <parent link="link_5a"/>
    <child link="link_6"/>
    <origin xyz="0.08 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6" upper="6" effort="100" velocity="7"/>
  </joint>
  <joint name="j6_flange" type="fixed">
    <parent link="link_6"/>
    <child link="flange"/>
    <origin xyz="0.02 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
  <joint name="flange_tcp" type="fixed">
    <parent link="flange"/>
    <child link="tcp"/>
    <origin xyz="0 0.01 0.05" rpy="0 0 0.3"/>
  </joint>
  <joint name="base_link-base" type="fixed">
    <parent link="base_link"/>
    <child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="slider_joint" type="prismatic">
    <parent link="link_3"/>
    <child link="slider"/>
    <origin xyz="0 0.1 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.2" effort="100" velocity="0.5"/>
  </joint>
  <joint name="turret_joint" type="continuous">
    <parent link="link_2"/>
    <child link="turret"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="1" velocity="1"/>
  </joint>
  <joint name="finger_joint" type="revolute">
    <parent link="flange"/>
    <child link="finger"/>
    <origin xyz="0 0 0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.5" effort="100" velocity="1"/>
    <mimic joint="j6" multiplier="0.5" offset="0"/>
  </joint>
  <transmission name="j1_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="j1"><hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface></joint>
    <actuator name="j1_motor"><mechanicalReduction>100</mechanicalReduction></actuator>
  </transmission>
  <gazebo reference="link_1"><material>Gazebo/Grey</material></gazebo>
</robot>
