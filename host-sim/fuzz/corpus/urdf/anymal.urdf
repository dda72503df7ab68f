<?xml version="1.0"?>
<!-- ANYmal B for the STAR simulator: written for this project from the figures of the
     ANYmal B description that raisimGymTorch (rsg_anymal) loads (ANYbotics, BSD-3-Clause).
     Units: metres, kilograms, kg m^2, radians, N m, rad/s.
     Collision geometry is primitive only (box, cylinders, spheres); no visual meshes.
     Fixed links (ADAPTER, FOOT) are merged into SHANK by the simulator's loader, as
     RaiSim does, so each leg is three rigid bodies. Total mass 30.42 kg. -->
<robot name="anymal">
  <!-- Base: trunk box and the trunk's inertia (RaiSim's base + base_inertia) -->
  <link name="base">
    <!-- trunk box -->
    <collision>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><box size="0.531 0.27 0.24"/></geometry>
    </collision>
    <inertial>
      <origin xyz="-0.001960558279 -0.001413217745 0.050207125344" rpy="0 0 0"/>
      <mass value="16.793507758"/>
      <inertia ixx="0.217391101503" ixy="-0.00132873239126" ixz="-0.00228200226173" iyy="0.639432546734" iyz="-0.00138078263145" izz="0.62414077654"/>
    </inertial>
  </link>

  <!-- ===== LF leg ===== -->
  <!-- hip: HAA output, no collision shape -->
  <link name="LF_HIP">
    <inertial>
      <origin xyz="0.064516258147 -0.003787101702 -0.000152184388" rpy="0 0 0"/>
      <mass value="1.42462064"/>
      <inertia ixx="0.00243023349564" ixy="-1.53023971e-05" ixz="-2.1819095354e-05" iyy="0.00230257239103" iyz="2.6473021273e-05" izz="0.0019806759227"/>
    </inertial>
  </link>
  <joint name="LF_HAA" type="revolute">
    <parent link="base"/>
    <child link="LF_HIP"/>
    <origin xyz="0.277 0.116 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="80" lower="-6.28" upper="6.28" velocity="15"/>
  </joint>
  <link name="LF_THIGH">
    <!-- KFE actuator, axis along y -->
    <collision>
      <origin xyz="0 0.07205 -0.25" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.11"/></geometry>
    </collision>
    <inertial>
      <origin xyz="-0.003897968082 0.054226618537 -0.214583373795" rpy="0 0 0"/>
      <mass value="1.634976467"/>
      <inertia ixx="0.0120367944369" ixy="6.762065206e-05" ixz="0.000287806340448" iyy="0.0120643637939" iyz="-0.00140610131218" izz="0.00249422574881"/>
    </inertial>
  </link>
  <joint name="LF_HFE" type="revolute">
    <parent link="LF_HIP"/>
    <child link="LF_THIGH"/>
    <origin xyz="0.0635 0.041 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="80" lower="-6.28" upper="6.28" velocity="15"/>
  </joint>
  <link name="LF_SHANK">
    <inertial>
      <origin xyz="0.030816858139 -0.004617229294 0.000893125713" rpy="0 0 0"/>
      <mass value="0.207204302"/>
      <inertia ixx="0.0002104880248" ixy="-5.6750980345e-05" ixz="1.0127699391e-05" iyy="0.000676270210023" iyz="-8.22869024e-07" izz="0.000545032674924"/>
    </inertial>
  </link>
  <joint name="LF_KFE" type="revolute">
    <parent link="LF_THIGH"/>
    <child link="LF_SHANK"/>
    <origin xyz="0 0.109 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="80" lower="-6.28" upper="6.28" velocity="15"/>
  </joint>
  <link name="LF_ADAPTER">
    <!-- lower shank tube -->
    <collision>
      <origin xyz="0 0 -0.160625" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.22125"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 -0.244345749188" rpy="0 0 0"/>
      <mass value="0.140170767"/>
      <inertia ixx="0.00159938741862" ixy="0" ixz="0" iyy="0.00159938741932" iyz="0" izz="5.4423177329e-05"/>
    </inertial>
  </link>
  <joint name="LF_SHANK_TO_ADAPTER" type="fixed">
    <parent link="LF_SHANK"/>
    <child link="LF_ADAPTER"/>
    <origin xyz="0.1 -0.02 0" rpy="0 0 0"/>
  </joint>
  <!-- foot: collision only (its mass is in ADAPTER) -->
  <link name="LF_FOOT">
    <!-- foot ball -->
    <collision>
      <origin xyz="0 0 0.02325" rpy="0 0 0"/>
      <geometry><sphere radius="0.035"/></geometry>
    </collision>
  </link>
  <joint name="LF_ADAPTER_TO_FOOT" type="fixed">
    <parent link="LF_ADAPTER"/>
    <child link="LF_FOOT"/>
    <origin xyz="0 0 -0.32125" rpy="0 0 0"/>
  </joint>

  <!-- ===== RF leg ===== -->
  <!-- hip: HAA output, no collision shape -->
  <link name="RF_HIP">
    <inertial>
      <origin xyz="0.064516258147 0.003787101702 -0.000152184388" rpy="0 0 0"/>
      <mass value="1.42462064"/>
      <inertia ixx="0.00243023349564" ixy="1.53023971e-05" ixz="-2.1819095354e-05" iyy="0.00230257239103" iyz="-2.6473021273e-05" izz="0.0019806759227"/>
    </inertial>
  </link>
  <joint name="RF_HAA" type="revolute">
    <parent link="base"/>
    <child link="RF_HIP"/>
    <origin xyz="0.277 -0.116 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="80" lower="-6.28" upper="6.28" velocity="15"/>
  </joint>
  <link name="RF_THIGH">
    <!-- KFE actuator, axis along y -->
    <collision>
      <origin xyz="0 -0.07205 -0.25" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.11"/></geometry>
    </collision>
    <inertial>
      <origin xyz="-0.003897968082 -0.054226618537 -0.214583373795" rpy="0 0 0"/>
      <mass value="1.634976467"/>
      <inertia ixx="0.0120367944369" ixy="-6.762065206e-05" ixz="0.000287806340448" iyy="0.0120643637939" iyz="0.00140610131218" izz="0.00249422574881"/>
    </inertial>
  </link>
  <joint name="RF_HFE" type="revolute">
    <parent link="RF_HIP"/>
    <child link="RF_THIGH"/>
    <origin xyz="0.0635 -0.041 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="80" lower="-6.28" upper="6.28" velocity="15"/>
  </joint>
  <link name="RF_SHANK">
    <inertial>
      <origin xyz="0.030816858139 0.004617229294 0.000893125713" rpy="0 0 0"/>
      <mass value="0.207204302"/>
      <inertia ixx="0.0002104880248" ixy="5.6750980345e-05" ixz="1.0127699391e-05" iyy="0.000676270210023" iyz="8.22869024e-07" izz="0.000545032674924"/>
    </inertial>
  </link>
  <joint name="RF_KFE" type="revolute">
    <parent link="RF_THIGH"/>
    <child link="RF_SHANK"/>
    <origin xyz="0 -0.109 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="80" lower="-6.28" upper="6.28" velocity="15"/>
  </joint>
  <link name="RF_ADAPTER">
    <!-- lower shank tube -->
    <collision>
      <origin xyz="0 0 -0.160625" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.22125"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 -0.244345749188" rpy="0 0 0"/>
      <mass value="0.140170767"/>
      <inertia ixx="0.00159938741862" ixy="0" ixz="0" iyy="0.00159938741932" iyz="0" izz="5.4423177329e-05"/>
    </inertial>
  </link>
  <joint name="RF_SHANK_TO_ADAPTER" type="fixed">
    <parent link="RF_SHANK"/>
    <child link="RF_ADAPTER"/>
    <origin xyz="0.1 0.02 0" rpy="0 0 0"/>
  </joint>
  <!-- foot: collision only (its mass is in ADAPTER) -->
  <link name="RF_FOOT">
    <!-- foot ball -->
    <collision>
      <origin xyz="0 0 0.02325" rpy="0 0 0"/>
      <geometry><sphere radius="0.035"/></geometry>
    </collision>
  </link>
  <joint name="RF_ADAPTER_TO_FOOT" type="fixed">
    <parent link="RF_ADAPTER"/>
    <child link="RF_FOOT"/>
    <origin xyz="0 0 -0.32125" rpy="0 0 0"/>
  </joint>

  <!-- ===== LH leg ===== -->
  <!-- hip: HAA output, no collision shape -->
  <link name="LH_HIP">
    <inertial>
      <origin xyz="-0.064516258147 -0.003787101702 -0.000152184388" rpy="0 0 0"/>
      <mass value="1.42462064"/>
      <inertia ixx="0.00243023349564" ixy="1.53023971e-05" ixz="2.1819095354e-05" iyy="0.00230257239103" iyz="2.6473021273e-05" izz="0.0019806759227"/>
    </inertial>
  </link>
  <joint name="LH_HAA" type="revolute">
    <parent link="base"/>
    <child link="LH_HIP"/>
    <origin xyz="-0.277 0.116 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="80" lower="-6.28" upper="6.28" velocity="15"/>
  </joint>
  <link name="LH_THIGH">
    <!-- KFE actuator, axis along y -->
    <collision>
      <origin xyz="0 0.07205 -0.25" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.11"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.003897968082 0.054226618537 -0.214583373795" rpy="0 0 0"/>
      <mass value="1.634976467"/>
      <inertia ixx="0.0120367944369" ixy="-6.762065206e-05" ixz="-0.000287806340448" iyy="0.0120643637939" iyz="-0.00140610131218" izz="0.00249422574881"/>
    </inertial>
  </link>
  <joint name="LH_HFE" type="revolute">
    <parent link="LH_HIP"/>
    <child link="LH_THIGH"/>
    <origin xyz="-0.0635 0.041 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="80" lower="-6.28" upper="6.28" velocity="15"/>
  </joint>
  <link name="LH_SHANK">
    <inertial>
      <origin xyz="-0.030816858139 -0.004617229294 0.000893125713" rpy="0 0 0"/>
      <mass value="0.207204302"/>
      <inertia ixx="0.0002104880248" ixy="5.6750980345e-05" ixz="-1.0127699391e-05" iyy="0.000676270210023" iyz="-8.22869024e-07" izz="0.000545032674924"/>
    </inertial>
  </link>
  <joint name="LH_KFE" type="revolute">
    <parent link="LH_THIGH"/>
    <child link="LH_SHANK"/>
    <origin xyz="0 0.109 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="80" lower="-6.28" upper="6.28" velocity="15"/>
  </joint>
  <link name="LH_ADAPTER">
    <!-- lower shank tube -->
    <collision>
      <origin xyz="0 0 -0.160625" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.22125"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 -0.244345749188" rpy="0 0 0"/>
      <mass value="0.140170767"/>
      <inertia ixx="0.00159938741862" ixy="0" ixz="0" iyy="0.00159938741932" iyz="0" izz="5.4423177329e-05"/>
    </inertial>
  </link>
  <joint name="LH_SHANK_TO_ADAPTER" type="fixed">
    <parent link="LH_SHANK"/>
    <child link="LH_ADAPTER"/>
    <origin xyz="-0.1 -0.02 0" rpy="0 0 0"/>
  </joint>
  <!-- foot: collision only (its mass is in ADAPTER) -->
  <link name="LH_FOOT">
    <!-- foot ball -->
    <collision>
      <origin xyz="0 0 0.02325" rpy="0 0 0"/>
      <geometry><sphere radius="0.035"/></geometry>
    </collision>
  </link>
  <joint name="LH_ADAPTER_TO_FOOT" type="fixed">
    <parent link="LH_ADAPTER"/>
    <child link="LH_FOOT"/>
    <origin xyz="0 0 -0.32125" rpy="0 0 0"/>
  </joint>

  <!-- ===== RH leg ===== -->
  <!-- hip: HAA output, no collision shape -->
  <link name="RH_HIP">
    <inertial>
      <origin xyz="-0.064516258147 0.003787101702 -0.000152184388" rpy="0 0 0"/>
      <mass value="1.42462064"/>
      <inertia ixx="0.00243023349564" ixy="-1.53023971e-05" ixz="2.1819095354e-05" iyy="0.00230257239103" iyz="-2.6473021273e-05" izz="0.0019806759227"/>
    </inertial>
  </link>
  <joint name="RH_HAA" type="revolute">
    <parent link="base"/>
    <child link="RH_HIP"/>
    <origin xyz="-0.277 -0.116 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="80" lower="-6.28" upper="6.28" velocity="15"/>
  </joint>
  <link name="RH_THIGH">
    <!-- KFE actuator, axis along y -->
    <collision>
      <origin xyz="0 -0.07205 -0.25" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.11"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.003897968082 -0.054226618537 -0.214583373795" rpy="0 0 0"/>
      <mass value="1.634976467"/>
      <inertia ixx="0.0120367944369" ixy="6.762065206e-05" ixz="-0.000287806340448" iyy="0.0120643637939" iyz="0.00140610131218" izz="0.00249422574881"/>
    </inertial>
  </link>
  <joint name="RH_HFE" type="revolute">
    <parent link="RH_HIP"/>
    <child link="RH_THIGH"/>
    <origin xyz="-0.0635 -0.041 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="80" lower="-6.28" upper="6.28" velocity="15"/>
  </joint>
  <link name="RH_SHANK">
    <inertial>
      <origin xyz="-0.030816858139 0.004617229294 0.000893125713" rpy="0 0 0"/>
      <mass value="0.207204302"/>
      <inertia ixx="0.0002104880248" ixy="-5.6750980345e-05" ixz="-1.0127699391e-05" iyy="0.000676270210023" iyz="8.22869024e-07" izz="0.000545032674924"/>
    </inertial>
  </link>
  <joint name="RH_KFE" type="revolute">
    <parent link="RH_THIGH"/>
    <child link="RH_SHANK"/>
    <origin xyz="0 -0.109 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="80" lower="-6.28" upper="6.28" velocity="15"/>
  </joint>
  <link name="RH_ADAPTER">
    <!-- lower shank tube -->
    <collision>
      <origin xyz="0 0 -0.160625" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.22125"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 -0.244345749188" rpy="0 0 0"/>
      <mass value="0.140170767"/>
      <inertia ixx="0.00159938741862" ixy="0" ixz="0" iyy="0.00159938741932" iyz="0" izz="5.4423177329e-05"/>
    </inertial>
  </link>
  <joint name="RH_SHANK_TO_ADAPTER" type="fixed">
    <parent link="RH_SHANK"/>
    <child link="RH_ADAPTER"/>
    <origin xyz="-0.1 0.02 0" rpy="0 0 0"/>
  </joint>
  <!-- foot: collision only (its mass is in ADAPTER) -->
  <link name="RH_FOOT">
    <!-- foot ball -->
    <collision>
      <origin xyz="0 0 0.02325" rpy="0 0 0"/>
      <geometry><sphere radius="0.035"/></geometry>
    </collision>
  </link>
  <joint name="RH_ADAPTER_TO_FOOT" type="fixed">
    <parent link="RH_ADAPTER"/>
    <child link="RH_FOOT"/>
    <origin xyz="0 0 -0.32125" rpy="0 0 0"/>
  </joint>
</robot>
