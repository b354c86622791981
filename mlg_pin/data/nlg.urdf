<?xml version="1.0" ?>
<!-- Generated from nlg.urdf.xacro by xacro: edit the xacro and run `make urdf`, not this file. -->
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
<robot name="nose_landing_gear" xmlns:mlg="urn:mlg-pin">
  <material name="strut_grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="stay_blue"><color rgba="0.20 0.40 0.75 1"/></material>
  <material name="lock_orange"><color rgba="0.95 0.55 0.10 1"/></material>
  <material name="airframe_dark"><color rgba="0.25 0.25 0.28 1"/></material>
  <link name="airframe">
    <visual>
      <!-- the bay's roof beam from the trunnion O to the drag-stay hinge D -->
      <origin xyz="0.6808440362575201 0 0.16263885849503637" rpy="0 1.3363122349979708 0"/>
      <geometry><box size="0.08 0.08 1.3999999999999997"/></geometry>
      <material name="airframe_dark"/>
    </visual>
  </link>
  <!-- Link 1, the shock strut with its wheels: theta1 about +Y at O, positive retracts (the
       wheel forward and up). -->
  <joint name="strut_hinge" type="revolute">
    <parent link="airframe"/>
    <child link="strut"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="2.0" effort="1e6" velocity="1"/>
  </joint>
  <link name="strut">
    <inertial>
      <!-- slender rod pivot-to-axle about the CG -->
      <origin xyz="0 0 1.0" rpy="0 0 0"/>
      <mass value="150"/>
      <inertia ixx="32.00000000000001" ixy="0" ixz="0" iyy="32.00000000000001" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <!-- shock strut, pivot to axle -->
      <origin xyz="0 0 0.8" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="1.6"/></geometry>
      <material name="strut_grey"/>
    </visual>
    <visual>
      <!-- lug to the drag stay's point C -->
      <origin xyz="0.15 0 0.6" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.3"/></geometry>
      <material name="strut_grey"/>
    </visual>
    <visual>
      <!-- twin wheels at the axle, axle along Y -->
      <origin xyz="0 0 1.6" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.33" length="0.45"/></geometry>
      <material name="airframe_dark"/>
    </visual>
  </link>
  <joint name="drag_stay_pivot" type="revolute">
    <parent link="airframe"/>
    <child link="drag_stay_upper"/>
    <origin xyz="1.3616880725150402 0 0.32527771699007274" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.2" upper="3.2" effort="1e6" velocity="1"/>
  </joint>
  <link name="drag_stay_upper">
    <inertial>
      <origin xyz="-0.2662314152863016 0 0.06889001026747497" rpy="0 0 0"/>
      <mass value="12"/>
      <inertia ixx="0.01898333405861126" ixy="0" ixz="0.07336273973039086" iyy="0.30250000000000005" iyz="0" izz="0.2835166659413888"/>
    </inertial>
    <visual>
      <!-- a cylinder's axis is its Z: turned about Y onto d -->
      <origin xyz="-0.2662314152863016 0 0.06889001026747497" rpy="0 -1.3175902105379576 0"/>
      <geometry><cylinder radius="0.04" length="0.55"/></geometry>
      <material name="stay_blue"/>
    </visual>
  </link>
  <joint name="drag_stay_knee" type="revolute">
    <parent link="drag_stay_upper"/>
    <child link="drag_stay_lower"/>
    <origin xyz="-0.5324628305726032 0 0.13778002053494992" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.2" upper="3.2" effort="1e6" velocity="1"/>
  </joint>
  <link name="drag_stay_lower">
    <inertial>
      <origin xyz="-0.2646126209712184 0 0.06847113123748866" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="0.015627652709804672" ixy="0" ixz="0.06039441832538713" iyy="0.24902711663399701" iyz="0" izz="0.23339946392419236"/>
    </inertial>
    <visual>
      <!-- a cylinder's axis is its Z: turned about Y onto d -->
      <origin xyz="-0.2646126209712184 0 0.06847113123748866" rpy="0 -1.3175902105379576 0"/>
      <geometry><cylinder radius="0.04" length="0.546655778310992"/></geometry>
      <material name="stay_blue"/>
    </visual>
  </link>
  <joint name="lock_joint" type="revolute">
    <parent link="drag_stay_upper"/>
    <child link="lock_link_lower"/>
    <origin xyz="-0.35136543950392474 0 0.039272483015640514" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.2" upper="3.2" effort="1e6" velocity="1"/>
  </joint>
  <link name="lock_link_lower">
    <inertial>
      <origin xyz="-0.0851685992871361 0 0.042086930221474195" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.0017713096954672409" ixy="0" ixz="0.0035844848952583937" iyy="0.009025" iyz="0" izz="0.007253690304532762"/>
    </inertial>
    <visual>
      <!-- a cylinder's axis is its Z: turned about Y onto d -->
      <origin xyz="-0.0851685992871361 0 0.042086930221474195" rpy="0 -1.111831479488128 0"/>
      <geometry><cylinder radius="0.025" length="0.19"/></geometry>
      <material name="lock_orange"/>
    </visual>
  </link>
  <joint name="lock_knee" type="revolute">
    <parent link="lock_link_lower"/>
    <child link="lock_link_upper"/>
    <origin xyz="-0.1703371985742722 0 0.08417386044294839" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.2" upper="3.2" effort="1e6" velocity="1"/>
  </joint>
  <link name="lock_link_upper">
    <inertial>
      <origin xyz="-0.10845424819381055 0 0.008014895427598534" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="6.423854871534092e-05" ixy="0" ixz="0.0008692494579522089" iyy="0.0118265625" iyz="0" izz="0.01176232395128466"/>
    </inertial>
    <visual>
      <!-- a cylinder's axis is its Z: turned about Y onto d -->
      <origin xyz="-0.10845424819381055 0 0.008014895427598534" rpy="0 -1.4970292555753781 0"/>
      <geometry><cylinder radius="0.025" length="0.2175"/></geometry>
      <material name="lock_orange"/>
    </visual>
  </link>
  <!-- ===================== closed loops (Isaac Sim URDF importer convention) ===================== -->
  <!-- C: the lower arm pinned to the strut.  Planar: the component along Y is dropped. -->
  <loop_joint name="C" type="spherical" mlg:redundant_axis_of="drag_stay_knee">
    <link1 link="drag_stay_lower" xyz="-0.529225241942437 0 0.13694226247497732" rpy="0 0 0"/>
    <link2 link="strut" xyz="0.3 0 0.6" rpy="0 0 0"/>
  </loop_joint>
  <!-- H: the upper lock link pinned to the lower arm.  Planar: the component along Y is dropped. -->
  <loop_joint name="H" type="spherical" mlg:redundant_axis_of="lock_knee">
    <link1 link="lock_link_upper" xyz="-0.2169084963876211 0 0.016029790855197068" rpy="0 0 0"/>
    <link2 link="drag_stay_lower" xyz="-0.2061483038932148 0 0.0016961137788360503" rpy="0 0 0"/>
  </loop_joint>
  <!-- ===================== mlg-pin extensions ===================== -->
  <!-- gravity times the load factor n (default 1): the up-lock's holding margin is the n at
       which its stop reaction reaches zero -->
  <mlg:gravity xyz="0 0 9.81" load_factor="n"/>
  <mlg:parameter name="k" value="28000" unit="N/m" min="0" description="lock spring stiffness"/>
  <mlg:parameter name="l_u" value="0.20" unit="m" min="0" description="lock spring free (unstrained) length"/>
  <mlg:parameter name="s_u" value="-0.015" unit="m" description="spring upper end: distance from the CG of the upper drag-stay arm towards D"/>
  <mlg:parameter name="s_l" value="-0.055" unit="m" description="spring lower end: distance from the lock joint P along the lower lock link towards the lock knee"/>
  <mlg:parameter name="u_u" value="0.21" unit="m" description="unlock actuator upper end: distance from the CG of the upper drag-stay arm towards the knee"/>
  <mlg:parameter name="u_l" value="-0.035" unit="m" description="unlock actuator lower end: distance from the lock knee along the lower lock link towards P"/>
  <mlg:parameter name="F_u" value="0" unit="N" description="unlock actuator force (positive drives the lock links above over-centre)"/>
  <mlg:parameter name="M_act" value="0" unit="N*m" description="retraction actuator moment on the strut hinge (positive retracts)"/>
  <mlg:parameter name="stop_angle" value="-10" unit="deg" description="lock-link stop: lowest over-centre angle allowed (both locks)"/>
  <mlg:parameter name="theta1_down" value="0" unit="deg" description="strut angle near which the down-lock is assembled"/>
  <mlg:parameter name="theta1_up" value="100" unit="deg" description="strut angle near which the up-lock is assembled (the stowed gear)"/>
  <mlg:parameter name="n" value="1" unit="1" description="load factor: gravity times n"/>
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
