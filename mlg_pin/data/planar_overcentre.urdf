<?xml version="1.0"?>
<!--
  A planar over-centre lock: the smallest mechanism written the way urdf/mlg.urdf writes the
  main landing gear, with its own link, joint, element and parameter names.  It shows that
  mlg-pin reads any closed-loop mechanism of this kind, not just the bundled gear;
  tests/test_planar_overcentre.py checks every result of mlg-pin on it against a closed form
  (circle intersection for the configuration, virtual work for the equilibrium).

  The mechanism: a leg hinged to the base at O, braced by a two-link stay (brace_a hinged to
  the base at A, brace_b hinged to brace_a at the knee E) whose far end B is pinned to the leg
  by a <loop_joint>.  One degree of freedom: the bend of the knee, i.e. the over-centre angle.
  A lock spring across the top of the knee pulls the knee down, over centre, onto a stop; a
  release actuator on the same side pushes it back up; a moment on the leg hinge folds the leg.

  Frame: X horizontal from O towards A, Y vertically UP, Z out of the plane by the right-hand
  rule; gravity is -Y (see <mlg:gravity>).  The mechanism moves in the XY plane, every hinge
  axis is along Z.  SI units, radians (a <mlg:parameter> may say unit="deg"; it is converted).

  Zero pose (all joint angles 0): the leg hanging straight down (leg angle 0) and the stay
  straight from A to B.  Every link frame is parallel to the world frame in the zero pose, so
  every xyz below is a world vector at zero pose:
    O = leg_pivot origin            (0, 0, 0)
    A = brace_pivot origin          (0.8, 0, 0)
    B = loop_joint brace_pin        (0, -0.6, 0) on the leg, b = |OB| = 0.6
    E = brace_knee origin           A + la u = (0.44, -0.27, 0)
  with u = (B - A)/|B - A| = (-0.8, -0.6, 0) and |B - A| = la + lb = 0.45 + 0.55 = 1.0: the
  stay is exactly straight when the leg hangs straight down.  n = (-0.6, 0.8, 0) is the unit
  normal to the stay pointing up, towards O: the side the knee moves to above over-centre.

  Tree: base -(leg_pivot)- leg;  base -(brace_pivot)- brace_a -(brace_knee)- brace_b.
  Spring brackets: brace_a -(brace_a_lug_mount, fixed)- brace_a_lug and brace_b
  -(brace_b_lug_mount, fixed)- brace_b_lug: massless markers of the spring pins.
  Loop (Isaac-Sim-style <loop_joint>): brace_pin closes brace_b on the leg at B.  The loop is
  planar, so the closure's component along the knee axis (Z) is identically zero and dropped
  (mlg:redundant_axis_of): 2 closure equations, 3 joint angles, 1 degree of freedom.

  Masses at the link centres with slender-rod inertias: leg 12 kg over 1.0 m (CG 0.5 m below O),
  brace_a 2.0 kg over 0.45 m, brace_b 2.5 kg over 0.55 m.

  What it does (the numbers are checked by the test): at zero hinge moment the spring holds the
  knee on its stop at stop_knee_angle = -6 deg with a stop reaction of about 15.4 N*m.  Once the
  knee is pushed above centre, the leg folds under a hinge moment; the equilibrium curve of the
  hinge moment against the over-centre angle has a fold (limit point) at about 21.6 N*m and
  65.5 deg: below that moment the spring snaps the knee back through centre onto the stop.

  Force elements and parameters are <mlg:*> extension elements (namespace urn:mlg-pin);
  Pinocchio and yourdfpy ignore them.  An attribute that names a <mlg:parameter> takes its
  value, so a study can vary it; anything else must be a number.  There is one spring, one
  actuator and one joint moment, so each plays its role (lock spring, unlock actuator,
  retraction moment) without being named for it.
