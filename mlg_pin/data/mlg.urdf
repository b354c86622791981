<?xml version="1.0" ?>
<!-- Generated from mlg.urdf.xacro by xacro: edit the xacro and run `make urdf`, not this file. -->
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
<robot name="main_landing_gear" xmlns:mlg="urn:mlg-pin">
  <material name="strut_grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="stay_blue"><color rgba="0.20 0.40 0.75 1"/></material>
  <material name="lock_orange"><color rgba="0.95 0.55 0.10 1"/></material>
  <material name="airframe_dark"><color rgba="0.25 0.25 0.28 1"/></material>
  <link name="airframe">
    <visual>
      <!-- a short beam between the strut hinge O and the side-stay hinge A -->
      <origin xyz="0.07655 0.6039 0.14665" rpy="-0.12256205158156341 -1.3325694393016356 -1.5707963267948966"/>
      <geometry><box size="0.08 0.08 1.2522960273034487"/></geometry>
      <material name="airframe_dark"/>
    </visual>
  </link>
  <!-- Link 1, main strut: turns about OX by theta1; positive theta1 retracts the gear. -->
  <joint name="strut_hinge" type="revolute">
    <parent link="airframe"/>
    <child link="strut"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.1" upper="1.7" effort="1e6" velocity="1"/>
  </joint>
  <link name="strut">
    <inertial>
      <origin xyz="-0.7971 0.0 1.9224" rpy="0 0 0"/>
      <mass value="1300.278"/>
      <inertia ixx="1601.77855694976" ixy="0" ixz="0" iyy="1601.77855694976" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <!-- shock strut, centred on the CG -->
      <origin xyz="-0.7971 0 1.9224" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="3.8448"/></geometry>
      <material name="strut_grey"/>
    </visual>
    <visual>
      <!-- trunnion along the hinge axis -->
      <origin xyz="-0.40 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.06" length="0.9"/></geometry>
      <material name="strut_grey"/>
    </visual>
    <visual>
      <!-- bracket to the side-stay joint B -->
      <origin xyz="-0.7343999999999999 0.0659 1.6257" rpy="-2.3313162648041685 -1.5707963267948966 0.0"/>
      <geometry><cylinder radius="0.035" length="0.18192416002279635"/></geometry>
      <material name="strut_grey"/>
    </visual>
    <visual>
      <!-- bracket to the lock-link joint H -->
      <origin xyz="-0.45515 0.0111 0.2739" rpy="-3.1091431617364447 -1.5707963267948966 0.0"/>
      <geometry><cylinder radius="0.035" length="0.6842602209686021"/></geometry>
      <material name="strut_grey"/>
    </visual>
    <visual>
      <!-- wheel at the foot of the strut -->
      <origin xyz="-0.7971 0 3.6" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.55" length="0.35"/></geometry>
      <material name="airframe_dark"/>
    </visual>
  </link>
  <!-- Universal joint at A, first axis along OA: the side-stay plane turns about OA. -->
  <joint name="side_stay_fold" type="revolute">
    <parent link="airframe"/>
    <child link="side_stay_plane"/>
    <origin xyz="0.1531 1.2078 0.2933" rpy="0 0 0"/>
    <axis xyz="0.12225543854009349 0.9644684432967009 0.23420979832664546"/>
    <limit lower="-3.2" upper="3.2" effort="1e6" velocity="1"/>
  </joint>
  <link name="side_stay_plane"/>
  <!-- massless cross of the universal joint -->
  <!-- Second axis: normal to the side-stay plane OAB (A x B at theta1 = 0). -->
  <joint name="side_stay_swing" type="revolute">
    <parent link="side_stay_plane"/>
    <child link="side_stay_upper"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0.8979357434377647 -0.2080113145704384 0.3878694286323002"/>
    <limit lower="-3.2" upper="3.2" effort="1e6" velocity="1"/>
  </joint>
  <!-- Link 2, upper side-stay, l2 from A to the knee. -->
  <link name="side_stay_upper">
    <inertial>
      <origin xyz="-0.16434088803756539 -0.21439233211496164 0.26547987296466063" rpy="0 0 0"/>
      <mass value="73.197"/>
      <inertia ixx="2.841108250829176" ixy="-0.8596603670302575" ixz="1.0645088039322628" iyy="2.3785972790090844" iyz="1.3887142010561528" izz="1.7804438170367396"/>
    </inertial>
    <visual>
      <origin xyz="-0.16434088803756539 -0.21439233211496164 0.26547987296466063" rpy="0.4488207001408259 0.6793369339370994 -1.5707963267948966"/>
      <geometry><cylinder radius="0.045" length="0.7575"/></geometry>
      <material name="stay_blue"/>
    </visual>
  </link>
  <joint name="side_stay_knee" type="revolute">
    <parent link="side_stay_upper"/>
    <child link="side_stay_lower"/>
    <origin xyz="-0.32868177607513077 -0.4287846642299233 0.5309597459293213" rpy="0 0 0"/>
    <axis xyz="0.8979357434377647 -0.2080113145704384 0.3878694286323002"/>
    <limit lower="-3.2" upper="3.2" effort="1e6" velocity="1"/>
  </joint>
  <!-- Link 3, lower side-stay, l3 from the knee to B. -->
  <link name="side_stay_lower">
    <inertial>
      <origin xyz="-0.24806253647808882 -0.32361213536666295 0.400725659072994" rpy="0 0 0"/>
      <mass value="69.296"/>
      <inertia ixx="6.128211809551586" ixy="-1.8542696540692383" ixz="2.296123501005439" iyy="5.130585197215411" iyz="2.995427845637552" izz="3.840380535526339"/>
    </inertial>
    <visual>
      <origin xyz="-0.24806253647808882 -0.32361213536666295 0.400725659072994" rpy="0.4488207001408259 0.6793369339370994 -1.5707963267948966"/>
      <geometry><cylinder radius="0.045" length="1.1434"/></geometry>
      <material name="stay_blue"/>
    </visual>
  </link>
  <!-- Lock-link joint P on the upper side-stay: centre of link 2 + l24 at beta24 in the plane. -->
  <joint name="lock_joint" type="revolute">
    <parent link="side_stay_upper"/>
    <child link="lock_link_lower"/>
    <origin xyz="-0.30876460688297924 -0.5075157090072754 0.44262773593259874" rpy="0 0 0"/>
    <axis xyz="0.8979357434377647 -0.2080113145704384 0.3878694286323002"/>
    <limit lower="-3.2" upper="3.2" effort="1e6" velocity="1"/>
  </joint>
  <!-- Link 4, lower lock link, l4 from P to the lock knee E. -->
  <link name="lock_link_lower">
    <inertial>
      <origin xyz="0.02051056329381386 -0.11436740538350479 -0.10883038812397729" rpy="0 0 0"/>
      <mass value="10.492"/>
      <inertia ixx="0.08716738489201428" ixy="0.008203834367618438" ixz="0.007806651513504658" iyy="0.042893872086228864" iyz="-0.043530080843855776" izz="0.04721605160842354"/>
    </inertial>
    <visual>
      <origin xyz="0.02051056329381386 -0.11436740538350479 -0.10883038812397729" rpy="3.012398356255025 0.8102007464656802 1.5707963267948966"/>
      <geometry><cylinder radius="0.03" length="0.3184"/></geometry>
      <material name="lock_orange"/>
    </visual>
  </link>
  <!-- Lock knee E.  Its axis, normal to the side-stay plane, orients theta_ov: it points along
       -(A x B), so that theta_ov is positive on the side the unlock actuator drives the links to
       and negative on the side the spring pulls them to (see docs/model.md, "sign of theta_ov"). -->
  <joint name="lock_knee" type="revolute">
    <parent link="lock_link_lower"/>
    <child link="lock_link_upper"/>
    <origin xyz="0.04102112658762773 -0.22873481076700958 -0.21766077624795457" rpy="0 0 0"/>
    <axis xyz="-0.8979357434377647 0.2080113145704384 -0.3878694286323002"/>
    <limit lower="-3.2" upper="3.2" effort="1e6" velocity="1"/>
  </joint>
  <!-- Link 5, upper lock link, l5 from E to H on the strut. -->
  <link name="lock_link_upper">
    <inertial>
      <origin xyz="0.0007217401476757659 -0.2246747401128575 -0.1221834798423221" rpy="0 0 0"/>
      <mass value="7.788"/>
      <inertia ixx="0.16979797797064933" ixy="0.0004209590011605448" ixz="0.0002289275403496952" iyy="0.03875652420895092" iyz="-0.0712642019407929" izz="0.13104415832039973"/>
    </inertial>
    <visual>
      <origin xyz="0.0007217401476757659 -0.2246747401128575 -0.1221834798423221" rpy="3.138770596480635 1.0727072525903103 1.5707963267948966"/>
      <geometry><cylinder radius="0.03" length="0.5115"/></geometry>
      <material name="lock_orange"/>
    </visual>
  </link>
  <!-- ===================== closed loops (Isaac Sim URDF importer convention) ===================== -->
  <!-- B: universal joint, lower side-stay to strut (closed as a point: 3 position equations). -->
  <loop_joint name="B" type="spherical">
    <link1 link="side_stay_lower" xyz="-0.49612507295617764 -0.6472242707333259 0.801451318145988" rpy="0 0 0"/>
    <link2 link="strut" xyz="-0.6717 0.1318 1.6257" rpy="0 0 0"/>
  </loop_joint>
  <!-- H: universal joint, upper lock link to strut.  Only its two in-plane components are kept:
       the component along the lock knee's axis is implied by B (H lies on OB, in the plane). -->
  <loop_joint name="H" type="spherical" mlg:redundant_axis_of="lock_knee">
    <link1 link="lock_link_upper" xyz="0.0014434802953515319 -0.449349480225715 -0.2443669596846442" rpy="0 0 0"/>
    <link2 link="strut" xyz="-0.1132 0.0222 0.2739" rpy="0 0 0"/>
  </loop_joint>
  <!-- ===================== mlg-pin extensions ===================== -->
  <mlg:gravity xyz="0 0 9.81"/>
  <!-- Named parameters (Table 1 unless noted).  Any of them can be overridden per evaluation. -->
  <mlg:parameter name="k" value="6000" unit="N/m" min="0" description="lock spring stiffness"/>
  <mlg:parameter name="l_u" value="0.34" unit="m" min="0" description="lock spring free (unstrained) length"/>
  <mlg:parameter name="s_u" value="0.2" unit="m" description="spring upper end: distance from the CG of the upper side-stay towards A"/>
  <mlg:parameter name="s_l" value="0.225" unit="m" description="spring lower end: distance from the lock joint P along the lower lock link towards the lock knee"/>
  <mlg:parameter name="u_u" value="0.1" unit="m" description="unlock actuator upper end: distance from the CG of the upper side-stay towards the side-stay knee"/>
  <mlg:parameter name="u_l" value="0.03" unit="m" description="unlock actuator lower end: distance from the lock knee along the lower lock link towards P"/>
  <mlg:parameter name="F_u" value="0" unit="N" description="unlock actuator force (positive drives the lock links above over-centre)"/>
  <mlg:parameter name="M_act" value="0" unit="N*m" description="retraction actuator moment on the strut hinge (positive retracts)"/>
  <mlg:parameter name="stop_angle" value="-10" unit="deg" description="lock-link stop: lowest over-centre angle allowed (not in the paper: assumed)"/>
  <mlg:parameter name="theta1_retracted" value="60" unit="deg" description="strut angle at the up-lock, end of the retraction stage (not in the paper: assumed)"/>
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
  <mlg:parameter name="l4" value="0.3184" unit="m" min="0" description="lower lock link length, P to the lock knee E (Table 1)"/>
  <mlg:parameter name="l5" value="0.5115" unit="m" min="0" description="upper lock link length, the lock knee E to H (Table 1)"/>
  <mlg:parameter name="side_stay_plane_angle" value="0" unit="deg" description="side-stay plane angle: B and H turned about OA (right-handed about O to A), so the plane OAB turns about OA"/>
  <mlg:parameter name="m1" value="1300.278" unit="kg" min="0" description="mass of the main strut, link 1 (Table 1)"/>
  <mlg:parameter name="m2" value="73.197" unit="kg" min="0" description="mass of the upper side-stay, link 2 (Table 1)"/>
  <mlg:parameter name="m3" value="69.296" unit="kg" min="0" description="mass of the lower side-stay, link 3 (Table 1)"/>
  <mlg:parameter name="m4" value="10.492" unit="kg" min="0" description="mass of the lower lock link, link 4 (Table 1)"/>
  <mlg:parameter name="m5" value="7.788" unit="kg" min="0" description="mass of the upper lock link, link 5 (Table 1)"/>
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
  <mlg:paper_frame euler="-10.35 25.01 7.75" unit="deg"/>
</robot>
