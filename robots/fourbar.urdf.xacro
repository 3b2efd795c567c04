<?xml version="1.0"?>
<!--
  Planar biped with four-bar (polycentric) knees, seed section II and Fig. 3 (lost; reconstructed,
  see README.md in this folder).

  Knee loop of one leg, pivots named as in robots/README.md:
    P1 = front shin pivot (bar d, lower end)   P2 = back shin pivot (bar b, lower end)
    P3 = thigh pivot of bar b (upper end)      P4 = thigh pivot of bar d (upper end, knee motor)
  Seed closure equations (section III-B-3) with fixed offset angles beta_a, beta_c:
    (P2 - P1) = -l_a (cos(q1 + beta_a), sin(q1 + beta_a))
    (P3 - P2) =  l_b (-sin q_g11, cos q_g11)
    (P4 - P3) =  l_c (cos(q2 + beta_c), sin(q2 + beta_c))
    (P1 - P4) = -l_d (-sin q_g12, cos q_g12)
  The tree is cut at P3: thigh -(bar_d_joint, actuated: alpha = q_g12 - q2)-> bar d -(shin_joint)-> shin
  -(bar_b_joint)-> bar b, and the
  <bipedknee><loop_closure> element declares that the tip of bar b and the thigh's P3 coincide in
  the sagittal plane. URDF parsers ignore the element; bipedknee reads it.

  Geometry at full extension (all links vertical) is computed below from the arguments: the shin's
  pivot segment is centred on the shin axis at the knee point K_s (l1 above the foot), the thigh's
  reference point K_t is l_e above K_s (so the extended leg is l1 + l_e + l2 long), and P3 is the
  intersection of the circles (P2, l_b) and (P1 - l_c e(beta_c), l_d) selected by knee_assembly.
  Alternatively the eight pivot arguments give P1..P4 themselves (any four-bar: the lengths and
  offsets follow, and knee_assembly must name the branch the pivots are on); bipedknee's
  KneeGeometry (bipedknee/model/knee_geometry.py) converts between the two.
