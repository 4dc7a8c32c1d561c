<?xml version="1.0"?>
<!-- jis-gym HRP-4: 20 actuated joints; locked joints merged into composite rigid bodies.
     Generated from the physical figures of the paper's HRP-4 description; see README.md. -->
<robot name="hrp4">
  <mujoco>
    <compiler angle="radian" discardvisual="true" fusestatic="false" inertiafromgeom="false" balanceinertia="false" strippath="false"/>
  </mujoco>
  <link name="waist">
    <inertial>
      <origin xyz="-0.0215609 0.00145914 0.14111505" rpy="0 0 0"/>
      <mass value="6.93472"/>
      <inertia ixx="0.05776087" ixy="7.331e-05" ixz="0.0014889" iyy="0.0285208" iyz="-0.00075717" izz="0.05527734"/>
    </inertial>
    <collision>
      <origin xyz="-0.01 0 0.08" rpy="0 0 0"/>
      <geometry><box size="0.14 0.22 0.14"/></geometry>
    </collision>
  </link>
  <link name="chest_p_link">
    <inertial>
      <origin xyz="-0.00442006 0.00280574 0.03664874" rpy="0 0 0"/>
      <mass value="1.24072"/>
      <inertia ixx="0.00250228" ixy="-1.572e-05" ixz="-1.986e-05" iyy="0.00266086" iyz="0.00013179" izz="0.0015461"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="CHEST_P" type="revolute">
    <parent link="waist"/>
    <child link="chest_p_link"/>
    <origin xyz="0.01 0 0.197" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.209439506666667" upper="0.523598766666667" effort="114.95" velocity="5.51873109481"/>
  </joint>
  <link name="torso">
    <inertial>
      <origin xyz="-0.0301531366 -0.002173207 0.223329429" rpy="0 0 0"/>
      <mass value="7.30860263"/>
      <inertia ixx="0.0967709296" ixy="-5.58471127e-05" ixz="0.00817633185" iyy="0.0858094428" iyz="-0.000603947613" izz="0.0442489607"/>
    </inertial>
    <collision>
      <origin xyz="-0.03 0 0.2" rpy="0 0 0"/>
      <geometry><box size="0.2 0.26 0.3"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.03 0 0.5" rpy="0 0 0"/>
      <geometry><sphere radius="0.09"/></geometry>
    </collision>
  </link>
  <joint name="CHEST_Y" type="revolute">
    <parent link="chest_p_link"/>
    <child link="torso"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.610865227777778" upper="0.610865227777778" effort="107.1" velocity="5.92713813977"/>
  </joint>
  <link name="l_shoulder_p_link">
    <inertial>
      <origin xyz="0.00141599 -0.04257567 -0.00031503" rpy="0 0 0"/>
      <mass value="0.42049079"/>
      <inertia ixx="0.00044203" ixy="4.93e-06" ixz="6.1e-07" iyy="0.00014181" iyz="-3.34e-06" izz="0.00044502"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
  </link>
  <joint name="L_SHOULDER_P" type="revolute">
    <parent link="torso"/>
    <child link="l_shoulder_p_link"/>
    <origin xyz="-0.04 0.17 0.285" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.56563395666667" upper="1.04719753333333" effort="214.2" velocity="2.96356906989"/>
  </joint>
  <link name="l_shoulder_r_link">
    <inertial>
      <origin xyz="-0.00178787127 -0.000274113636 -0.131409604" rpy="0 0 0"/>
      <mass value="1.60810922"/>
      <inertia ixx="0.0123353767" ixy="5.50723187e-06" ixz="-0.000244540168" iyy="0.0124514557" iyz="-0.000135486725" izz="0.00102389173"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.14" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.2"/></geometry>
    </collision>
  </link>
  <joint name="L_SHOULDER_R" type="revolute">
    <parent link="l_shoulder_p_link"/>
    <child link="l_shoulder_r_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.174532922222222" upper="1.55334300777778" effort="60.6" velocity="2.05250720035"/>
  </joint>
  <link name="l_elbow_p_link">
    <inertial>
      <origin xyz="-0.00617571468 0.00138035737 -0.18644439" rpy="0 0 0"/>
      <mass value="1.8217748"/>
      <inertia ixx="0.0212860114" ixy="3.64803282e-05" ixz="0.000954690527" iyy="0.0217435836" iyz="0.000272068366" izz="0.00122683221"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.13" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.2"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.3" rpy="0 0 0"/>
      <geometry><box size="0.05 0.08 0.1"/></geometry>
    </collision>
  </link>
  <joint name="L_ELBOW_P" type="revolute">
    <parent link="l_shoulder_r_link"/>
    <child link="l_elbow_p_link"/>
    <origin xyz="0 0 -0.283" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.14675494333333" upper="0.0349065844444444" effort="46.99" velocity="2.64940980453"/>
  </joint>
  <link name="r_shoulder_p_link">
    <inertial>
      <origin xyz="0.00141599 0.04257567 0.00031503" rpy="0 0 0"/>
      <mass value="0.42049079"/>
      <inertia ixx="0.00044203" ixy="-4.93e-06" ixz="-6.1e-07" iyy="0.00014181" iyz="-3.34e-06" izz="0.00044502"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
  </link>
  <joint name="R_SHOULDER_P" type="revolute">
    <parent link="torso"/>
    <child link="r_shoulder_p_link"/>
    <origin xyz="-0.04 -0.17 0.285" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.56563395666667" upper="1.04719753333333" effort="214.2" velocity="2.96356906989"/>
  </joint>
  <link name="r_shoulder_r_link">
    <inertial>
      <origin xyz="-0.00178787127 -0.00112778886 -0.131409604" rpy="0 0 0"/>
      <mass value="1.60810922"/>
      <inertia ixx="0.0123334562" ixy="6.94278295e-06" ixz="-0.000244540168" iyy="0.0124514557" iyz="3.45066631e-05" izz="0.00102197126"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.14" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.2"/></geometry>
    </collision>
  </link>
  <joint name="R_SHOULDER_R" type="revolute">
    <parent link="r_shoulder_p_link"/>
    <child link="r_shoulder_r_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.55334300777778" upper="0.174532922222222" effort="60.6" velocity="2.05250720035"/>
  </joint>
  <link name="r_elbow_p_link">
    <inertial>
      <origin xyz="-0.0057267562 -0.00101738261 -0.186444322" rpy="0 0 0"/>
      <mass value="1.8217748"/>
      <inertia ixx="0.0212875608" ixy="-2.59416865e-05" ixz="0.000967506197" iyy="0.0217534145" iyz="-0.000372919122" izz="0.0012383038"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.13" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.2"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.3" rpy="0 0 0"/>
      <geometry><box size="0.05 0.08 0.1"/></geometry>
    </collision>
  </link>
  <joint name="R_ELBOW_P" type="revolute">
    <parent link="r_shoulder_r_link"/>
    <child link="r_elbow_p_link"/>
    <origin xyz="0 0 -0.283" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.14675494333333" upper="0.0349065844444444" effort="46.99" velocity="2.64940980453"/>
  </joint>
  <link name="l_hip_y_link">
    <inertial>
      <origin xyz="-0.01667657 2e-08 0.04993135" rpy="0 0 0"/>
      <mass value="1.1356"/>
      <inertia ixx="0.00151524" ixy="-2.8e-07" ixz="-0.00048566" iyy="0.00231285" iyz="0" izz="0.00149651"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.06"/></geometry>
    </collision>
  </link>
  <joint name="L_HIP_Y" type="revolute">
    <parent link="waist"/>
    <child link="l_hip_y_link"/>
    <origin xyz="0 0.0875 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.78539815" upper="0.78539815" effort="41.65" velocity="5.0789081233"/>
  </joint>
  <link name="l_hip_r_link">
    <inertial>
      <origin xyz="-0.00431692 0.00595121 -0.00052352" rpy="0 0 0"/>
      <mass value="0.58494148"/>
      <inertia ixx="0.00046475" ixy="-1.508e-05" ixz="-6.5e-07" iyy="0.00029804" iyz="2.39e-06" izz="0.00061763"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
  </link>
  <joint name="L_HIP_R" type="revolute">
    <parent link="l_hip_y_link"/>
    <child link="l_hip_r_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.436332305555556" upper="0.436332305555556" effort="224.91" velocity="2.82743338823"/>
  </joint>
  <link name="l_hip_p_link">
    <inertial>
      <origin xyz="0.00400906 -0.00541624 -0.18827632" rpy="0 0 0"/>
      <mass value="2.06366"/>
      <inertia ixx="0.03174381" ixy="9.784e-05" ixz="0.00063909" iyy="0.03068623" iyz="-0.00254187" izz="0.00291548"/>
    </inertial>
    <collision>
      <origin xyz="0 0.0095 -0.18" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.26"/></geometry>
    </collision>
  </link>
  <joint name="L_HIP_P" type="revolute">
    <parent link="l_hip_r_link"/>
    <child link="l_hip_p_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.34390350111111" upper="0.418879013333333" effort="114.95" velocity="5.51873109481"/>
  </joint>
  <link name="l_knee_p_link">
    <inertial>
      <origin xyz="-0.01122115 -0.00133701 -0.15252868" rpy="0 0 0"/>
      <mass value="2.08123"/>
      <inertia ixx="0.01900442" ixy="-4.75e-06" ixz="-0.0014589" iyy="0.01944097" iyz="2.008e-05" izz="0.00189659"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.17" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.24"/></geometry>
    </collision>
  </link>
  <joint name="L_KNEE_P" type="revolute">
    <parent link="l_hip_p_link"/>
    <child link="l_knee_p_link"/>
    <origin xyz="0 -0.01905 -0.358" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0122173045555556" upper="2.17642554011111" effort="242.76" velocity="2.61799387799"/>
  </joint>
  <link name="l_ankle_p_link">
    <inertial>
      <origin xyz="-0.00368911 -0.00015844 0.00129883" rpy="0 0 0"/>
      <mass value="0.26784726"/>
      <inertia ixx="8.094e-05" ixy="-1.6e-07" ixz="-1.33e-06" iyy="0.00015522" iyz="-7e-08" izz="0.00017313"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.035"/></geometry>
    </collision>
  </link>
  <joint name="L_ANKLE_P" type="revolute">
    <parent link="l_knee_p_link"/>
    <child link="l_ankle_p_link"/>
    <origin xyz="0 0 -0.341150993" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.989601669" upper="0.267035371" effort="163.41" velocity="4.71238898038"/>
  </joint>
  <link name="l_ankle_r_link">
    <inertial>
      <origin xyz="0.00313025439 0.00506513391 -0.0604797561" rpy="0 0 0"/>
      <mass value="1.30119381"/>
      <inertia ixx="0.00252412048" ixy="-6.23729011e-05" ixz="0.000302373239" iyy="0.0039844501" iyz="0.00012208054" izz="0.00463105496"/>
    </inertial>
    <collision>
      <origin xyz="0.01 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.16 0.09 0.04"/></geometry>
    </collision>
  </link>
  <joint name="L_ANKLE_R" type="revolute">
    <parent link="l_ankle_p_link"/>
    <child link="l_ankle_r_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.593411935555556" upper="0.593411935555556" effort="42.07" velocity="5.02654824574"/>
  </joint>
  <link name="r_hip_y_link">
    <inertial>
      <origin xyz="-0.01667657 2e-08 0.04993135" rpy="0 0 0"/>
      <mass value="1.1356"/>
      <inertia ixx="0.00151524" ixy="-2.8e-07" ixz="-0.00048566" iyy="0.00231285" iyz="0" izz="0.00149651"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.06"/></geometry>
    </collision>
  </link>
  <joint name="R_HIP_Y" type="revolute">
    <parent link="waist"/>
    <child link="r_hip_y_link"/>
    <origin xyz="0 -0.0875 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.78539815" upper="0.78539815" effort="41.65" velocity="5.0789081233"/>
  </joint>
  <link name="r_hip_r_link">
    <inertial>
      <origin xyz="-0.00431692 0.00595121 -0.00052352" rpy="0 0 0"/>
      <mass value="0.58494148"/>
      <inertia ixx="0.00046475" ixy="-1.508e-05" ixz="-6.5e-07" iyy="0.00029804" iyz="2.39e-06" izz="0.00061763"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
  </link>
  <joint name="R_HIP_R" type="revolute">
    <parent link="r_hip_y_link"/>
    <child link="r_hip_r_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.436332305555556" upper="0.436332305555556" effort="224.91" velocity="2.82743338823"/>
  </joint>
  <link name="r_hip_p_link">
    <inertial>
      <origin xyz="0.00401404 0.01530275 -0.18851723" rpy="0 0 0"/>
      <mass value="2.0648"/>
      <inertia ixx="0.03160432" ixy="-3.38e-06" ixz="0.00063965" iyy="0.03070237" iyz="0.00133966" izz="0.00275655"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.0095 -0.18" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.26"/></geometry>
    </collision>
  </link>
  <joint name="R_HIP_P" type="revolute">
    <parent link="r_hip_r_link"/>
    <child link="r_hip_p_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.34390350111111" upper="0.418879013333333" effort="114.95" velocity="5.51873109481"/>
  </joint>
  <link name="r_knee_p_link">
    <inertial>
      <origin xyz="-0.01122115 -0.00133701 -0.15252868" rpy="0 0 0"/>
      <mass value="2.08123"/>
      <inertia ixx="0.01900442" ixy="-4.75e-06" ixz="-0.0014589" iyy="0.01944097" iyz="2.008e-05" izz="0.00189659"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.17" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.24"/></geometry>
    </collision>
  </link>
  <joint name="R_KNEE_P" type="revolute">
    <parent link="r_hip_p_link"/>
    <child link="r_knee_p_link"/>
    <origin xyz="0 0.01905 -0.358" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0122173045555556" upper="2.17642554011111" effort="242.76" velocity="2.61799387799"/>
  </joint>
  <link name="r_ankle_p_link">
    <inertial>
      <origin xyz="-0.00368911 -0.00015844 0.00129883" rpy="0 0 0"/>
      <mass value="0.26784726"/>
      <inertia ixx="8.094e-05" ixy="-1.6e-07" ixz="-1.33e-06" iyy="0.00015522" iyz="-7e-08" izz="0.00017313"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.035"/></geometry>
    </collision>
  </link>
  <joint name="R_ANKLE_P" type="revolute">
    <parent link="r_knee_p_link"/>
    <child link="r_ankle_p_link"/>
    <origin xyz="0 0 -0.341150993" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.989601669" upper="0.267035371" effort="163.41" velocity="4.71238898038"/>
  </joint>
  <link name="r_ankle_r_link">
    <inertial>
      <origin xyz="0.00313025439 -0.00506512835 -0.0604797561" rpy="0 0 0"/>
      <mass value="1.30119381"/>
      <inertia ixx="0.00252412056" ixy="6.23729484e-05" ixz="0.000302373239" iyy="0.0039844501" iyz="-0.000122080646" izz="0.00463105504"/>
    </inertial>
    <collision>
      <origin xyz="0.01 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.16 0.09 0.04"/></geometry>
    </collision>
  </link>
  <joint name="R_ANKLE_R" type="revolute">
    <parent link="r_ankle_p_link"/>
    <child link="r_ankle_r_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.593411935555556" upper="0.593411935555556" effort="42.07" velocity="5.02654824574"/>
  </joint>
  <link name="l_sole">
    <collision name="l_sole_box">
      <origin xyz="0 0.01 0.005" rpy="0 0 0"/>
      <geometry><box size="0.18 0.1 0.01"/></geometry>
    </collision>
  </link>
  <joint name="l_sole_fixed" type="fixed">
    <parent link="l_ankle_r_link"/>
    <child link="l_sole"/>
    <origin xyz="0 0 -0.093" rpy="0 0 0"/>
  </joint>
  <link name="r_sole">
    <collision name="r_sole_box">
      <origin xyz="0 -0.01 0.005" rpy="0 0 0"/>
      <geometry><box size="0.18 0.1 0.01"/></geometry>
    </collision>
  </link>
  <joint name="r_sole_fixed" type="fixed">
    <parent link="r_ankle_r_link"/>
    <child link="r_sole"/>
    <origin xyz="0 0 -0.093" rpy="0 0 0"/>
  </joint>
</robot>
