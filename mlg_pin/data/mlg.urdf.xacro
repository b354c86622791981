<?xml version="1.0"?>
<!--
  Main landing gear of Yin et al., "Optimization of a Main Landing Gear Locking Mechanism
  Using Bifurcation Analysis", J. Aircraft 54(6), 2017 (Table 1).  urdf/mlg.urdf.xacro is the one
  source of the gear's geometry (urdf/mlg.urdf is generated from it): every result of mlg-pin is
  computed from it.

  Frame: the paper's global frame O-XYZ.  O where the three rotation axes cross, X the strut's
  rotation axis (forward), Z vertically DOWN, Y by the right-hand rule; gravity is +Z (see
  <mlg:gravity>).  SI units, radians (a <mlg:parameter> may say unit="deg"; it is converted).

  Zero pose (all joint angles 0): the gear down (theta1 = 0), the side-stay straight along A->B,
  the lock links in the "below over-centre" assembly.  Every link frame is parallel to the world
  frame in the zero pose, so every xyz below is a world vector at theta1 = 0:
    A  = side_stay_fold origin          (Table 1: A)
    B  = loop_joint B, strut end        (Table 1: B at theta1 = 0)
    H  = loop_joint H, strut end        (Table 1: "F" at theta1 = 0; H_on_OB: projected onto OB)
    knee   = A + l2 * (B - A)/|B - A|   (side-stay knee)
    P  = centre of link 2 + l24 * (link-2 axis turned by beta24 in the side-stay plane)
    lock knee E: |E - P| = l4, |H - E| = l5, in the side-stay plane (below over-centre)
  Lengths between joint frames are Table 1's l2..l5; masses are Table 1's m1..m5 with the CG at
  the link centre (strut: at distance l1 from its axis, X = -C) and slender-rod inertias.

  Tree: airframe -(strut_hinge)- strut;  airframe -(side_stay_fold, side_stay_swing: the
  universal joint at A, first axis along OA, second normal to the side-stay plane)-
  side_stay_upper -(side_stay_knee)- side_stay_lower;  side_stay_upper -(lock_joint at P)-
  lock_link_lower -(lock_knee)- lock_link_upper.
  Loops (Isaac-Sim-style <loop_joint>): B closes side_stay_lower on the strut, H closes
  lock_link_upper on the strut.  The lock-link loop is planar, so H's component along the
  lock-knee axis is redundant and dropped (mlg:redundant_axis_of).

  Force elements and parameters are <mlg:*> extension elements (namespace urn:mlg-pin);
  Pinocchio and yourdfpy ignore them.  An attribute that names a <mlg:parameter> takes its
  value, so a study can vary it; anything else must be a number.

  Source: urdf/mlg.urdf.xacro holds Table 1's numbers as xacro args; every other number is
  computed from them.  `make urdf` regenerates urdf/mlg.urdf; to study another gear, pass the
  args (e.g. `xacro urdf/mlg.urdf.xacro l4:=0.3284`) or load the .xacro with mlg-pin directly.
