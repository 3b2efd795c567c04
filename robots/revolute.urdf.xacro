<?xml version="1.0"?>
<!--
  Planar biped with single-axis (revolute) knees, seed section II, last paragraph:
  same segments as the four-bar robot, with shins of 0.501 m and thighs of 8.1 kg so that the
  legs are as long and as heavy as the four-bar legs.

  Tree: trunk (hip at its origin) -> {left,right}_hip -> thigh -> {left,right}_knee -> shin -> foot.
  Generate:  xacro revolute.urdf.xacro -o urdf/revolute.urdf   (or bipedknee.generate_urdf)
-->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="biped_revolute">
  <xacro:include filename="common.xacro"/>

  <xacro:arg name="shin_length" default="0.501"/>   <!-- l1 = l4, knee to foot [m] -->
  <xacro:arg name="thigh_mass" default="8.1"/>      <!-- m2 = m3 [kg] -->
  <xacro:arg name="knee_lower" default="-1.5"/>     <!-- knee stop, flexion [rad] -->
  <xacro:arg name="knee_upper" default="0.0"/>      <!-- knee stop, extension [rad] -->

  <xacro:property name="shin_length" value="$(arg shin_length)"/>
  <xacro:property name="thigh_mass" value="$(arg thigh_mass)"/>

  <xacro:macro name="revolute_leg" params="side y material">
    <xacro:planar_revolute name="${side}_hip" parent="trunk" child="${side}_thigh" z="0"
                           lower="${hip_lower}" upper="${hip_upper}"/>
    <xacro:planar_link name="${side}_thigh" mass="${thigh_mass}" com_z="${-thigh_com}"
                       inertia="${thigh_inertia}" z_low="${-thigh_length}" z_high="0" y="${y}"
                       material="${material}"/>
    <xacro:planar_revolute name="${side}_knee" parent="${side}_thigh" child="${side}_shin"
                           z="${-thigh_length}" lower="$(arg knee_lower)" upper="$(arg knee_upper)"/>
    <xacro:planar_link name="${side}_shin" mass="${shin_mass}" com_z="${-shin_com}"
                       inertia="${shin_inertia}" z_low="${-shin_length}" z_high="0" y="${y}"
                       width="0.05" material="${material}"/>
    <xacro:point_frame name="${side}_knee_point" parent="${side}_shin" y="${y}" z="0"
                       radius="0.035"/>
    <xacro:point_frame name="${side}_foot" parent="${side}_shin" y="${y}" z="${-shin_length}"
                       radius="0.03" material="${material}"/>
  </xacro:macro>

  <xacro:trunk/>
  <xacro:revolute_leg side="left" y="${leg_offset}" material="left_orange"/>
  <xacro:revolute_leg side="right" y="${-leg_offset}" material="right_green"/>

  <!-- bipedknee semantics: legs (seed leg 1 = left when left is the stance leg), knee actuators
       and knee stops on theta = q_shin - q_thigh. -->
  <bipedknee version="1" trunk="trunk" hip="hip" trunk_top="trunk_top">
    <leg side="left" thigh="left_thigh" shin="left_shin" foot="left_foot" knee_actuator="left_knee"
         knee_lower="$(arg knee_lower)" knee_upper="$(arg knee_upper)"/>
    <leg side="right" thigh="right_thigh" shin="right_shin" foot="right_foot"
         knee_actuator="right_knee" knee_lower="$(arg knee_lower)" knee_upper="$(arg knee_upper)"/>
  </bipedknee>
</robot>
