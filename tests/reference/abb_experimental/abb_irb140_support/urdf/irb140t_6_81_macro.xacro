<?xml version="1.0"?>
<robot xmlns:xacro="http://ros.org/wiki/xacro" name="irb140t_6_81">
<xacro:macro name="abb_irb140t_6_81" params="prefix">
  <xacro:include filename="$(find abb_resources)/urdf/common_materials.xacro"/>
  <!-- link list -->
  <link name="${prefix}base_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140t_6_81/visual/base_link.stl"/>
      </geometry>
      <xacro:material_abb_orange/>
    </visual>
    <collision>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140t_6_81/collision/base_link.stl"/>
      </geometry>
      <xacro:material_abb_yellow/>
    </collision>
  </link>
  <link name="${prefix}link_1">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140t_6_81/visual/link_1.stl"/>
      </geometry>
      <xacro:material_abb_orange/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140t_6_81/collision/link_1.stl"/>
      </geometry>
      <xacro:material_abb_yellow/>
    </collision>
  </link>
  <link name="${prefix}link_2">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140t_6_81/visual/link_2.stl"/>
      </geometry>
      <xacro:material_abb_orange/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140t_6_81/collision/link_2.stl"/>
      </geometry>
      <xacro:material_abb_yellow/>
    </collision>
  </link>
  <link name="${prefix}link_3">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140t_6_81/visual/link_3.stl"/>
      </geometry>
      <xacro:material_abb_orange/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140t_6_81/collision/link_3.stl"/>
      </geometry>
      <xacro:material_abb_yellow/>
    </collision>
  </link>
  <link name="${prefix}link_4">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140t_6_81/visual/link_4.stl"/>
      </geometry>
      <xacro:material_abb_orange/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140t_6_81/collision/link_4.stl"/>
      </geometry>
      <xacro:material_abb_yellow/>
    </collision>
  </link>
  <link name="${prefix}link_5">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140t_6_81/visual/link_5.stl"/>
      </geometry>
      <xacro:material_abb_orange/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140t_6_81/collision/link_5.stl"/>
      </geometry>
      <xacro:material_abb_yellow/>
    </collision>
  </link>
  <link name="${prefix}link_6">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140t_6_81/visual/link_6.stl"/>
      </geometry>
      <xacro:material_abb_orange/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140t_6_81/collision/link_6.stl"/>
      </geometry>
      <xacro:material_abb_yellow/>
    </collision>
  </link>
  <!-- end of link list -->
  <!-- joint list -->
  <joint name="${prefix}joint_1" type="revolute">
    <origin xyz="0 0 0.104" rpy="0 0 0"/>
    <parent link="${prefix}base_link"/>
    <child link="${prefix}link_1"/>
    <axis xyz="0 0 1"/>
    <limit lower="${radians(-180)}" upper="${radians(180)}" effort="0" velocity="${radians(250)}"/>
  </joint>
  <joint name="${prefix}joint_2" type="revolute">
    <origin xyz="0.07 0 0.248" rpy="0 0 0"/>
    <parent link="${prefix}link_1"/>
    <child link="${prefix}link_2"/>
    <axis xyz="0 1 0"/>
    <limit lower="${radians(-90)}" upper="${radians(110)}" effort="0" velocity="${radians(250)}"/>
  </joint>
  <joint name="${prefix}joint_3" type="revolute">
    <origin xyz="0 0 0.360" rpy="0 0 0"/>
    <parent link="${prefix}link_2"/>
    <child link="${prefix}link_3"/>
    <axis xyz="0 1 0"/>
    <limit lower="${radians(-230)}" upper="${radians(50)}" effort="0" velocity="${radians(260)}"/>
  </joint>
  <joint name="${prefix}joint_4" type="revolute">
    <origin xyz="0.380 0 0" rpy="0 0 0"/>
    <parent link="${prefix}link_3"/>
    <child link="${prefix}link_4"/>
    <axis xyz="1 0 0"/>
    <limit lower="${radians(-200)}" upper="${radians(200)}" effort="0" velocity="${radians(360)}"/>
  </joint>
  <joint name="${prefix}joint_5" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="${prefix}link_4"/>
    <child link="${prefix}link_5"/>
    <axis xyz="0 1 0"/>
    <limit lower="${radians(-115)}" upper="${radians(115)}" effort="0" velocity="${radians(360)}"/>
  </joint>
  <joint name="${prefix}joint_6" type="revolute">
    <origin xyz="0.065 0 0" rpy="0 0 0"/>
    <parent link="${prefix}link_5"/>
    <child link="${prefix}link_6"/>
    <axis xyz="1 0 0"/>
    <limit lower="${radians(-400)}" upper="${radians(400)}" effort="0" velocity="${radians(450)}"/>
  </joint>
  <!-- end of joint list -->

  <!-- ROS-Industrial 'base' frame: base_link to ABB World Coordinates transform -->
  <link name="${prefix}base" />
  <joint name="${prefix}base_link-base" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="${prefix}base_link"/>
    <child link="${prefix}base"/>
  </joint>

  <!-- ROS-Industrial 'flange' frame: attachment point for EEF models -->
  <link name="${prefix}flange"/>
  <joint type="fixed" name="${prefix}joint_6-flange">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="${prefix}link_6"/>
    <child link="${prefix}flange"/>
  </joint>

  <!-- ROS-Industrial 'tool0' frame: all-zeros tool frame -->
  <link name="${prefix}tool0" />
  <joint name="${prefix}link_6-tool0" type="fixed">
    <origin xyz="0 0 0" rpy="0 ${radians(90)} 0" />
    <parent link="${prefix}flange" />
    <child link="${prefix}tool0" />
  </joint>
  </xacro:macro>
</robot>