-->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="biped_fourbar">
  <xacro:include filename="common.xacro"/>

  <!-- seed section II -->
  <xacro:arg name="shin_length" default="0.497"/>    <!-- l1 = l4, foot to knee point K_s [m] -->
  <xacro:arg name="thigh_mass" default="7.5"/>       <!-- m2 = m3 [kg] -->
  <xacro:arg name="l_a" default="0.0425"/>           <!-- shin pivot segment P1-P2 [m] -->
  <xacro:arg name="l_b" default="0.03"/>             <!-- bar b, P2-P3 [m] -->
  <xacro:arg name="l_c" default="0.025"/>            <!-- thigh pivot segment P3-P4 [m] -->
  <xacro:arg name="l_d" default="0.051"/>            <!-- bar d, P1-P4 [m] -->
  <xacro:arg name="l_e" default="0.004"/>            <!-- K_s to K_t at extension [m] -->
  <xacro:arg name="bar_b_mass" default="0.25"/>      <!-- m_b [kg] -->
  <xacro:arg name="bar_d_mass" default="0.35"/>      <!-- m_d [kg] -->
  <!-- reconstruction of the lost Fig. 3 (this project's choice, see README.md) -->
  <xacro:arg name="beta_a" default="0.0"/>           <!-- offset of l_a from the shin normal [rad] -->
  <xacro:arg name="beta_c" default="${pi}"/>         <!-- offset of l_c from the thigh normal [rad];
                                                          pi gives crossed bars -->
  <xacro:arg name="knee_assembly" default="1"/>      <!-- +1: P3 above the line of centres, -1 below -->
  <!-- a general four-bar by its pivots in the shin frame at full extension, from K_s, x forward,
       z along the shin (issue 14): all eight or none; nan = not given (then l_a..beta_c above
       place them); with them, l_a, l_b, l_c, l_d, beta_a, beta_c are not given -->
  <xacro:arg name="shin_pivot_d_x" default="nan"/>   <!-- P1 (shin end of bar d), x [m]; all 8 or none (nan) -->
  <xacro:arg name="shin_pivot_d_z" default="nan"/>   <!-- P1, z [m] -->
  <xacro:arg name="shin_pivot_b_x" default="nan"/>   <!-- P2 (shin end of bar b), x [m] -->
  <xacro:arg name="shin_pivot_b_z" default="nan"/>   <!-- P2, z [m] -->
  <xacro:arg name="thigh_pivot_b_x" default="nan"/>  <!-- P3 (thigh end of bar b), x [m] -->
  <xacro:arg name="thigh_pivot_b_z" default="nan"/>  <!-- P3, z [m] -->
  <xacro:arg name="thigh_pivot_d_x" default="nan"/>  <!-- P4 (thigh end of bar d, motor), x [m] -->
  <xacro:arg name="thigh_pivot_d_z" default="nan"/>  <!-- P4, z [m] -->
  <xacro:arg name="knee_lower" default="-1.5"/>      <!-- knee stop on theta1 = q1 - q2, flexion [rad] -->
  <xacro:arg name="knee_upper" default="0.0"/>       <!-- knee stop on theta1, extension [rad] -->

  <xacro:property name="shin_length" value="$(arg shin_length)"/>
  <xacro:property name="thigh_mass" value="$(arg thigh_mass)"/>
  <xacro:property name="arg_la" value="$(arg l_a)"/>
  <xacro:property name="arg_lb" value="$(arg l_b)"/>
  <xacro:property name="arg_lc" value="$(arg l_c)"/>
  <xacro:property name="arg_ld" value="$(arg l_d)"/>
  <xacro:property name="le" value="$(arg l_e)"/>
  <xacro:property name="mb" value="$(arg bar_b_mass)"/>
  <xacro:property name="md" value="$(arg bar_d_mass)"/>
  <xacro:property name="arg_ba" value="$(arg beta_a)"/>
  <xacro:property name="arg_bc" value="$(arg beta_c)"/>
  <xacro:property name="asm" value="$(arg knee_assembly)"/>
  <xacro:property name="g1x" value="$(arg shin_pivot_d_x)"/>
  <xacro:property name="g1z" value="$(arg shin_pivot_d_z)"/>
  <xacro:property name="g2x" value="$(arg shin_pivot_b_x)"/>
  <xacro:property name="g2z" value="$(arg shin_pivot_b_z)"/>
  <xacro:property name="g3x" value="$(arg thigh_pivot_b_x)"/>
  <xacro:property name="g3z" value="$(arg thigh_pivot_b_z)"/>
  <xacro:property name="g4x" value="$(arg thigh_pivot_d_x)"/>
  <xacro:property name="g4z" value="$(arg thigh_pivot_d_z)"/>
  <!-- how many pivot arguments are given (0: the lengths place the pivots; 8: the pivots do) -->
  <xacro:property name="n_pivots" value="${8 - (isnan(g1x) + isnan(g1z) + isnan(g2x) + isnan(g2z)
                                              + isnan(g3x) + isnan(g3z) + isnan(g4x) + isnan(g4z))}"/>
  <xacro:property name="by_pivots" value="${n_pivots == 8}"/>
  <xacro:if value="${0 &lt; n_pivots &lt; 8}">
    <bipedknee_error message="four-bar knee: ${n_pivots} of the 8 pivot arguments given (shin_pivot_d_x .. thigh_pivot_d_z); give all eight or none"/>
  </xacro:if>

  <!-- ===== extension geometry, K_s at the origin, x forward, z up [m] ===== -->
  <xacro:property name="p1x" value="${g1x if by_pivots else la / 2 * cos(ba)}"/>
  <xacro:property name="p1z" value="${g1z if by_pivots else la / 2 * sin(ba)}"/>
  <xacro:property name="p2x" value="${g2x if by_pivots else -p1x}"/>
  <xacro:property name="p2z" value="${g2z if by_pivots else -p1z}"/>
  <!-- lengths and offsets: the arguments, or what the pivots imply -->
  <xacro:property name="la" value="${hypot(p1x - p2x, p1z - p2z) if by_pivots else arg_la}"/>
  <xacro:property name="lb" value="${hypot(g3x - p2x, g3z - p2z) if by_pivots else arg_lb}"/>
  <xacro:property name="lc" value="${hypot(g4x - g3x, g4z - g3z) if by_pivots else arg_lc}"/>
  <xacro:property name="ld" value="${hypot(g4x - p1x, g4z - p1z) if by_pivots else arg_ld}"/>
  <xacro:property name="ba" value="${atan2(p1z - p2z, p1x - p2x) if by_pivots else arg_ba}"/>
  <xacro:property name="bc" value="${atan2(g4z - g3z, g4x - g3x) if by_pivots else arg_bc}"/>
  <!-- circle (P2, l_b) meets circle (C2 = P1 - l_c e(beta_c), l_d) -->
  <xacro:property name="c2x" value="${p1x - lc * cos(bc)}"/>
  <xacro:property name="c2z" value="${p1z - lc * sin(bc)}"/>
  <xacro:property name="dcx" value="${c2x - p2x}"/>
  <xacro:property name="dcz" value="${c2z - p2z}"/>
  <xacro:property name="dc" value="${sqrt(dcx * dcx + dcz * dcz)}"/>
  <xacro:property name="ca" value="${(lb * lb - ld * ld + dc * dc) / (2 * dc)}"/>
  <xacro:property name="h2" value="${lb * lb - ca * ca}"/>
  <!-- xacro has no error directive: the description reports the failure itself, and bipedknee
       refuses to load a description that carries a <bipedknee_error> element -->
  <xacro:if value="${not by_pivots and h2 &lt; 0}">
    <bipedknee_error message="four-bar knee (l_a=${la}, l_b=${lb}, l_c=${lc}, l_d=${ld} m, beta_a=${ba}, beta_c=${bc} rad) cannot assemble at extension: the circle centres P2 and P1 - l_c e(beta_c) are ${dc} m apart, outside [|l_d - l_b|, l_b + l_d] = [${fabs(ld - lb)}, ${lb + ld}] m"/>
  </xacro:if>
  <xacro:property name="ch" value="${sqrt(max(h2, 0.0))}"/>
  <xacro:property name="p3x" value="${g3x if by_pivots else p2x + ca * dcx / dc - asm * ch * dcz / dc}"/>
  <xacro:property name="p3z" value="${g3z if by_pivots else p2z + ca * dcz / dc + asm * ch * dcx / dc}"/>
  <xacro:property name="p4x" value="${g4x if by_pivots else p3x + lc * cos(bc)}"/>
  <xacro:property name="p4z" value="${g4z if by_pivots else p3z + lc * sin(bc)}"/>
  <!-- given pivots are on the branch sign((P3 - P2) x (P4 - P1)): it must be the declared one
       (zero: the bars are parallel at extension, where the two branches meet) -->
  <xacro:property name="bar_cross" value="${(p3x - p2x) * (p4z - p1z) - (p3z - p2z) * (p4x - p1x)}"/>
  <xacro:if value="${by_pivots and not bar_cross * asm &gt; 0}">
    <bipedknee_error message="four-bar knee: the pivots P1=(${p1x}, ${p1z}), P2=(${p2x}, ${p2z}), P3=(${p3x}, ${p3z}), P4=(${p4x}, ${p4z}) m assemble on the branch (P3 - P2) x (P4 - P1) = ${bar_cross} m^2, not on knee_assembly=${asm}"/>
  </xacro:if>
  <!-- absolute bar angles at extension (from the upward vertical, counterclockwise) [rad] -->
  <xacro:property name="qgb0" value="${atan2(-(p3x - p2x), p3z - p2z)}"/>
  <xacro:property name="qgd0" value="${atan2(-(p4x - p1x), p4z - p1z)}"/>
  <!-- hip above K_s [m] -->
  <xacro:property name="hipz" value="${le + thigh_length}"/>

  <xacro:macro name="fourbar_leg" params="side y material">
    <xacro:planar_revolute name="${side}_hip" parent="trunk" child="${side}_thigh" z="0"
                           lower="${hip_lower}" upper="${hip_upper}"/>
    <xacro:planar_link name="${side}_thigh" mass="${thigh_mass}" com_z="${-thigh_com}"
                       inertia="${thigh_inertia}" z_low="${-thigh_length}" z_high="0" y="${y}"
                       material="${material}"/>
    <xacro:point_frame name="${side}_thigh_pivot_b" parent="${side}_thigh" x="${p3x}" y="${y}"
                       z="${p3z - hipz}" radius="0.006"/>
    <xacro:point_frame name="${side}_thigh_pivot_d" parent="${side}_thigh" x="${p4x}" y="${y}"
                       z="${p4z - hipz}" radius="0.006"/>
    <xacro:point_frame name="${side}_thigh_end" parent="${side}_thigh" z="${-thigh_length}"/>

    <!-- bar d: actuated at the thigh (alpha = q_g12 - q2), frame origin at P4 -->
    <xacro:planar_revolute name="${side}_bar_d_joint" parent="${side}_thigh" child="${side}_bar_d"
                           x="${p4x}" z="${p4z - hipz}" lower="${-pi}" upper="${pi}"/>
    <xacro:planar_link name="${side}_bar_d" mass="${md}" com_z="${-ld / 2}"
                       inertia="${md * ld * ld / 12}" z_low="${-ld}" z_high="0" width="0.008"
                       y="${y + 0.012}" material="bar_grey"/>

    <!-- shin, frame origin at P1 (lower end of bar d) -->
    <xacro:planar_revolute name="${side}_shin_joint" parent="${side}_bar_d" child="${side}_shin"
                           z="${-ld}" lower="${-pi}" upper="${pi}"/>
    <link name="${side}_shin">
      <inertial>
        <origin xyz="${-p1x} 0 ${-p1z - shin_com}" rpy="0 0 0"/>
        <mass value="${shin_mass}"/>
        <inertia ixx="${shin_inertia}" ixy="0" ixz="0" iyy="${shin_inertia}" iyz="0"
                 izz="${shin_inertia}"/>
      </inertial>
      <visual name="${side}_shin_body">
        <origin xyz="${-p1x} ${y} ${-p1z - shin_length / 2}" rpy="0 0 0"/>
        <geometry><box size="0.05 0.05 ${shin_length}"/></geometry>
        <material name="${material}"/>
      </visual>
      <visual name="${side}_shin_plate">
        <origin xyz="${(p2x - p1x) / 2} ${y} ${(p2z - p1z) / 2}" rpy="${ba} 0 0"/>
        <geometry><box size="${la + 0.012} 0.04 0.008"/></geometry>
        <material name="${material}"/>
      </visual>
    </link>
    <xacro:point_frame name="${side}_knee_point" parent="${side}_shin" x="${-p1x}" y="${y}"
                       z="${-p1z}" radius="0.004"/>
    <xacro:point_frame name="${side}_shin_pivot_d" parent="${side}_shin" x="0" y="${y}" z="0"
                       radius="0.006"/>
    <xacro:point_frame name="${side}_foot" parent="${side}_shin" x="${-p1x}" y="${y}"
                       z="${-p1z - shin_length}" radius="0.03" material="${material}"/>

    <!-- bar b: passive, frame origin at P2, cut at its tip (P3) -->
    <xacro:planar_revolute name="${side}_bar_b_joint" parent="${side}_shin" child="${side}_bar_b"
                           x="${p2x - p1x}" z="${p2z - p1z}" lower="${-pi}" upper="${pi}"/>
    <xacro:planar_link name="${side}_bar_b" mass="${mb}" com_z="${lb / 2}"
                       inertia="${mb * lb * lb / 12}" z_low="0" z_high="${lb}" width="0.008"
                       y="${y - 0.012}" material="bar_grey"/>
    <xacro:point_frame name="${side}_shin_pivot_b" parent="${side}_bar_b" y="${y}" z="0"
                       radius="0.006"/>
    <xacro:point_frame name="${side}_bar_b_tip" parent="${side}_bar_b" y="${y}" z="${lb}"/>
  </xacro:macro>

  <xacro:macro name="fourbar_semantics" params="side">
    <leg side="${side}" thigh="${side}_thigh" shin="${side}_shin" foot="${side}_foot"
         knee_actuator="${side}_bar_d_joint" knee_lower="$(arg knee_lower)" knee_upper="$(arg knee_upper)"/>
    <loop_closure name="${side}_knee_loop" frame1="${side}_bar_b_tip" frame2="${side}_thigh_pivot_b"
                  axes="xz">
      <reference joint="${side}_bar_d_joint" position="${qgd0}"/>
      <reference joint="${side}_shin_joint" position="${-qgd0}"/>
      <reference joint="${side}_bar_b_joint" position="${qgb0}"/>
      <four_bar shin_front="${side}_shin_pivot_d" shin_back="${side}_shin_pivot_b"
                thigh_b="${side}_thigh_pivot_b" thigh_d="${side}_thigh_pivot_d"
                l_a="${la}" l_b="${lb}" l_c="${lc}" l_d="${ld}" l_e="${le}" beta_a="${ba}"
                beta_c="${bc}" assembly="${asm}"/>
    </loop_closure>
  </xacro:macro>

  <xacro:trunk/>
  <xacro:fourbar_leg side="left" y="${leg_offset}" material="left_orange"/>
  <xacro:fourbar_leg side="right" y="${-leg_offset}" material="right_green"/>

  <!-- bipedknee semantics: legs (seed leg 1 = left when left is the stance leg), knee actuators,
       knee stops on theta = q_shin - q_thigh, and the loop closures that the tree cuts. -->
  <bipedknee version="1" trunk="trunk" hip="hip" trunk_top="trunk_top">
    <xacro:fourbar_semantics side="left"/>
    <xacro:fourbar_semantics side="right"/>
  </bipedknee>
</robot>
