<?xml version="1.0"?>
<!--
  A nose landing gear whose one pair of lock links holds it both down (the down-lock) and
  stowed (the up-lock): the second gear of mlg-pin (issue 22).  urdf/nlg.urdf.xacro is its one
  source; urdf/nlg.urdf is generated from it (`make urdf`).

  REPRESENTATIVE, NOT MEASURED.  The geometry is a regional-jet-class nose gear drawn for this
  package, not the gear of Knowles, Lowenberg, Neild and Krauskopf (Proc. R. Soc. A 470:20140332,
  2014), whose dimensions are not published in a form that can be copied here, and not any
  manufacturer's drawing.  Its sizes are those issue 22 gives for the class (CRJ700 / E175
  regional jets, whose nose gears retract forward): a twin-wheel shock strut about 1.6 m from
  the trunnion to the axle, about 150 kg with its wheels and tyres (taken here with its CG 1.0 m
  from the trunnion, the wheels' mass at the axle pulling it below mid-strut), retracting
  through about 100 deg.  These are class estimates, not a manufacturer's figures.  Drag-stay
  arms, lock links, spring and actuator are sized so that the two locks behave as issue 22 asks
  (see "What it was designed to do" below), with the main gear's Table 1 (Yin et al., J.
  Aircraft 54(6), 2017) as the scale of the lock's parts and of its unlock force.

  Frame (docs/model.md): O the strut's trunnion (pivot), X forward, Z vertically DOWN, Y to
  starboard (right-handed); gravity is +Z times the load factor n (<mlg:gravity>).  The gear is
  planar: every point has Y = 0 and every hinge axis is along Y.  SI units, radians (a
  <mlg:parameter> may say unit="deg"; it is converted).

  Mechanism (one degree of freedom):
    strut        turns about +Y at O by theta1 (strut_hinge); 0 = down, the strut vertical;
                 theta1 > 0 swings the wheel forward and up (retraction), to about 100 deg stowed.
    drag stay    two arms: upper from the airframe point D to the knee K (la), lower from K to
                 the strut point C (lb), closed on the strut at C by <loop_joint name="C">.
    lock links   lower lock link from P (on the upper arm) to the lock knee E (l4), upper from E
                 to H (on the lower arm, l5), closed at H by <loop_joint name="H">.  P and H sit on
                 the two arms of the knee, so the lock links see the knee angle only: the SAME
                 links and the same stop lock the stay at both ends of the stroke.
    lock spring  upper arm to lower lock link; unlock actuator: the same two links (as the main
                 gear's); retraction actuator: a moment on strut_hinge.
  D lies on the bisector of C's two end positions (theta1 = 0 and theta1 = stroke), at d_OD from
  O, farther than C: C passes the line D-O on D's side at mid-stroke, so |DC| is largest at both
  ends of the stroke and smallest in between.  lb = |D C(0)| - la, so the stay is exactly
  straight at theta1 = 0 and at theta1 = stroke and folds (knee moving down, into the bay) in
  between.

  Zero pose (all joint angles 0): theta1 = 0, the stay straight, the lock links on the stop's
  side of straight ("below over-centre", theta_ov < 0).  Every link frame is parallel to the
  world frame in the zero pose, so every xyz below is a world vector at theta1 = 0:
    u = (C - D)/|C - D| (the stay's axis), nrm = u turned +90 deg about +Y;
    K = D + la u;  P = K - P_along u + P_offset nrm;  H = K + H_along u + H_offset nrm;
    E: |E - P| = l4, |H - E| = l5, on the stop's side.
  P_offset and H_offset are negative: P and H sit on the side the knee moves to when the stay
  is pushed past straight (up), so |PH| is largest with the stay bent 2 atan(0.05/0.2) = 28 deg
  that way and falls monotonically as the stay folds for retraction.  l4 + l5 is a little more
  than |PH| with the stay straight: the lock links are straight (theta_ov = 0) with the stay
  10.6 deg past straight, and the stay is straight at theta_ov = -22.1 deg (the zero pose) and
  +22.1 deg.  The stop holds the links at theta_ov = -10 deg, between the two: on it the stay is
  7.9 deg past straight, so a load that folds the stay (towards mid-stroke) first bends it
  further past straight, towards the links' straight line: off the stop.

  What it was designed to do (numbers from tests/test_nlg_closed_form.py's closed form, which
  owes nothing to mlg-pin; `mlg check` on this file shows them from the model):
  - both locked states hold at M_act = 0, F_u = 0, n = 1: the stop reaction is 85.5 N*m at the
    down-lock (theta1 = 0.23 deg) and 36.2 N*m at the up-lock (theta1 = 99.77 deg);
  - the stay's own weight presses the down-lock onto its stop; at the up-lock the stowed strut's
    weight pulls the lock links off their stop (through the stay in compression: gravity swings
    the strut down, C towards D, which bends the stay further past straight, towards the links'
    straight line), so the up-lock's holding margin over n is finite: its stop reaction reaches
    zero at n = 2.38 with F_u = 0;
  - a retraction moment unloads the down-lock's stop and an extension moment the up-lock's
    (<mlg:locked_state unlocks_toward>);
  - the unlock needs a few kN, like the main gear's 4.3 kN: the critical unlock force (the cusp
    of the fold locus) is 2.47 kN at theta_ov = 49.3 deg for the down-lock and 2.66 kN at 50.0 deg
    for the up-lock.
  The lock spring works in compression: its ends are 23 to 83 mm apart over the stroke against a
  free length of 200 mm (59 mm on the stop, 3.9 kN).  That is a preloaded spring cartridge's
  load, not a catalogue coil's travel: with this short lock (links about half the main
  gear's) no tension spring along the links found by a search of the attachments gave a fold
  locus that mlg-pin's cusp solve starts from (positive just past the straight stay) together
  with the holding margin above.

  Force elements and parameters are <mlg:*> extension elements (namespace urn:mlg-pin; see
  mlg_pin/model/description.py); Pinocchio and yourdfpy ignore them.  An attribute that names a
  <mlg:parameter> takes its value, so a study can vary it; anything else must be a number.
-->
<robot name="nose_landing_gear" xmlns:mlg="urn:mlg-pin" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <!-- xacro:arg_unit: the unit a bare number of each arg is in and its range (read by mlg-pin,
       writes nothing into the URDF); see urdf/mlg.urdf.xacro. -->
  <xacro:macro name="arg_unit" params="arg unit low:=none high:=none above:=none"/>
  <!-- ===== hard points at theta1 = 0 (m; Y = 0 for all) ===== -->
  <!-- O: the strut's trunnion, the world origin -->
  <xacro:arg name="O_x" default="0"/> <xacro:arg_unit arg="O_x" unit="m" low="-100" high="100"/>
  <xacro:arg name="O_z" default="0"/> <xacro:arg_unit arg="O_z" unit="m" low="-100" high="100"/>
  <!-- C: the drag stay's lug on the strut, forward of the strut's axis -->
  <xacro:arg name="C_x" default="0.30"/> <xacro:arg_unit arg="C_x" unit="m" low="-100" high="100"/>
  <xacro:arg name="C_z" default="0.60"/> <xacro:arg_unit arg="C_z" unit="m" low="-100" high="100"/>
  <!-- D: |OD| along the bisector of C's two end positions (the stroke) -->
  <xacro:arg name="d_OD" default="1.40"/> <xacro:arg_unit arg="d_OD" unit="m" above="0"/>
  <xacro:arg name="stroke" default="100"/> <xacro:arg_unit arg="stroke" unit="deg" above="0" high="180"/>
  <!-- strut: pivot to axle (CRJ700/E175 class), its CG from the pivot along its axis (strut and
       wheels together) -->
  <xacro:arg name="l_axle" default="1.60"/> <xacro:arg_unit arg="l_axle" unit="m" above="0"/>
  <xacro:arg name="l_cg" default="1.00"/> <xacro:arg_unit arg="l_cg" unit="m" above="0"/>
  <!-- drag stay: upper arm D to K (the lower arm is |DC| - la) -->
  <xacro:arg name="la" default="0.55"/> <xacro:arg_unit arg="la" unit="m" above="0"/>
  <!-- lock-link pivots on the two arms: along each arm from the knee, and off its axis -->
  <xacro:arg name="P_along" default="0.20"/> <xacro:arg_unit arg="P_along" unit="m" above="0"/>
  <xacro:arg name="P_offset" default="-0.05"/> <xacro:arg_unit arg="P_offset" unit="m" low="-1" high="1"/>
  <xacro:arg name="H_along" default="0.20"/> <xacro:arg_unit arg="H_along" unit="m" above="0"/>
  <xacro:arg name="H_offset" default="-0.05"/> <xacro:arg_unit arg="H_offset" unit="m" low="-1" high="1"/>
  <!-- lock links: lower P to E, upper E to H -->
  <xacro:arg name="l4" default="0.19"/> <xacro:arg_unit arg="l4" unit="m" above="0"/>
  <xacro:arg name="l5" default="0.2175"/> <xacro:arg_unit arg="l5" unit="m" above="0"/>
  <!-- masses (kg): strut with wheels, upper and lower arm, lower and upper lock link -->
  <xacro:arg name="m1" default="150"/> <xacro:arg_unit arg="m1" unit="kg" above="0"/>
  <xacro:arg name="m2" default="12"/> <xacro:arg_unit arg="m2" unit="kg" above="0"/>
  <xacro:arg name="m3" default="10"/> <xacro:arg_unit arg="m3" unit="kg" above="0"/>
  <xacro:arg name="m4" default="3"/> <xacro:arg_unit arg="m4" unit="kg" above="0"/>
  <xacro:arg name="m5" default="3"/> <xacro:arg_unit arg="m5" unit="kg" above="0"/>
  <!-- lock spring and unlock actuator (the main gear's arrangement, docs/model.md) -->
  <xacro:arg name="k" default="28000"/> <xacro:arg_unit arg="k" unit="N/m" low="0"/>
  <xacro:arg name="l_u" default="0.20"/> <xacro:arg_unit arg="l_u" unit="m" above="0"/>
  <xacro:arg name="s_u" default="-0.015"/> <xacro:arg_unit arg="s_u" unit="m" low="-100" high="100"/>
  <xacro:arg name="s_l" default="-0.055"/> <xacro:arg_unit arg="s_l" unit="m" low="-100" high="100"/>
  <xacro:arg name="u_u" default="0.21"/> <xacro:arg_unit arg="u_u" unit="m" low="-100" high="100"/>
  <xacro:arg name="u_l" default="-0.035"/> <xacro:arg_unit arg="u_l" unit="m" low="-100" high="100"/>
  <!-- loads of an evaluation, the stop, the two ends of the stroke, gravity -->
  <xacro:arg name="F_u" default="0"/> <xacro:arg_unit arg="F_u" unit="N"/>
  <xacro:arg name="M_act" default="0"/> <xacro:arg_unit arg="M_act" unit="N*m"/>
  <xacro:arg name="stop_angle" default="-10"/> <xacro:arg_unit arg="stop_angle" unit="deg" low="-180" high="180"/>
  <xacro:arg name="theta1_down" default="0"/> <xacro:arg_unit arg="theta1_down" unit="deg" low="-180" high="180"/>
  <xacro:arg name="theta1_up" default="100"/> <xacro:arg_unit arg="theta1_up" unit="deg" low="-180" high="180"/>
  <xacro:arg name="n" default="1"/> <xacro:arg_unit arg="n" unit="1"/>
  <xacro:arg name="g" default="9.81"/> <xacro:arg_unit arg="g" unit="m/s^2" low="0"/>

  <!-- ===== derived geometry: world vectors at theta1 = 0 as [x, z] ===== -->
  <xacro:property name="O" value="${[float(xacro.arg('O_x')), float(xacro.arg('O_z'))]}"/>
  <xacro:property name="C" value="${[float(xacro.arg('C_x')), float(xacro.arg('C_z'))]}"/>
  <xacro:property name="la" value="$(arg la)"/>
  <xacro:property name="l4" value="$(arg l4)"/>
  <xacro:property name="l5" value="$(arg l5)"/>
  <!-- a turn about +Y by t: [x, z] -> [x cos t + z sin t, -x sin t + z cos t] (Z towards X) -->
  <xacro:property name="half" value="${radians(float(xacro.arg('stroke'))) / 2}"/>
  <xacro:property name="oc" value="${[C[0] - O[0], C[1] - O[1]]}"/>
  <xacro:property name="rC" value="${sqrt(oc[0]**2 + oc[1]**2)}"/>
  <xacro:property name="sD" value="${float(xacro.arg('d_OD')) / rC}"/>
  <!-- D = O + d_OD * unit(OC) turned by half the stroke -->
  <xacro:property name="D" value="${[O[0] + sD*(oc[0]*cos(half) + oc[1]*sin(half)), O[1] + sD*(-oc[0]*sin(half) + oc[1]*cos(half))]}"/>
  <xacro:property name="lDC" value="${sqrt((C[0] - D[0])**2 + (C[1] - D[1])**2)}"/>
  <xacro:property name="lb" value="${lDC - la}"/>
  <xacro:property name="u" value="${[(C[0] - D[0]) / lDC, (C[1] - D[1]) / lDC]}"/>
  <xacro:property name="nrm" value="${[u[1], -u[0]]}"/>
  <xacro:property name="K" value="${[D[0] + la*u[0], D[1] + la*u[1]]}"/>
  <xacro:property name="P" value="${[K[i] - float(xacro.arg('P_along'))*u[i] + float(xacro.arg('P_offset'))*nrm[i] for i in python.range(2)]}"/>
  <xacro:property name="H" value="${[K[i] + float(xacro.arg('H_along'))*u[i] + float(xacro.arg('H_offset'))*nrm[i] for i in python.range(2)]}"/>
  <!-- E: the lock links' triangle on P-H, on the stop's side: the path H -> E -> P turns by
       +theta_s about +Y at E (theta_s by the cosine law; theta_ov = -theta_s, the lock knee's
       axis being -Y), so E is H + l5 unit(P - H) turned by -atan2(l4 sin, l5 + l4 cos) -->
  <xacro:property name="lPH" value="${sqrt((P[0] - H[0])**2 + (P[1] - H[1])**2)}"/>
  <!-- lock links that cannot span P-H with the stay straight cannot lock it: refused, named -->
  <xacro:if value="${not (fabs(l4 - l5) &lt;= lPH &lt;= l4 + l5)}">
    ${xacro.fatal('the lock links cannot span P-H with the stay straight: |PH| = %.4f m, outside |l4 - l5| = %.4f m to l4 + l5 = %.4f m' % (lPH, fabs(l4 - l5), l4 + l5))}
  </xacro:if>
  <xacro:property name="ths" value="${acos((lPH**2 - l4**2 - l5**2) / (2*l4*l5))}"/>
  <xacro:property name="bE" value="${atan2(l4*sin(ths), l5 + l4*cos(ths))}"/>
  <xacro:property name="eHP" value="${[(P[0] - H[0]) / lPH, (P[1] - H[1]) / lPH]}"/>
  <xacro:property name="E" value="${[H[0] + l5*(eHP[0]*cos(bE) - eHP[1]*sin(bE)), H[1] + l5*(eHP[0]*sin(bE) + eHP[1]*cos(bE))]}"/>
  <!-- the strut's axis at theta1 = 0: straight down from O -->
  <xacro:property name="l_axle" value="$(arg l_axle)"/>
  <xacro:property name="l_cg" value="$(arg l_cg)"/>

  <!-- a slender rod of mass m from the link frame along the unit [x, z] vector d, length l: CG at
       its middle, I = m l^2/12 (1 - d d^T) ("or 0" writes an exact zero, or -0.0, as 0) -->
  <xacro:macro name="rod" params="name m l d radius material">
    <xacro:property name="j" value="${m * l**2 / 12}"/>
    <link name="${name}">
      <inertial>
        <origin xyz="${l/2*d[0]} 0 ${l/2*d[1]}" rpy="0 0 0"/>
        <mass value="${m}"/>
        <inertia ixx="${j*(1 - d[0]**2) or 0}" ixy="0" ixz="${-j*d[0]*d[1] or 0}" iyy="${j}" iyz="0" izz="${j*(1 - d[1]**2) or 0}"/>
      </inertial>
      <visual>  <!-- a cylinder's axis is its Z: turned about Y onto d -->
        <origin xyz="${l/2*d[0]} 0 ${l/2*d[1]}" rpy="0 ${atan2(d[0], d[1])} 0"/>
        <geometry><cylinder radius="${radius}" length="${l}"/></geometry>
        <material name="${material}"/>
      </visual>
    </link>
  </xacro:macro>
  <!-- a revolute joint about +-Y at the [x, z] offset xz from the parent's frame -->
  <xacro:macro name="hinge" params="name parent child xz axis">
    <joint name="${name}" type="revolute">
      <parent link="${parent}"/>
      <child link="${child}"/>
      <origin xyz="${xz[0] or 0} 0 ${xz[1] or 0}" rpy="0 0 0"/>
      <axis xyz="0 ${axis} 0"/>
      <limit lower="-3.2" upper="3.2" effort="1e6" velocity="1"/>
    </joint>
  </xacro:macro>

  <material name="strut_grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="stay_blue"><color rgba="0.20 0.40 0.75 1"/></material>
  <material name="lock_orange"><color rgba="0.95 0.55 0.10 1"/></material>
  <material name="airframe_dark"><color rgba="0.25 0.25 0.28 1"/></material>

  <link name="airframe">
    <visual>  <!-- the bay's roof beam from the trunnion O to the drag-stay hinge D -->
      <origin xyz="${(O[0] + D[0])/2} 0 ${(O[1] + D[1])/2}" rpy="0 ${atan2(D[0] - O[0], D[1] - O[1])} 0"/>
      <geometry><box size="0.08 0.08 ${sqrt((D[0] - O[0])**2 + (D[1] - O[1])**2)}"/></geometry>
      <material name="airframe_dark"/>
    </visual>
  </link>

  <!-- Link 1, the shock strut with its wheels: theta1 about +Y at O, positive retracts (the
       wheel forward and up). -->
  <joint name="strut_hinge" type="revolute">
    <parent link="airframe"/>
    <child link="strut"/>
    <origin xyz="${O[0] or 0} 0 ${O[1] or 0}" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="2.0" effort="1e6" velocity="1"/>
  </joint>
  <link name="strut">
    <inertial>  <!-- slender rod pivot-to-axle about the CG -->
      <origin xyz="0 0 ${l_cg}" rpy="0 0 0"/>
      <mass value="$(arg m1)"/>
      <inertia ixx="${float(xacro.arg('m1')) * l_axle**2 / 12}" ixy="0" ixz="0" iyy="${float(xacro.arg('m1')) * l_axle**2 / 12}" iyz="0" izz="0"/>
    </inertial>
    <visual>  <!-- shock strut, pivot to axle -->
      <origin xyz="0 0 ${l_axle/2}" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="${l_axle}"/></geometry>
      <material name="strut_grey"/>
    </visual>
    <visual>  <!-- lug to the drag stay's point C -->
      <origin xyz="${oc[0]/2} 0 ${oc[1]}" rpy="0 ${pi/2} 0"/>
      <geometry><cylinder radius="0.03" length="${fabs(oc[0]) or 0.01}"/></geometry>
      <material name="strut_grey"/>
    </visual>
    <visual>  <!-- twin wheels at the axle, axle along Y -->
      <origin xyz="0 0 ${l_axle}" rpy="${pi/2} 0 0"/>
      <geometry><cylinder radius="0.33" length="0.45"/></geometry>
      <material name="airframe_dark"/>
    </visual>
  </link>

  <!-- Drag stay: upper arm la from D to the knee K, lower arm lb from K to C. -->
  <xacro:hinge name="drag_stay_pivot" parent="airframe" child="drag_stay_upper" xz="${D}" axis="1"/>
  <xacro:rod name="drag_stay_upper" m="$(arg m2)" l="${la}" d="${u}" radius="0.04" material="stay_blue"/>
  <xacro:hinge name="drag_stay_knee" parent="drag_stay_upper" child="drag_stay_lower" xz="${[K[0] - D[0], K[1] - D[1]]}" axis="1"/>
  <xacro:rod name="drag_stay_lower" m="$(arg m3)" l="${lb}" d="${u}" radius="0.04" material="stay_blue"/>

  <!-- Lock links: the lower from P (on the upper arm) to the lock knee E, the upper from E to H
       (on the lower arm). -->
  <xacro:hinge name="lock_joint" parent="drag_stay_upper" child="lock_link_lower" xz="${[P[0] - D[0], P[1] - D[1]]}" axis="1"/>
  <xacro:rod name="lock_link_lower" m="$(arg m4)" l="${l4}" d="${[(E[0] - P[0]) / l4, (E[1] - P[1]) / l4]}" radius="0.025" material="lock_orange"/>
  <!-- The lock knee's axis, -Y, orients theta_ov (the signed angle about it from H->E to E->P):
       negative on the stop's side, positive on the side the unlock actuator drives the links to. -->
  <xacro:hinge name="lock_knee" parent="lock_link_lower" child="lock_link_upper" xz="${[E[0] - P[0], E[1] - P[1]]}" axis="-1"/>
  <xacro:rod name="lock_link_upper" m="$(arg m5)" l="${l5}" d="${[(H[0] - E[0]) / l5, (H[1] - E[1]) / l5]}" radius="0.025" material="lock_orange"/>

  <!-- ===================== closed loops (Isaac Sim URDF importer convention) ===================== -->
  <!-- C: the lower arm pinned to the strut.  Planar: the component along Y is dropped. -->
  <loop_joint name="C" type="spherical" mlg:redundant_axis_of="drag_stay_knee">
    <link1 link="drag_stay_lower" xyz="${C[0] - K[0]} 0 ${C[1] - K[1]}" rpy="0 0 0"/>
    <link2 link="strut" xyz="${oc[0]} 0 ${oc[1]}" rpy="0 0 0"/>
  </loop_joint>
  <!-- H: the upper lock link pinned to the lower arm.  Planar: the component along Y is dropped. -->
  <loop_joint name="H" type="spherical" mlg:redundant_axis_of="lock_knee">
    <link1 link="lock_link_upper" xyz="${H[0] - E[0]} 0 ${H[1] - E[1]}" rpy="0 0 0"/>
    <link2 link="drag_stay_lower" xyz="${H[0] - K[0]} 0 ${H[1] - K[1]}" rpy="0 0 0"/>
  </loop_joint>

  <!-- ===================== mlg-pin extensions ===================== -->
  <!-- gravity times the load factor n (default 1): the up-lock's holding margin is the n at
       which its stop reaction reaches zero -->
  <mlg:gravity xyz="0 0 $(arg g)" load_factor="n"/>

  <mlg:parameter name="k" value="$(arg k)" unit="N/m" min="0" description="lock spring stiffness"/>
  <mlg:parameter name="l_u" value="$(arg l_u)" unit="m" min="0" description="lock spring free (unstrained) length"/>
  <mlg:parameter name="s_u" value="$(arg s_u)" unit="m" description="spring upper end: distance from the CG of the upper drag-stay arm towards D"/>
  <mlg:parameter name="s_l" value="$(arg s_l)" unit="m" description="spring lower end: distance from the lock joint P along the lower lock link towards the lock knee"/>
  <mlg:parameter name="u_u" value="$(arg u_u)" unit="m" description="unlock actuator upper end: distance from the CG of the upper drag-stay arm towards the knee"/>
  <mlg:parameter name="u_l" value="$(arg u_l)" unit="m" description="unlock actuator lower end: distance from the lock knee along the lower lock link towards P"/>
  <mlg:parameter name="F_u" value="$(arg F_u)" unit="N" description="unlock actuator force (positive drives the lock links above over-centre)"/>
  <mlg:parameter name="M_act" value="$(arg M_act)" unit="N*m" description="retraction actuator moment on the strut hinge (positive retracts)"/>
  <mlg:parameter name="stop_angle" value="$(arg stop_angle)" unit="deg" description="lock-link stop: lowest over-centre angle allowed (both locks)"/>
  <mlg:parameter name="theta1_down" value="$(arg theta1_down)" unit="deg" description="strut angle near which the down-lock is assembled"/>
  <mlg:parameter name="theta1_up" value="$(arg theta1_up)" unit="deg" description="strut angle near which the up-lock is assembled (the stowed gear)"/>
  <mlg:parameter name="n" value="$(arg n)" unit="1" description="load factor: gravity times n"/>

  <!-- Lock spring between the upper drag-stay arm and the lower lock link.  Each end: point =
       from + distance * unit(toward - from), in the link's frame. -->
  <mlg:spring name="lock_spring" stiffness="k" free_length="l_u">
    <mlg:end link="drag_stay_upper" from="com" toward="drag_stay_pivot" distance="s_u"/>
    <mlg:end link="lock_link_lower" from="lock_joint" toward="lock_knee" distance="s_l"/>
  </mlg:spring>

  <!-- Unlock actuator between the same two links; a positive force pushes its ends apart, which
       drives the lock links off the stop, through straight. -->
  <mlg:actuator name="unlock_actuator" force="F_u" action="push">
    <mlg:end link="drag_stay_upper" from="com" toward="drag_stay_knee" distance="u_u"/>
    <mlg:end link="lock_link_lower" from="lock_knee" toward="lock_joint" distance="u_l"/>
  </mlg:actuator>

  <!-- Retraction actuator: a moment about +Y on the strut, conjugate to theta1. -->
  <mlg:joint_moment name="retraction_actuator" joint="strut_hinge" moment="M_act" role="retraction"/>

  <!-- Over-centre angle theta_ov: the signed angle about the lock knee's axis from the upper
       lock link (H -> E) to the lower one (E -> P); 0 with the links straight. -->
  <mlg:overcentre_angle lower_link="lock_link_lower" upper_link="lock_link_upper" knee="lock_knee"/>

  <!-- The lock links' stop: a unilateral limit on theta_ov, imposed after the equilibrium. -->
  <mlg:stop name="lock_link_stop" coordinate="overcentre_angle" lower="stop_angle"/>

  <!-- one element per locked state of the lock links: they rest on the named stop, in the
       assembly reached from the retraction joint at the angle `near` (it picks which end of the
       stroke).  Down: a retraction moment unloads the stop; up: an extension moment (and the
       stowed strut's weight) does. -->
  <mlg:locked_state name="down_lock" stop="lock_link_stop" near="theta1_down" unlocks_toward="retraction"/>
  <mlg:locked_state name="up_lock" stop="lock_link_stop" near="theta1_up" unlocks_toward="extension"/>
</robot>