-->
<robot name="planar_overcentre_lock" xmlns:mlg="urn:mlg-pin">

  <material name="base_dark"><color rgba="0.25 0.25 0.28 1"/></material>
  <material name="leg_grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="brace_green"><color rgba="0.20 0.60 0.35 1"/></material>
  <material name="lug_red"><color rgba="0.85 0.20 0.15 1"/></material>

  <link name="base">
    <visual>  <!-- the beam between the leg pivot O and the stay pivot A -->
      <origin xyz="0.4 0.05 0" rpy="0 0 0"/>
      <geometry><box size="0.9 0.06 0.06"/></geometry>
      <material name="base_dark"/>
    </visual>
  </link>

  <!-- The leg turns about +Z at O; its angle (the package's theta1) is 0 hanging straight down
       and positive folding the leg's foot towards A and up (the way the stay folds it). -->
  <joint name="leg_pivot" type="revolute">
    <parent link="base"/>
    <child link="leg"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="1.7" effort="1e4" velocity="1"/>
  </joint>
  <link name="leg">
    <inertial>  <!-- 12 kg, slender rod of 1.0 m along -Y: I = m L^2 / 12 = 1.0 -->
      <origin xyz="0 -0.5 0" rpy="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="1.0" ixy="0" ixz="0" iyy="0" iyz="0" izz="1.0"/>
    </inertial>
    <visual>  <!-- the leg, centred on its CG -->
      <origin xyz="0 -0.5 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.03" length="1.0"/></geometry>
      <material name="leg_grey"/>
    </visual>
    <visual>  <!-- wheel at the foot, axle along Z -->
      <origin xyz="0 -1.0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.15" length="0.08"/></geometry>
      <material name="base_dark"/>
    </visual>
  </link>

  <!-- Stay link a: hinged to the base at A, la = 0.45 from A to the knee. -->
  <joint name="brace_pivot" type="revolute">
    <parent link="base"/>
    <child link="brace_a"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.2" upper="3.2" effort="1e4" velocity="1"/>
  </joint>
  <link name="brace_a">
    <inertial>  <!-- 2.0 kg at the centre of A-E; slender rod along u: I = m la^2/12 (1 - u u^T) -->
      <origin xyz="-0.18 -0.135 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.01215" ixy="-0.0162" ixz="0" iyy="0.0216" iyz="0" izz="0.03375"/>
    </inertial>
    <visual>  <!-- cylinder along u: its Z turned to u (pitch 90 deg, yaw atan2(-0.6, -0.8)) -->
      <origin xyz="-0.18 -0.135 0" rpy="0 1.5707963 -2.4980915"/>
      <geometry><cylinder radius="0.02" length="0.45"/></geometry>
      <material name="brace_green"/>
    </visual>
  </link>

  <!-- The stay's knee E.  Its axis, -Z, orients the over-centre angle: theta_ov > 0 with the
       knee moved up, towards O (the side the release actuator drives it to), theta_ov < 0 with
       the knee moved down, away from O (the side the spring and gravity pull it to, onto the
       stop).  theta_ov = -(knee joint angle), 0 in the zero pose where the stay is straight. -->
  <joint name="brace_knee" type="revolute">
    <parent link="brace_a"/>
    <child link="brace_b"/>
    <origin xyz="-0.36 -0.27 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.2" upper="3.2" effort="1e4" velocity="1"/>
  </joint>

  <!-- Stay link b: lb = 0.55 from the knee E to B, where the loop joint pins it to the leg. -->
  <link name="brace_b">
    <inertial>  <!-- 2.5 kg at the centre of E-B; slender rod along u: I = m lb^2/12 (1 - u u^T) -->
      <origin xyz="-0.22 -0.165 0" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.0226875" ixy="-0.03025" ixz="0" iyy="0.0403333" iyz="0" izz="0.0630208"/>
    </inertial>
    <visual>
      <origin xyz="-0.22 -0.165 0" rpy="0 1.5707963 -2.4980915"/>
      <geometry><cylinder radius="0.02" length="0.55"/></geometry>
      <material name="brace_green"/>
    </visual>
  </link>

  <!-- Spring brackets: the spring pins sit 0.12 from the knee along each stay link and 0.06 off
       its axis on the upper side n (brace_a: (la - 0.12) u + 0.06 n from A; brace_b: 0.12 u +
       0.06 n from E).  Off the axis, the spring shortens as the knee drops (theta_ov falls),
       so it pulls the knee down over centre; its own dead centre (longest) is at
       theta_ov = 2 atan(0.06/0.12) = 53 deg, far above the stop. -->
  <joint name="brace_a_lug_mount" type="fixed">
    <parent link="brace_a"/>
    <child link="brace_a_lug"/>
    <origin xyz="-0.3 -0.15 0" rpy="0 0 0"/>
  </joint>
  <link name="brace_a_lug">
    <visual><geometry><sphere radius="0.015"/></geometry><material name="lug_red"/></visual>
  </link>
  <joint name="brace_b_lug_mount" type="fixed">
    <parent link="brace_b"/>
    <child link="brace_b_lug"/>
    <origin xyz="-0.132 -0.024 0" rpy="0 0 0"/>
  </joint>
  <link name="brace_b_lug">
    <visual><geometry><sphere radius="0.015"/></geometry><material name="lug_red"/></visual>
  </link>

  <!-- ===================== closed loop (Isaac Sim URDF importer convention) ===================== -->
  <!-- brace_pin: brace_b to the leg at B.  Planar loop: only the two in-plane components (X, Y)
       of the point closure are kept; the component along the knee axis is implied. -->
  <loop_joint name="brace_pin" type="spherical" mlg:redundant_axis_of="brace_knee">
    <link1 link="brace_b" xyz="-0.44 -0.33 0" rpy="0 0 0"/>
    <link2 link="leg" xyz="0 -0.6 0" rpy="0 0 0"/>
  </loop_joint>

  <!-- ===================== mlg-pin extensions ===================== -->
  <mlg:gravity xyz="0 -9.81 0"/>

  <!-- Named parameters.  Any of them can be overridden per evaluation. -->
  <mlg:parameter name="spring_rate" value="2000" unit="N/m" min="0" description="knee lock spring stiffness"/>
  <mlg:parameter name="spring_free_length" value="0.15" unit="m" min="0" description="knee lock spring free (unstrained) length"/>
  <mlg:parameter name="release_force" value="0" unit="N" description="knee release actuator force (positive pushes the knee up, above over-centre)"/>
  <mlg:parameter name="hinge_moment" value="0" unit="N*m" description="moment on the leg pivot (positive folds the leg)"/>
  <mlg:parameter name="stop_knee_angle" value="-6" unit="deg" description="knee stop: lowest over-centre angle allowed"/>

  <!-- Lock spring across the knee, between the two bracket pins (the fixed joints' origins).
       Each end: point = from + distance * unit(toward - from), in the link's frame. -->
  <mlg:spring name="knee_spring" stiffness="spring_rate" free_length="spring_free_length">
    <mlg:end link="brace_a" from="brace_a_lug_mount" toward="brace_knee" distance="0"/>
    <mlg:end link="brace_b" from="brace_b_lug_mount" toward="brace_knee" distance="0"/>
  </mlg:spring>

  <!-- Release (unlock) actuator across the knee, on the spring's side: its ends sit 0.04 beyond
       the bracket pins, away from the knee (towards A on brace_a, towards B on brace_b).
       action="push" drives them apart, which lifts the knee: the way opposite to the spring. -->
  <mlg:actuator name="knee_release" force="release_force" action="push">
    <mlg:end link="brace_a" from="brace_a_lug_mount" toward="brace_pivot" distance="0.04"/>
    <mlg:end link="brace_b" from="brace_b_lug_mount" toward="brace_pin" distance="0.04"/>
  </mlg:actuator>

  <!-- Drive moment on the leg pivot, about +Z, conjugate to the leg angle. -->
  <mlg:joint_moment name="leg_drive" joint="leg_pivot" moment="hinge_moment"/>

  <!-- Over-centre angle: the signed angle, about the knee's axis (-Z), from the upper
       (loop-closing) stay link (B -> E) to the lower one (E -> A).  Zero when the stay is
       straight; positive = knee above over-centre (towards O). -->
  <mlg:overcentre_angle lower_link="brace_a" upper_link="brace_b" knee="brace_knee"/>

  <!-- Knee stop: a unilateral limit on theta_ov, imposed after the equilibrium. -->
  <mlg:stop name="knee_stop" coordinate="overcentre_angle" lower="stop_knee_angle"/>
</robot>