-->
<robot name="main_landing_gear" xmlns:mlg="urn:mlg-pin" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <!-- xacro-only comments (those right above a xacro element) do not reach the generated URDF. -->
  <!-- xacro:arg_unit declares, beside each numeric arg, the unit a bare number of it is in and
       its physical range (low/high inclusive, above exclusive); mlg-pin reads it (a value with a
       unit, such as l4:=328.4mm, is converted to it; a value outside the range is refused), and it
       writes nothing into the URDF.  Hard points and offsets within 100 m of O; angles within
       +-180 deg; lengths and masses > 0. -->
  <xacro:macro name="arg_unit" params="arg unit low:=none high:=none above:=none"/>
  <!-- ===== Table 1 (Yin et al. 2017): SI units, beta24 and the paper-frame angles in degrees ===== -->
  <!-- O: where the three rotation axes cross (the world origin in the paper's frame). -->
  <xacro:arg name="O_x" default="0"/> <xacro:arg_unit arg="O_x" unit="m" low="-100" high="100"/>
  <xacro:arg name="O_y" default="0"/> <xacro:arg_unit arg="O_y" unit="m" low="-100" high="100"/>
  <xacro:arg name="O_z" default="0"/> <xacro:arg_unit arg="O_z" unit="m" low="-100" high="100"/>
  <xacro:arg name="A_x" default="0.1531"/> <xacro:arg_unit arg="A_x" unit="m" low="-100" high="100"/>
  <xacro:arg name="A_y" default="1.2078"/> <xacro:arg_unit arg="A_y" unit="m" low="-100" high="100"/>
  <xacro:arg name="A_z" default="0.2933"/> <xacro:arg_unit arg="A_z" unit="m" low="-100" high="100"/>
  <xacro:arg name="B_x" default="-0.6717"/> <xacro:arg_unit arg="B_x" unit="m" low="-100" high="100"/>
  <xacro:arg name="B_y" default="0.1318"/> <xacro:arg_unit arg="B_y" unit="m" low="-100" high="100"/>
  <xacro:arg name="B_z" default="1.6257"/> <xacro:arg_unit arg="B_z" unit="m" low="-100" high="100"/>
  <!-- F: Table 1's name for the lock-link point H on the strut (theta1 = 0). -->
  <xacro:arg name="F_x" default="-0.1132"/> <xacro:arg_unit arg="F_x" unit="m" low="-100" high="100"/>
  <xacro:arg name="F_y" default="0.0222"/> <xacro:arg_unit arg="F_y" unit="m" low="-100" high="100"/>
  <xacro:arg name="F_z" default="0.2739"/> <xacro:arg_unit arg="F_z" unit="m" low="-100" high="100"/>
  <!-- H_on_OB: false uses F as printed, 2.7e-5 m off the plane OAB (the bundled gear's reading
       since before this source: its results are those of the 7-digit file); true puts H at the
       point of the line OB nearest to F, so that the planar H loop holds exactly (its dropped
       component is round-off instead of up to 5.6e-5 m; results move by up to 3e-4 relative) -->
  <xacro:arg name="H_on_OB" default="false"/>
  <xacro:arg name="C" default="0.7971"/> <xacro:arg_unit arg="C" unit="m" low="-100" high="100"/>
  <xacro:arg name="l1" default="1.9224"/> <xacro:arg_unit arg="l1" unit="m" low="0" high="100"/>
  <xacro:arg name="l2" default="0.7575"/> <xacro:arg_unit arg="l2" unit="m" above="0"/>
  <xacro:arg name="l3" default="1.1434"/> <xacro:arg_unit arg="l3" unit="m" above="0"/>
  <xacro:arg name="l4" default="0.3184"/> <xacro:arg_unit arg="l4" unit="m" above="0"/>
  <xacro:arg name="l5" default="0.5115"/> <xacro:arg_unit arg="l5" unit="m" above="0"/>
  <xacro:arg name="l24" default="0.3717"/> <xacro:arg_unit arg="l24" unit="m" above="0"/>
  <xacro:arg name="beta24" default="18.37"/> <xacro:arg_unit arg="beta24" unit="deg" low="-180" high="180"/>
  <xacro:arg name="m1" default="1300.278"/> <xacro:arg_unit arg="m1" unit="kg" above="0"/>
  <xacro:arg name="m2" default="73.197"/> <xacro:arg_unit arg="m2" unit="kg" above="0"/>
  <xacro:arg name="m3" default="69.296"/> <xacro:arg_unit arg="m3" unit="kg" above="0"/>
  <xacro:arg name="m4" default="10.492"/> <xacro:arg_unit arg="m4" unit="kg" above="0"/>
  <xacro:arg name="m5" default="7.788"/> <xacro:arg_unit arg="m5" unit="kg" above="0"/>
  <xacro:arg name="k" default="6000"/> <xacro:arg_unit arg="k" unit="N/m" low="0"/>
  <xacro:arg name="l_u" default="0.34"/> <xacro:arg_unit arg="l_u" unit="m" above="0"/>
  <xacro:arg name="s_u" default="0.2"/> <xacro:arg_unit arg="s_u" unit="m" low="-100" high="100"/>
  <xacro:arg name="s_l" default="0.225"/> <xacro:arg_unit arg="s_l" unit="m" low="-100" high="100"/>
  <xacro:arg name="u_u" default="0.1"/> <xacro:arg_unit arg="u_u" unit="m" low="-100" high="100"/>
  <xacro:arg name="u_l" default="0.03"/> <xacro:arg_unit arg="u_l" unit="m" low="-100" high="100"/>
  <xacro:arg name="alpha_gl" default="-10.35"/> <xacro:arg_unit arg="alpha_gl" unit="deg" low="-180" high="180"/>
  <xacro:arg name="beta_gl" default="25.01"/> <xacro:arg_unit arg="beta_gl" unit="deg" low="-180" high="180"/>
  <xacro:arg name="gamma_gl" default="7.75"/> <xacro:arg_unit arg="gamma_gl" unit="deg" low="-180" high="180"/>
  <!-- not Table 1: the loads of an evaluation (overridable per run), the assumed stop and up-lock angles (deg), gravity -->
  <xacro:arg name="F_u" default="0"/> <xacro:arg_unit arg="F_u" unit="N"/>
  <xacro:arg name="M_act" default="0"/> <xacro:arg_unit arg="M_act" unit="N*m"/>
  <xacro:arg name="stop_angle" default="-10"/> <xacro:arg_unit arg="stop_angle" unit="deg" low="-180" high="180"/>
  <xacro:arg name="theta1_retracted" default="60"/> <xacro:arg_unit arg="theta1_retracted" unit="deg" low="-180" high="180"/>
  <xacro:arg name="g" default="9.81"/> <xacro:arg_unit arg="g" unit="m/s^2" low="0"/>
  <!-- not Table 1: the side-stay plane angle (deg), a turn of B and F about the line OA (right-handed
       about O -> A), so that the side-stay plane OAB turns about OA; 0 is Table 1's gear -->
  <xacro:arg name="side_stay_plane_angle" default="0"/> <xacro:arg_unit arg="side_stay_plane_angle" unit="deg" low="-180" high="180"/>

  <!-- the args as numbers (xacro reads "$(arg x)" as a number literal) -->
  <xacro:property name="O" value="${[float(xacro.arg('O_x')), float(xacro.arg('O_y')), float(xacro.arg('O_z'))]}"/>
  <xacro:property name="A" value="${[float(xacro.arg('A_x')), float(xacro.arg('A_y')), float(xacro.arg('A_z'))]}"/>
  <xacro:property name="B0" value="${[float(xacro.arg('B_x')), float(xacro.arg('B_y')), float(xacro.arg('B_z'))]}"/>
  <xacro:property name="F0" value="${[float(xacro.arg('F_x')), float(xacro.arg('F_y')), float(xacro.arg('F_z'))]}"/>
  <!-- B and F turned about the line OA by the side-stay plane angle (Rodrigues; none at 0) -->
  <xacro:property name="phi" value="${radians(float(xacro.arg('side_stay_plane_angle')))}"/>
  <xacro:property name="k0" value="${[A[0] - O[0], A[1] - O[1], A[2] - O[2]]}"/>
  <xacro:property name="k" value="${[c / sqrt(k0[0]**2 + k0[1]**2 + k0[2]**2) for c in k0]}"/>
  <xacro:macro name="turned" params="P0 name">
    <xacro:property name="r" value="${[P0[0] - O[0], P0[1] - O[1], P0[2] - O[2]]}"/>
    <xacro:property name="kr" value="${k[0]*r[0] + k[1]*r[1] + k[2]*r[2]}"/>
    <xacro:property name="kxr" value="${[k[1]*r[2] - k[2]*r[1], k[2]*r[0] - k[0]*r[2], k[0]*r[1] - k[1]*r[0]]}"/>
    <xacro:property name="${name}" scope="parent" value="${P0 if phi == 0 else [O[i] + r[i]*cos(phi) + kxr[i]*sin(phi) + k[i]*kr*(1 - cos(phi)) for i in python.range(3)]}"/>
  </xacro:macro>
  <xacro:turned P0="${B0}" name="B"/>
  <xacro:turned P0="${F0}" name="F"/>
  <xacro:property name="C" value="$(arg C)"/>
  <xacro:property name="l1" value="$(arg l1)"/>
  <xacro:property name="l2" value="$(arg l2)"/>
  <xacro:property name="l3" value="$(arg l3)"/>
  <xacro:property name="l4" value="$(arg l4)"/>
  <xacro:property name="l5" value="$(arg l5)"/>
  <xacro:property name="l24" value="$(arg l24)"/>
  <xacro:property name="beta24" value="${radians(float(xacro.arg('beta24')))}"/>
  <xacro:property name="m1" value="$(arg m1)"/>
  <xacro:property name="m2" value="$(arg m2)"/>
  <xacro:property name="m3" value="$(arg m3)"/>
  <xacro:property name="m4" value="$(arg m4)"/>
  <xacro:property name="m5" value="$(arg m5)"/>

  <!-- ===== derived geometry: world vectors at theta1 = 0, written as 3-lists ===== -->
  <!-- a = OA: the side-stay fold axis, and the airframe beam -->
  <xacro:property name="a" value="${[A[0] - O[0], A[1] - O[1], A[2] - O[2]]}"/>
  <xacro:property name="la" value="${sqrt(a[0]**2 + a[1]**2 + a[2]**2)}"/>
  <xacro:property name="e_OA" value="${[a[0] / la, a[1] / la, a[2] / la]}"/>
  <!-- b = OB (strut frame: its origin is O) -->
  <xacro:property name="b" value="${[B[0] - O[0], B[1] - O[1], B[2] - O[2]]}"/>
  <!-- n: unit normal of the side-stay plane OAB, along OA x OB -->
  <xacro:property name="nc" value="${[a[1]*b[2] - a[2]*b[1], a[2]*b[0] - a[0]*b[2], a[0]*b[1] - a[1]*b[0]]}"/>
  <xacro:property name="ln" value="${sqrt(nc[0]**2 + nc[1]**2 + nc[2]**2)}"/>
  <xacro:property name="n" value="${[nc[0] / ln, nc[1] / ln, nc[2] / ln]}"/>
  <!-- u: unit side-stay axis A -> B (the side-stay is straight at theta1 = 0) -->
  <xacro:property name="lab" value="${sqrt((B[0]-A[0])**2 + (B[1]-A[1])**2 + (B[2]-A[2])**2)}"/>
  <xacro:property name="u" value="${[(B[0]-A[0]) / lab, (B[1]-A[1]) / lab, (B[2]-A[2]) / lab]}"/>
  <!-- n x u: the in-plane normal of the side-stay, towards which beta24 turns -->
  <xacro:property name="nxu" value="${[n[1]*u[2] - n[2]*u[1], n[2]*u[0] - n[0]*u[2], n[0]*u[1] - n[1]*u[0]]}"/>
  <!-- h = OH: Table 1's F, or (H_on_OB) F projected onto the line OB, so that H lies exactly on OB
       (hence in the side-stay plane for every theta1); F itself carries 4 decimals and is 3e-5 m
       off OB. -->
  <xacro:property name="H_on_OB" value="$(arg H_on_OB)"/>
  <xacro:property name="tH" value="${((F[0]-O[0])*b[0] + (F[1]-O[1])*b[1] + (F[2]-O[2])*b[2]) / (b[0]**2 + b[1]**2 + b[2]**2)}"/>
  <xacro:property name="h" value="${[tH * b[0], tH * b[1], tH * b[2]] if H_on_OB else [F[0]-O[0], F[1]-O[1], F[2]-O[2]]}"/>
  <!-- P - A: centre of link 2 plus l24 along u turned by beta24 about n -->
  <xacro:property name="pa" value="${[l2/2*u[0] + l24*(cos(beta24)*u[0] + sin(beta24)*nxu[0]), l2/2*u[1] + l24*(cos(beta24)*u[1] + sin(beta24)*nxu[1]), l2/2*u[2] + l24*(cos(beta24)*u[2] + sin(beta24)*nxu[2])]}"/>
  <!-- dph = H - P, w its unit vector -->
  <xacro:property name="dph" value="${[O[0] + h[0] - A[0] - pa[0], O[1] + h[1] - A[1] - pa[1], O[2] + h[2] - A[2] - pa[2]]}"/>
  <xacro:property name="lph" value="${sqrt(dph[0]**2 + dph[1]**2 + dph[2]**2)}"/>
  <xacro:property name="w" value="${[dph[0] / lph, dph[1] / lph, dph[2] / lph]}"/>
  <!-- lock knee E = P + aE w + hE unit(n x w): the circle-circle intersection in the plane, the
       "below over-centre" one of its two solutions (unit(): w is off the plane when H is) -->
  <!-- Lock links that cannot reach from P to H here (|PH| > l4 + l5, or < |l4 - l5|) are written
       in the nearest pose: straight (or folded) along PH, with loop H open by the difference.
       That is not "cannot be assembled": at theta1 = 0 the side-stay is 2e-5 m short of straight
       (|AB| < l2 + l3), so a fraction of a degree of side-stay fold changes |PH| by millimetres,
       and the loops may close away from this zero pose.  mlg-pin decides, as for the same gear
       reached through a parameter override (the loop-closing checks of `mlg check`); the open loop's gap is
       reported there. -->
  <xacro:property name="closed" value="${fabs(l4 - l5) &lt;= lph &lt;= l4 + l5}"/>
  <xacro:property name="aE0" value="${(l4**2 - l5**2 + lph**2) / (2*lph)}"/>
  <xacro:property name="aE" value="${aE0 if closed else (l4 if aE0 &gt; 0 else -l4)}"/>
  <xacro:property name="hE" value="${sqrt(l4**2 - aE**2) if closed else 0.0}"/>
  <xacro:property name="nw" value="${[n[1]*w[2] - n[2]*w[1], n[2]*w[0] - n[0]*w[2], n[0]*w[1] - n[1]*w[0]]}"/>
  <xacro:property name="lnw" value="${sqrt(nw[0]**2 + nw[1]**2 + nw[2]**2)}"/>
  <xacro:property name="nxw" value="${[nw[0] / lnw, nw[1] / lnw, nw[2] / lnw]}"/>
  <!-- pe = E - P (lower lock link), eh = H - E (upper lock link) -->
  <xacro:property name="pe" value="${[aE*w[0] + hE*nxw[0], aE*w[1] + hE*nxw[1], aE*w[2] + hE*nxw[2]]}"/>
  <xacro:property name="eh" value="${[dph[0] - pe[0], dph[1] - pe[1], dph[2] - pe[2]]}"/>
  <xacro:property name="e4" value="${[pe[0] / l4, pe[1] / l4, pe[2] / l4]}"/>
  <xacro:property name="leh" value="${l5 if closed else sqrt(eh[0]**2 + eh[1]**2 + eh[2]**2)}"/>
  <xacro:property name="e5" value="${[eh[0] / leh, eh[1] / leh, eh[2] / leh]}"/>
  <!-- the upper lock link's end at H: eh when the loop closes, else l5 along eh (loop H open) -->
  <xacro:property name="h5" value="${eh if closed else [l5*e5[0], l5*e5[1], l5*e5[2]]}"/>
  <!-- strut brackets: from the strut axis (X = -C) to B and to H, horizontal -->
  <xacro:property name="bb" value="${[b[0] + C, b[1], 0.0]}"/>
  <xacro:property name="lbb" value="${sqrt(bb[0]**2 + bb[1]**2)}"/>
  <xacro:property name="bh" value="${[h[0] + C, h[1], 0.0]}"/>
  <xacro:property name="lbh" value="${sqrt(bh[0]**2 + bh[1]**2)}"/>
  <!-- visual-only sizes (not in the paper) -->
  <xacro:property name="wheel_z" value="3.6"/>

  <!-- rpy of a frame whose z axis is the unit vector d, x = unit(X x d), y = z x x (the URDF
       fixed-axis X-Y-Z convention; pitch = +-pi/2 when d is horizontal) -->
  <xacro:macro name="axis_origin" params="xyz d">
    <xacro:property name="s" value="${sqrt(d[1]**2 + d[2]**2)}"/>
    <xacro:property name="flat" value="${fabs(d[2]) &lt; 1e-12}"/>
    <xacro:property name="roll" value="${(atan2(s, -d[0]*d[1]/s) if d[1] &lt; 0 else atan2(-s, -d[0]*d[1]/s)) if flat else atan2(-d[0]*d[2]/s, d[2])}"/>
    <xacro:property name="yaw" value="${0.0 if flat else atan2(-d[2], 0.0)}"/>
    <origin xyz="${xyz[0]} ${xyz[1]} ${xyz[2]}" rpy="${roll} ${atan2(-d[1], fabs(d[2]))} ${yaw}"/>
  </xacro:macro>

  <!-- CG at the link centre, offset c from the link frame; slender rod of mass m, length l along
       the unit vector d: I = m l^2 / 12 (1 - d d^T) about the CG ("or 0" writes an exact zero,
       or -0.0, as 0) -->
  <xacro:macro name="rod_inertial" params="c m l d">
    <xacro:property name="j" value="${m * l**2 / 12}"/>
    <inertial>
      <origin xyz="${c[0]} ${c[1]} ${c[2]}" rpy="0 0 0"/>
      <mass value="${m}"/>
      <inertia ixx="${j*(1 - d[0]*d[0]) or 0}" ixy="${-j*d[0]*d[1] or 0}" ixz="${-j*d[0]*d[2] or 0}"
               iyy="${j*(1 - d[1]*d[1]) or 0}" iyz="${-j*d[1]*d[2] or 0}" izz="${j*(1 - d[2]*d[2]) or 0}"/>
    </inertial>
  </xacro:macro>

  <!-- a link drawn as a cylinder from its frame origin along d, length l: inertial + visual -->
  <xacro:macro name="rod_link" params="name m l d radius material">
    <link name="${name}">
      <xacro:rod_inertial c="${[l/2*d[0], l/2*d[1], l/2*d[2]]}" m="${m}" l="${l}" d="${d}"/>
      <visual>
        <xacro:axis_origin xyz="${[l/2*d[0], l/2*d[1], l/2*d[2]]}" d="${d}"/>
        <geometry><cylinder radius="${radius}" length="${l}"/></geometry>
        <material name="${material}"/>
      </visual>
    </link>
  </xacro:macro>

  <material name="strut_grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="stay_blue"><color rgba="0.20 0.40 0.75 1"/></material>
  <material name="lock_orange"><color rgba="0.95 0.55 0.10 1"/></material>
  <material name="airframe_dark"><color rgba="0.25 0.25 0.28 1"/></material>

  <link name="airframe">
    <visual>  <!-- a short beam between the strut hinge O and the side-stay hinge A -->

      <xacro:axis_origin xyz="${[(O[0] + A[0])/2, (O[1] + A[1])/2, (O[2] + A[2])/2]}" d="${e_OA}"/>
      <geometry><box size="0.08 0.08 ${la}"/></geometry>
      <material name="airframe_dark"/>
    </visual>
  </link>

  <!-- Link 1, main strut: turns about OX by theta1; positive theta1 retracts the gear. -->
  <joint name="strut_hinge" type="revolute">
    <parent link="airframe"/>
    <child link="strut"/>
    <origin xyz="${O[0] or 0} ${O[1] or 0} ${O[2] or 0}" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.1" upper="1.7" effort="1e6" velocity="1"/>
  </joint>
  <link name="strut">
    <xacro:rod_inertial c="${[-C, 0.0, l1]}" m="${m1}" l="${2*l1}" d="${[0.0, 0.0, 1.0]}"/>
    <visual>  <!-- shock strut, centred on the CG -->
      <origin xyz="${-C} 0 ${l1}" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="${2*l1}"/></geometry>
      <material name="strut_grey"/>
    </visual>
    <visual>  <!-- trunnion along the hinge axis -->
      <origin xyz="-0.40 0 0" rpy="0 ${pi/2} 0"/>
      <geometry><cylinder radius="0.06" length="0.9"/></geometry>
      <material name="strut_grey"/>
    </visual>
    <visual>  <!-- bracket to the side-stay joint B -->

      <xacro:axis_origin xyz="${[(b[0] - C)/2, b[1]/2, b[2]]}" d="${[bb[0]/lbb, bb[1]/lbb, 0.0]}"/>
      <geometry><cylinder radius="0.035" length="${lbb}"/></geometry>
      <material name="strut_grey"/>
    </visual>
    <visual>  <!-- bracket to the lock-link joint H -->

      <xacro:axis_origin xyz="${[(h[0] - C)/2, h[1]/2, h[2]]}" d="${[bh[0]/lbh, bh[1]/lbh, 0.0]}"/>
      <geometry><cylinder radius="0.035" length="${lbh}"/></geometry>
      <material name="strut_grey"/>
    </visual>
    <visual>  <!-- wheel at the foot of the strut -->
      <origin xyz="${-C} 0 ${wheel_z}" rpy="0 ${pi/2} 0"/>
      <geometry><cylinder radius="0.55" length="0.35"/></geometry>
      <material name="airframe_dark"/>
    </visual>
  </link>

  <!-- Universal joint at A, first axis along OA: the side-stay plane turns about OA. -->
  <joint name="side_stay_fold" type="revolute">
    <parent link="airframe"/>
    <child link="side_stay_plane"/>
    <origin xyz="${A[0]} ${A[1]} ${A[2]}" rpy="0 0 0"/>
    <axis xyz="${e_OA[0]} ${e_OA[1]} ${e_OA[2]}"/>
    <limit lower="-3.2" upper="3.2" effort="1e6" velocity="1"/>
  </joint>
  <link name="side_stay_plane"/>  <!-- massless cross of the universal joint -->
  <!-- Second axis: normal to the side-stay plane OAB (A x B at theta1 = 0). -->
  <joint name="side_stay_swing" type="revolute">
    <parent link="side_stay_plane"/>
    <child link="side_stay_upper"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="${n[0]} ${n[1]} ${n[2]}"/>
    <limit lower="-3.2" upper="3.2" effort="1e6" velocity="1"/>
  </joint>

  <!-- Link 2, upper side-stay, l2 from A to the knee. -->

  <xacro:rod_link name="side_stay_upper" m="${m2}" l="${l2}" d="${u}" radius="0.045" material="stay_blue"/>

  <joint name="side_stay_knee" type="revolute">
    <parent link="side_stay_upper"/>
    <child link="side_stay_lower"/>
    <origin xyz="${l2*u[0]} ${l2*u[1]} ${l2*u[2]}" rpy="0 0 0"/>
    <axis xyz="${n[0]} ${n[1]} ${n[2]}"/>
    <limit lower="-3.2" upper="3.2" effort="1e6" velocity="1"/>
  </joint>

  <!-- Link 3, lower side-stay, l3 from the knee to B. -->

  <xacro:rod_link name="side_stay_lower" m="${m3}" l="${l3}" d="${u}" radius="0.045" material="stay_blue"/>

  <!-- Lock-link joint P on the upper side-stay: centre of link 2 + l24 at beta24 in the plane. -->
  <joint name="lock_joint" type="revolute">
    <parent link="side_stay_upper"/>
    <child link="lock_link_lower"/>
    <origin xyz="${pa[0]} ${pa[1]} ${pa[2]}" rpy="0 0 0"/>
    <axis xyz="${n[0]} ${n[1]} ${n[2]}"/>
    <limit lower="-3.2" upper="3.2" effort="1e6" velocity="1"/>
  </joint>

  <!-- Link 4, lower lock link, l4 from P to the lock knee E. -->

  <xacro:rod_link name="lock_link_lower" m="${m4}" l="${l4}" d="${e4}" radius="0.03" material="lock_orange"/>

  <!-- Lock knee E.  Its axis, normal to the side-stay plane, orients theta_ov: it points along
       -(A x B), so that theta_ov is positive on the side the unlock actuator drives the links to
       and negative on the side the spring pulls them to (see docs/model.md, "sign of theta_ov"). -->
  <joint name="lock_knee" type="revolute">
    <parent link="lock_link_lower"/>
    <child link="lock_link_upper"/>
    <origin xyz="${pe[0]} ${pe[1]} ${pe[2]}" rpy="0 0 0"/>
    <axis xyz="${-n[0]} ${-n[1]} ${-n[2]}"/>
    <limit lower="-3.2" upper="3.2" effort="1e6" velocity="1"/>
  </joint>

  <!-- Link 5, upper lock link, l5 from E to H on the strut. -->

  <xacro:rod_link name="lock_link_upper" m="${m5}" l="${l5}" d="${e5}" radius="0.03" material="lock_orange"/>

  <!-- ===================== closed loops (Isaac Sim URDF importer convention) ===================== -->
  <!-- B: universal joint, lower side-stay to strut (closed as a point: 3 position equations). -->
  <loop_joint name="B" type="spherical">
    <link1 link="side_stay_lower" xyz="${l3*u[0]} ${l3*u[1]} ${l3*u[2]}" rpy="0 0 0"/>
    <link2 link="strut" xyz="${b[0]} ${b[1]} ${b[2]}" rpy="0 0 0"/>
  </loop_joint>
  <!-- H: universal joint, upper lock link to strut.  Only its two in-plane components are kept:
       the component along the lock knee's axis is implied by B (H lies on OB, in the plane). -->
  <loop_joint name="H" type="spherical" mlg:redundant_axis_of="lock_knee">
    <link1 link="lock_link_upper" xyz="${h5[0]} ${h5[1]} ${h5[2]}" rpy="0 0 0"/>
    <link2 link="strut" xyz="${h[0]} ${h[1]} ${h[2]}" rpy="0 0 0"/>
  </loop_joint>

  <!-- ===================== mlg-pin extensions ===================== -->
  <mlg:gravity xyz="0 0 $(arg g)"/>

  <!-- Named parameters (Table 1 unless noted).  Any of them can be overridden per evaluation. -->
  <mlg:parameter name="k" value="$(arg k)" unit="N/m" min="0" description="lock spring stiffness"/>
  <mlg:parameter name="l_u" value="$(arg l_u)" unit="m" min="0" description="lock spring free (unstrained) length"/>
  <mlg:parameter name="s_u" value="$(arg s_u)" unit="m" description="spring upper end: distance from the CG of the upper side-stay towards A"/>
  <mlg:parameter name="s_l" value="$(arg s_l)" unit="m" description="spring lower end: distance from the lock joint P along the lower lock link towards the lock knee"/>
  <mlg:parameter name="u_u" value="$(arg u_u)" unit="m" description="unlock actuator upper end: distance from the CG of the upper side-stay towards the side-stay knee"/>
  <mlg:parameter name="u_l" value="$(arg u_l)" unit="m" description="unlock actuator lower end: distance from the lock knee along the lower lock link towards P"/>
  <mlg:parameter name="F_u" value="$(arg F_u)" unit="N" description="unlock actuator force (positive drives the lock links above over-centre)"/>
  <mlg:parameter name="M_act" value="$(arg M_act)" unit="N*m" description="retraction actuator moment on the strut hinge (positive retracts)"/>
  <mlg:parameter name="stop_angle" value="$(arg stop_angle)" unit="deg" description="lock-link stop: lowest over-centre angle allowed (not in the paper: assumed)"/>
  <mlg:parameter name="theta1_retracted" value="$(arg theta1_retracted)" unit="deg" description="strut angle at the up-lock, end of the retraction stage (not in the paper: assumed)"/>

  <!-- Geometric parameters (mlg_pin.model.geometry): they change the mechanism itself, at run time,
       through the joint placements and loop points below; 0 deflection is the gear as written.
       A deflection of A moves the universal joint at A (its fold axis stays on the airframe line
       O-A), one of B the strut's point B; both in the frame of the paper (X, Y, Z at theta1 = 0). -->
  <mlg:parameter name="delta_A_x" value="0" unit="m" description="deflection of the airframe point A along X (the fold axis stays on the line O-A)"/>
  <mlg:parameter name="delta_A_y" value="0" unit="m" description="deflection of the airframe point A along Y (the fold axis stays on the line O-A)"/>
  <mlg:parameter name="delta_A_z" value="0" unit="m" description="deflection of the airframe point A along Z (the fold axis stays on the line O-A)"/>
  <mlg:parameter name="delta_B_x" value="0" unit="m" description="deflection of the strut point B along X (theta1 = 0)"/>
  <mlg:parameter name="delta_B_y" value="0" unit="m" description="deflection of the strut point B along Y (theta1 = 0)"/>
  <mlg:parameter name="delta_B_z" value="0" unit="m" description="deflection of the strut point B along Z (theta1 = 0)"/>
  <mlg:parameter name="l4" value="$(arg l4)" unit="m" min="0" description="lower lock link length, P to the lock knee E (Table 1)"/>
  <mlg:parameter name="l5" value="$(arg l5)" unit="m" min="0" description="upper lock link length, the lock knee E to H (Table 1)"/>
  <mlg:parameter name="side_stay_plane_angle" value="$(arg side_stay_plane_angle)" unit="deg" description="side-stay plane angle: B and H turned about OA (right-handed about O to A), so the plane OAB turns about OA"/>
  <mlg:parameter name="m1" value="$(arg m1)" unit="kg" min="0" description="mass of the main strut, link 1 (Table 1)"/>
  <mlg:parameter name="m2" value="$(arg m2)" unit="kg" min="0" description="mass of the upper side-stay, link 2 (Table 1)"/>
  <mlg:parameter name="m3" value="$(arg m3)" unit="kg" min="0" description="mass of the lower side-stay, link 3 (Table 1)"/>
  <mlg:parameter name="m4" value="$(arg m4)" unit="kg" min="0" description="mass of the lower lock link, link 4 (Table 1)"/>
  <mlg:parameter name="m5" value="$(arg m5)" unit="kg" min="0" description="mass of the upper lock link, link 5 (Table 1)"/>
  <mlg:move joint="side_stay_fold" by="delta_A_x delta_A_y delta_A_z" axis_through="strut_hinge"/>
  <mlg:move loop="B" link="strut" by="delta_B_x delta_B_y delta_B_z"/>
  <mlg:length link="lock_link_lower" to="lock_knee" length="l4"/>
  <mlg:length link="lock_link_upper" to="H" length="l5"/>
  <mlg:turn link="strut" loops="B H" about="side_stay_fold" angle="side_stay_plane_angle"/>
  <mlg:mass link="strut" mass="m1"/>
  <mlg:mass link="side_stay_upper" mass="m2"/>
  <mlg:mass link="side_stay_lower" mass="m3"/>
  <mlg:mass link="lock_link_lower" mass="m4"/>
  <mlg:mass link="lock_link_upper" mass="m5"/>

  <!-- Lock spring between the upper side-stay and the lower lock link (paper eq. 7).
       Each end: point = from + distance * unit(toward - from), in the link's frame, where from/toward
       name a joint of that link (its own or a child), a loop_joint end on it, or "com". -->
  <mlg:spring name="lock_spring" stiffness="k" free_length="l_u">
    <mlg:end link="side_stay_upper" from="com" toward="side_stay_swing" distance="s_u"/>
    <mlg:end link="lock_link_lower" from="lock_joint" toward="lock_knee" distance="s_l"/>
  </mlg:spring>

  <!-- Unlock actuator between the same two links (paper eq. 8).  action="push": a positive force
       drives the two ends apart ("pull" draws them together).  Its ends sit close to the spring's,
       so only a push can oppose the spring and unlock (docs/model.md).  The reference points of
       u_u and u_l are the calibrated reading (docs/calibration.md): u_u from the CG of link 2
       towards the knee, u_l from the lock knee towards P.  The appendix's literal reading
       (C3: towards A; C4: from the centre of link 4 towards P) is
       toward="side_stay_swing" / from="com" toward="lock_joint". -->
  <mlg:actuator name="unlock_actuator" force="F_u" action="push">
    <mlg:end link="side_stay_upper" from="com" toward="side_stay_knee" distance="u_u"/>
    <mlg:end link="lock_link_lower" from="lock_knee" toward="lock_joint" distance="u_l"/>
  </mlg:actuator>

  <!-- Retraction actuator: a moment about OX on the strut, conjugate to theta1 (paper eq. 9). -->
  <mlg:joint_moment name="retraction_actuator" joint="strut_hinge" moment="M_act"/>

  <!-- Up-lock: it catches the strut at theta1 = theta1_retracted, the end of the retraction stage. -->
  <mlg:uplock joint="strut_hinge" angle="theta1_retracted"/>

  <!-- Over-centre angle theta_ov = theta4 - theta5: the signed angle, about the lock knee's axis,
       from the upper lock link (H -> E) to the lower one (E -> P).  Zero when the lock links are
       straight; positive = above over-centre. -->
  <mlg:overcentre_angle lower_link="lock_link_lower" upper_link="lock_link_upper" knee="lock_knee"/>

  <!-- Lock-link stops: a unilateral limit on theta_ov, imposed after the equilibrium (paper Sec. II.C). -->
  <mlg:stop name="lock_link_stop" coordinate="overcentre_angle" lower="stop_angle"/>

  <!-- Inputs of the paper's own formulation (mlg_pin.paper_model): its local side-stay frame
       T'_g-l by the Euler angles of Table 1, X-Y'-Z'' order. -->
  <mlg:paper_frame euler="$(arg alpha_gl) $(arg beta_gl) $(arg gamma_gl)" unit="deg"/>
</robot>
