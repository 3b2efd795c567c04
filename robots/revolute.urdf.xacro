<?xml version="1.0"?>
<!--
  Planar biped with single-axis (revolute) knees, seed section II, last paragraph:
  same segments as the four-bar robot, with shins of 0.501 m and thighs of 8.1 kg so that the
  legs are as long and as heavy as the four-bar legs.

  The knee axis may move in the sagittal plane (issue 21, the single-axis design space):
  knee_axis_x, knee_axis_z place it relative to the nominal knee point K_s of the straight leg
  (shin_length above the foot, thigh_length below the hip). The knee_point frame stays at K_s on
  the shin and the foot stays shin_length below it, so the straight leg keeps its length and the
  hip its height; the thigh reaches from the hip to the axis and the shin from the axis to the
  foot. The segments' masses, centres of mass (given from the hip and from K_s, so they stay in
  place in the standing leg whatever the axis) and inertias are arguments too: their defaults
  keep the seed's segments, the mass law of bipedknee.model.knee_axis.AxisMassLaw ("keep");
  its "length" law passes other values. Zero offsets render this file's default URDF
  (robots/urdf/revolute.urdf) byte for byte.

  Tree: trunk (hip at its origin) -> {left,right}_hip -> thigh -> {left,right}_knee -> shin -> foot.
  Generate:  xacro revolute.urdf.xacro -o urdf/revolute.urdf   (or bipedknee.generate_urdf)
-->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="biped_revolute">
  <xacro:include filename="common.xacro"/>

  <xacro:arg name="shin_length" default="0.501"/>   <!-- l1 = l4, foot to knee point K_s [m] -->
  <xacro:arg name="thigh_mass" default="8.1"/>      <!-- m2 = m3 [kg] -->
  <xacro:arg name="knee_axis_x" default="0"/>       <!-- knee axis forward of K_s, leg straight [m] -->
  <xacro:arg name="knee_axis_z" default="0"/>       <!-- knee axis above K_s, leg straight [m] -->
  <xacro:arg name="thigh_com" default="0.215"/>     <!-- s2, hip down to the thigh CoM [m] -->
  <xacro:arg name="shin_com" default="0.215"/>      <!-- s1, K_s down to the shin CoM [m] -->
  <xacro:arg name="shin_mass" default="3.48"/>      <!-- m1 = m4 [kg] -->
  <xacro:arg name="thigh_inertia" default="0.145"/> <!-- I2 about the thigh CoM [kg m^2] -->
  <xacro:arg name="shin_inertia" default="0.058"/>  <!-- I1 about the shin CoM [kg m^2] -->
  <xacro:arg name="knee_lower" default="-1.5"/>     <!-- knee stop, flexion [rad] -->
  <xacro:arg name="knee_upper" default="0.0"/>      <!-- knee stop, extension [rad] -->

  <xacro:property name="shin_length" value="$(arg shin_length)"/>
  <xacro:property name="thigh_mass" value="$(arg thigh_mass)"/>
  <xacro:property name="axis_x" value="$(arg knee_axis_x)"/>
  <xacro:property name="axis_z" value="$(arg knee_axis_z)"/>
  <xacro:property name="thigh_s" value="$(arg thigh_com)"/>
  <xacro:property name="shin_s" value="$(arg shin_com)"/>
  <xacro:property name="shin_m" value="$(arg shin_mass)"/>
  <xacro:property name="thigh_i" value="$(arg thigh_inertia)"/>
  <xacro:property name="shin_i" value="$(arg shin_inertia)"/>
  <!-- the segments along the straight leg: hip to axis, axis to foot [m] -->
  <xacro:property name="thigh_span" value="${thigh_length - axis_z}"/>
  <xacro:property name="shin_span" value="${shin_length + axis_z}"/>
  <!-- offsets in the shin frame (origin on the axis) of the points that stay in place; a zero of
       either sign is written 0, so that zero offsets give the default URDF's text -->
  <xacro:property name="back_x" value="${-axis_x or 0}"/>
  <xacro:property name="back_z" value="${-axis_z or 0}"/>
  <!-- bipedknee refuses to load a description that carries a <bipedknee_error> element -->
  <xacro:if value="${not (thigh_span &gt; 0 and shin_span &gt; 0)}">
    <bipedknee_error message="single-axis knee: the axis at knee_axis_z=${axis_z} m leaves no thigh (hip to axis ${thigh_span} m) or no shin (axis to foot ${shin_span} m); both must be positive"/>
  </xacro:if>
  <xacro:if value="${not (thigh_mass &gt; 0 and shin_m &gt; 0 and thigh_i &gt; 0 and shin_i &gt; 0)}">
    <bipedknee_error message="single-axis knee: masses (thigh_mass=${thigh_mass}, shin_mass=${shin_m} kg) and inertias (thigh_inertia=${thigh_i}, shin_inertia=${shin_i} kg m^2) must be positive"/>
  </xacro:if>

  <xacro:macro name="revolute_leg" params="side y material">
    <xacro:planar_revolute name="${side}_hip" parent="trunk" child="${side}_thigh" z="0"
                           lower="${hip_lower}" upper="${hip_upper}"/>
    <xacro:planar_link name="${side}_thigh" mass="${thigh_mass}" com_z="${-thigh_s}"
                       inertia="${thigh_i}" z_low="${-thigh_span}" z_high="0" y="${y}"
                       material="${material}"/>
    <xacro:planar_revolute name="${side}_knee" parent="${side}_thigh" child="${side}_shin"
                           x="${axis_x or 0}" z="${-thigh_span}" lower="$(arg knee_lower)"
                           upper="$(arg knee_upper)"/>
    <xacro:planar_link name="${side}_shin" mass="${shin_m}" com_x="${back_x}"
                       com_z="${-shin_s + back_z}" inertia="${shin_i}" z_low="${-shin_span}"
                       z_high="0" box_x="${back_x}" y="${y}" width="0.05" material="${material}"/>
    <xacro:point_frame name="${side}_knee_point" parent="${side}_shin" x="${back_x}" y="${y}"
                       z="${back_z}" radius="0.035"/>
    <xacro:point_frame name="${side}_foot" parent="${side}_shin" x="${back_x}" y="${y}"
                       z="${-shin_span}" radius="0.03" material="${material}"/>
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
