<?xml version="1.0"?>
<!--
  Shared properties and macros of the two planar bipeds of the seed study
  ("Study of different structures of the knee joint for a planar bipedal robot", section II).

  Conventions (fixed for every file of this folder):
  * the sagittal plane is x (forward) / z (up); every joint axis is -y, so a positive joint angle
    turns the child counterclockwise when the robot is seen with x to the right and z up;
  * every link frame has its z axis along the link's "upward" axis (from foot towards trunk), so
    the absolute angle of a link is the angle from the upward vertical to that axis;
  * all numbers carry their unit in the property name's comment; every number of the seed's
    section II is a property here (or an argument of the top-level files).
-->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">

  <!-- ===== Seed section II: segments shared by both robots ===== -->
  <xacro:property name="shin_mass" value="3.48"/>         <!-- m1 = m4 [kg] -->
  <xacro:property name="trunk_mass" value="43.35"/>       <!-- m5 [kg] -->
  <xacro:property name="thigh_length" value="0.497"/>     <!-- l2 = l3, hip to knee [m] -->
  <xacro:property name="trunk_length" value="0.625"/>     <!-- l5, hip to trunk top [m] -->
  <xacro:property name="shin_com" value="0.215"/>         <!-- s1 = s4, knee to shin CoM [m] -->
  <xacro:property name="thigh_com" value="0.215"/>        <!-- s2 = s3, hip to thigh CoM [m] -->
  <xacro:property name="trunk_com" value="0.386"/>        <!-- s5, hip to trunk CoM [m] -->
  <xacro:property name="shin_inertia" value="0.058"/>     <!-- I1 = I4 about the CoM [kg m^2] -->
  <xacro:property name="thigh_inertia" value="0.145"/>    <!-- I2 = I3 about the CoM [kg m^2] -->
  <xacro:property name="trunk_inertia" value="2.137"/>    <!-- I5 about the CoM [kg m^2] -->

  <!-- ===== Joint stops (not in the seed; documented defaults of this project) ===== -->
  <xacro:property name="hip_lower" value="${-pi}"/>       <!-- relative hip angle [rad] -->
  <xacro:property name="hip_upper" value="${pi}"/>        <!-- relative hip angle [rad] -->
  <xacro:property name="joint_effort" value="500.0"/>     <!-- URDF effort limit [N m] -->
  <xacro:property name="joint_velocity" value="20.0"/>    <!-- URDF velocity limit [rad/s] -->

  <!-- ===== Visual-only properties (no effect on the planar dynamics) ===== -->
  <xacro:property name="leg_offset" value="0.09"/>        <!-- lateral offset of each leg [m] -->
  <xacro:property name="trunk_width" value="0.30"/>       <!-- [m] -->
  <xacro:property name="link_depth" value="0.06"/>        <!-- x size of a limb box [m] -->

  <material name="trunk_blue"><color rgba="0.20 0.35 0.70 1"/></material>
  <material name="left_orange"><color rgba="0.90 0.50 0.10 1"/></material>
  <material name="right_green"><color rgba="0.20 0.65 0.30 1"/></material>
  <material name="bar_grey"><color rgba="0.25 0.25 0.25 1"/></material>
  <material name="pivot_red"><color rgba="0.80 0.10 0.10 1"/></material>

  <!--
    A link with a planar inertia and a box visual along its z axis.
    com_z: z of the centre of mass in the link frame [m]; com_x: its x [m];
    inertia: moment of inertia about the CoM around y [kg m^2] (the planar dynamics only uses Iyy;
    Ixx and Izz are set equal to it so that the 3D inertia is valid);
    z_low, z_high: extent of the box along z [m]; box_x: x of the box's axis [m]; width: box size
    along x and y [m].
  -->
  <xacro:macro name="planar_link" params="name mass com_x:=0 com_z inertia z_low z_high
                                          box_x:=0 width:=${link_depth} y:=0 material">
    <link name="${name}">
      <inertial>
        <origin xyz="${com_x} 0 ${com_z}" rpy="0 0 0"/>
        <mass value="${mass}"/>
        <inertia ixx="${inertia}" ixy="0" ixz="0" iyy="${inertia}" iyz="0" izz="${inertia}"/>
      </inertial>
      <visual name="${name}_body">
        <origin xyz="${box_x} ${y} ${(z_low + z_high) / 2}" rpy="0 0 0"/>
        <geometry><box size="${width} ${width} ${z_high - z_low}"/></geometry>
        <material name="${material}"/>
      </visual>
    </link>
  </xacro:macro>

  <!-- A sagittal revolute joint (axis -y) whose origin is (x, z) in the parent frame [m]. -->
  <xacro:macro name="planar_revolute" params="name parent child x:=0 z lower upper">
    <joint name="${name}" type="revolute">
      <parent link="${parent}"/>
      <child link="${child}"/>
      <origin xyz="${x} 0 ${z}" rpy="0 0 0"/>
      <axis xyz="0 -1 0"/>
      <limit lower="${lower}" upper="${upper}" effort="${joint_effort}" velocity="${joint_velocity}"/>
    </joint>
  </xacro:macro>

  <!-- A named point (massless link on a fixed joint), e.g. a foot or a pivot; y is visual only. -->
  <xacro:macro name="point_frame" params="name parent x:=0 y:=0 z radius:=0 material:=pivot_red">
    <link name="${name}">
      <xacro:if value="${radius > 0}">
        <visual name="${name}_marker">
          <origin xyz="0 ${y} 0" rpy="0 0 0"/>
          <geometry><sphere radius="${radius}"/></geometry>
          <material name="${material}"/>
        </visual>
      </xacro:if>
    </link>
    <joint name="${name}_fixed" type="fixed">
      <parent link="${parent}"/>
      <child link="${name}"/>
      <origin xyz="${x} 0 ${z}" rpy="0 0 0"/>
    </joint>
  </xacro:macro>

  <!-- Trunk with the hip frame at its origin and the trunk top as a named point. -->
  <xacro:macro name="trunk">
    <link name="trunk">
      <inertial>
        <origin xyz="0 0 ${trunk_com}" rpy="0 0 0"/>
        <mass value="${trunk_mass}"/>
        <inertia ixx="${trunk_inertia}" ixy="0" ixz="0" iyy="${trunk_inertia}" iyz="0"
                 izz="${trunk_inertia}"/>
      </inertial>
      <visual name="trunk_body">
        <origin xyz="0 0 ${trunk_length / 2}" rpy="0 0 0"/>
        <geometry><box size="0.12 ${trunk_width} ${trunk_length}"/></geometry>
        <material name="trunk_blue"/>
      </visual>
      <visual name="hip_axle">
        <origin xyz="0 0 0" rpy="${pi / 2} 0 0"/>
        <geometry><cylinder radius="0.03" length="${2 * leg_offset + 0.06}"/></geometry>
        <material name="bar_grey"/>
      </visual>
    </link>
    <xacro:point_frame name="hip" parent="trunk" z="0"/>
    <xacro:point_frame name="trunk_top" parent="trunk" z="${trunk_length}"/>
  </xacro:macro>
</robot>
