<?xml version="1.0"?>
<!-- Unitree Aliengo for the STAR simulator: written for this project from the figures of
     unitree_ros aliengo_description (Unitree Robotics, BSD-3-Clause). Total mass 24.94 kg.
     The paper ran RaiSim with raisimLib's Aliengo (trunk 9.041 kg, total 20.64 kg, no
     joint limits); that file has no open licence, so the unitree_ros figures are used.
     Units: metres, kilograms, kg m^2, radians, N m, rad/s.
     Rotor links keep their masses but not their collision cylinders (they sit inside the
     trunk, hip and thigh shapes); the 1 g imu_link is left out. Fixed links (rotors, foot)
     are merged into their parents by the simulator's loader, as RaiSim does.
     The thigh joint is continuous, as in unitree_ros (its xacro range is -120..240 deg). -->
<robot name="aliengo">
  <link name="trunk">
    <!-- trunk box -->
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.647 0.15 0.112"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.008811 0.003839 0.000273" rpy="0 0 0"/>
      <mass value="11.644"/>
      <inertia ixx="0.051944892" ixy="0.001703617" ixz="0.000235941" iyy="0.24693924" iyz="0.000119783" izz="0.270948307"/>
    </inertial>
  </link>

  <!-- ===== FR leg ===== -->
  <link name="FR_hip">
    <!-- thigh actuator, axis along y -->
    <collision>
      <origin xyz="0 -0.083 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.0418"/></geometry>
    </collision>
    <inertial>
      <origin xyz="-0.022191 -0.015144 -1.5e-05" rpy="0 0 0"/>
      <mass value="1.993"/>
      <inertia ixx="0.002446735" ixy="0.00059805" ixz="1.945e-06" iyy="0.003925876" iyz="-1.284e-06" izz="0.004148145"/>
    </inertial>
  </link>
  <joint name="FR_hip_joint" type="revolute">
    <parent link="trunk"/>
    <child link="FR_hip"/>
    <origin xyz="0.2407 -0.051 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="35.278" lower="-1.2217304763960306" upper="1.2217304763960306" velocity="20"/>
  </joint>
  <link name="FR_hip_rotor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.146"/>
      <inertia ixx="0.000138702" ixy="0" ixz="0" iyy="8.3352e-05" iyz="0" izz="8.3352e-05"/>
    </inertial>
  </link>
  <joint name="FR_hip_rotor_fixed" type="fixed">
    <parent link="trunk"/>
    <child link="FR_hip_rotor"/>
    <origin xyz="0.139985 -0.051 0" rpy="0 0 0"/>
  </joint>
  <link name="FR_thigh">
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.0374 0.043"/></geometry>
    </collision>
    <inertial>
      <origin xyz="-0.005607 0.003877 -0.048199" rpy="0 0 0"/>
      <mass value="0.639"/>
      <inertia ixx="0.004173855" ixy="-1.0284e-05" ixz="-0.000318874" iyy="0.004343802" iyz="-0.000109233" izz="0.000340136"/>
    </inertial>
  </link>
  <joint name="FR_thigh_joint" type="continuous">
    <parent link="FR_hip"/>
    <child link="FR_thigh"/>
    <origin xyz="0 -0.0868 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="35.278" velocity="20"/>
  </joint>
  <link name="FR_thigh_rotor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.146"/>
      <inertia ixx="8.3352e-05" ixy="0" ixz="0" iyy="0.000138702" iyz="0" izz="8.3352e-05"/>
    </inertial>
  </link>
  <joint name="FR_thigh_rotor_fixed" type="fixed">
    <parent link="FR_hip"/>
    <child link="FR_thigh_rotor"/>
    <origin xyz="0 -0.0298 0" rpy="0 0 0"/>
  </joint>
  <link name="FR_calf">
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.0208 0.016"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.002781 6.3e-05 -0.142518" rpy="0 0 0"/>
      <mass value="0.207"/>
      <inertia ixx="0.002129279" ixy="3.9e-08" ixz="5.757e-06" iyy="0.002141463" iyz="-5.16e-07" izz="3.7583e-05"/>
    </inertial>
  </link>
  <joint name="FR_calf_joint" type="revolute">
    <parent link="FR_thigh"/>
    <child link="FR_calf"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="44.4" lower="-2.775073510670984" upper="-0.6457718232379019" velocity="15.89"/>
  </joint>
  <link name="FR_calf_rotor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.132"/>
      <inertia ixx="0.000145463" ixy="0" ixz="0" iyy="0.000133031" iyz="0" izz="0.000145463"/>
    </inertial>
  </link>
  <joint name="FR_calf_rotor_fixed" type="fixed">
    <parent link="FR_thigh"/>
    <child link="FR_calf_rotor"/>
    <origin xyz="0 0.0997 0" rpy="0 0 0"/>
  </joint>
  <link name="FR_foot">
    <!-- foot ball -->
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0265"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="1.6854e-05" ixy="0" ixz="0" iyy="1.6854e-05" iyz="0" izz="1.6854e-05"/>
    </inertial>
  </link>
  <joint name="FR_foot_fixed" type="fixed">
    <parent link="FR_calf"/>
    <child link="FR_foot"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
  </joint>

  <!-- ===== FL leg ===== -->
  <link name="FL_hip">
    <!-- thigh actuator, axis along y -->
    <collision>
      <origin xyz="0 0.083 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.0418"/></geometry>
    </collision>
    <inertial>
      <origin xyz="-0.022191 0.015144 -1.5e-05" rpy="0 0 0"/>
      <mass value="1.993"/>
      <inertia ixx="0.002446735" ixy="-0.00059805" ixz="1.945e-06" iyy="0.003925876" iyz="1.284e-06" izz="0.004148145"/>
    </inertial>
  </link>
  <joint name="FL_hip_joint" type="revolute">
    <parent link="trunk"/>
    <child link="FL_hip"/>
    <origin xyz="0.2407 0.051 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="35.278" lower="-1.2217304763960306" upper="1.2217304763960306" velocity="20"/>
  </joint>
  <link name="FL_hip_rotor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.146"/>
      <inertia ixx="0.000138702" ixy="0" ixz="0" iyy="8.3352e-05" iyz="0" izz="8.3352e-05"/>
    </inertial>
  </link>
  <joint name="FL_hip_rotor_fixed" type="fixed">
    <parent link="trunk"/>
    <child link="FL_hip_rotor"/>
    <origin xyz="0.139985 0.051 0" rpy="0 0 0"/>
  </joint>
  <link name="FL_thigh">
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.0374 0.043"/></geometry>
    </collision>
    <inertial>
      <origin xyz="-0.005607 -0.003877 -0.048199" rpy="0 0 0"/>
      <mass value="0.639"/>
      <inertia ixx="0.004173855" ixy="1.0284e-05" ixz="-0.000318874" iyy="0.004343802" iyz="0.000109233" izz="0.000340136"/>
    </inertial>
  </link>
  <joint name="FL_thigh_joint" type="continuous">
    <parent link="FL_hip"/>
    <child link="FL_thigh"/>
    <origin xyz="0 0.0868 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="35.278" velocity="20"/>
  </joint>
  <link name="FL_thigh_rotor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.146"/>
      <inertia ixx="8.3352e-05" ixy="0" ixz="0" iyy="0.000138702" iyz="0" izz="8.3352e-05"/>
    </inertial>
  </link>
  <joint name="FL_thigh_rotor_fixed" type="fixed">
    <parent link="FL_hip"/>
    <child link="FL_thigh_rotor"/>
    <origin xyz="0 0.0298 0" rpy="0 0 0"/>
  </joint>
  <link name="FL_calf">
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.0208 0.016"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.002781 6.3e-05 -0.142518" rpy="0 0 0"/>
      <mass value="0.207"/>
      <inertia ixx="0.002129279" ixy="3.9e-08" ixz="5.757e-06" iyy="0.002141463" iyz="-5.16e-07" izz="3.7583e-05"/>
    </inertial>
  </link>
  <joint name="FL_calf_joint" type="revolute">
    <parent link="FL_thigh"/>
    <child link="FL_calf"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="44.4" lower="-2.775073510670984" upper="-0.6457718232379019" velocity="15.89"/>
  </joint>
  <link name="FL_calf_rotor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.132"/>
      <inertia ixx="0.000145463" ixy="0" ixz="0" iyy="0.000133031" iyz="0" izz="0.000145463"/>
    </inertial>
  </link>
  <joint name="FL_calf_rotor_fixed" type="fixed">
    <parent link="FL_thigh"/>
    <child link="FL_calf_rotor"/>
    <origin xyz="0 -0.0997 0" rpy="0 0 0"/>
  </joint>
  <link name="FL_foot">
    <!-- foot ball -->
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0265"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="1.6854e-05" ixy="0" ixz="0" iyy="1.6854e-05" iyz="0" izz="1.6854e-05"/>
    </inertial>
  </link>
  <joint name="FL_foot_fixed" type="fixed">
    <parent link="FL_calf"/>
    <child link="FL_foot"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
  </joint>

  <!-- ===== RR leg ===== -->
  <link name="RR_hip">
    <!-- thigh actuator, axis along y -->
    <collision>
      <origin xyz="0 -0.083 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.0418"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.022191 -0.015144 -1.5e-05" rpy="0 0 0"/>
      <mass value="1.993"/>
      <inertia ixx="0.002446735" ixy="-0.00059805" ixz="-1.945e-06" iyy="0.003925876" iyz="-1.284e-06" izz="0.004148145"/>
    </inertial>
  </link>
  <joint name="RR_hip_joint" type="revolute">
    <parent link="trunk"/>
    <child link="RR_hip"/>
    <origin xyz="-0.2407 -0.051 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="35.278" lower="-1.2217304763960306" upper="1.2217304763960306" velocity="20"/>
  </joint>
  <link name="RR_hip_rotor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.146"/>
      <inertia ixx="0.000138702" ixy="0" ixz="0" iyy="8.3352e-05" iyz="0" izz="8.3352e-05"/>
    </inertial>
  </link>
  <joint name="RR_hip_rotor_fixed" type="fixed">
    <parent link="trunk"/>
    <child link="RR_hip_rotor"/>
    <origin xyz="-0.139985 -0.051 0" rpy="0 0 0"/>
  </joint>
  <link name="RR_thigh">
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.0374 0.043"/></geometry>
    </collision>
    <inertial>
      <origin xyz="-0.005607 0.003877 -0.048199" rpy="0 0 0"/>
      <mass value="0.639"/>
      <inertia ixx="0.004173855" ixy="-1.0284e-05" ixz="-0.000318874" iyy="0.004343802" iyz="-0.000109233" izz="0.000340136"/>
    </inertial>
  </link>
  <joint name="RR_thigh_joint" type="continuous">
    <parent link="RR_hip"/>
    <child link="RR_thigh"/>
    <origin xyz="0 -0.0868 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="35.278" velocity="20"/>
  </joint>
  <link name="RR_thigh_rotor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.146"/>
      <inertia ixx="8.3352e-05" ixy="0" ixz="0" iyy="0.000138702" iyz="0" izz="8.3352e-05"/>
    </inertial>
  </link>
  <joint name="RR_thigh_rotor_fixed" type="fixed">
    <parent link="RR_hip"/>
    <child link="RR_thigh_rotor"/>
    <origin xyz="0 -0.0298 0" rpy="0 0 0"/>
  </joint>
  <link name="RR_calf">
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.0208 0.016"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.002781 6.3e-05 -0.142518" rpy="0 0 0"/>
      <mass value="0.207"/>
      <inertia ixx="0.002129279" ixy="3.9e-08" ixz="5.757e-06" iyy="0.002141463" iyz="-5.16e-07" izz="3.7583e-05"/>
    </inertial>
  </link>
  <joint name="RR_calf_joint" type="revolute">
    <parent link="RR_thigh"/>
    <child link="RR_calf"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="44.4" lower="-2.775073510670984" upper="-0.6457718232379019" velocity="15.89"/>
  </joint>
  <link name="RR_calf_rotor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.132"/>
      <inertia ixx="0.000145463" ixy="0" ixz="0" iyy="0.000133031" iyz="0" izz="0.000145463"/>
    </inertial>
  </link>
  <joint name="RR_calf_rotor_fixed" type="fixed">
    <parent link="RR_thigh"/>
    <child link="RR_calf_rotor"/>
    <origin xyz="0 0.0997 0" rpy="0 0 0"/>
  </joint>
  <link name="RR_foot">
    <!-- foot ball -->
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0265"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="1.6854e-05" ixy="0" ixz="0" iyy="1.6854e-05" iyz="0" izz="1.6854e-05"/>
    </inertial>
  </link>
  <joint name="RR_foot_fixed" type="fixed">
    <parent link="RR_calf"/>
    <child link="RR_foot"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
  </joint>

  <!-- ===== RL leg ===== -->
  <link name="RL_hip">
    <!-- thigh actuator, axis along y -->
    <collision>
      <origin xyz="0 0.083 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.0418"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.022191 0.015144 -1.5e-05" rpy="0 0 0"/>
      <mass value="1.993"/>
      <inertia ixx="0.002446735" ixy="0.00059805" ixz="-1.945e-06" iyy="0.003925876" iyz="1.284e-06" izz="0.004148145"/>
    </inertial>
  </link>
  <joint name="RL_hip_joint" type="revolute">
    <parent link="trunk"/>
    <child link="RL_hip"/>
    <origin xyz="-0.2407 0.051 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="35.278" lower="-1.2217304763960306" upper="1.2217304763960306" velocity="20"/>
  </joint>
  <link name="RL_hip_rotor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.146"/>
      <inertia ixx="0.000138702" ixy="0" ixz="0" iyy="8.3352e-05" iyz="0" izz="8.3352e-05"/>
    </inertial>
  </link>
  <joint name="RL_hip_rotor_fixed" type="fixed">
    <parent link="trunk"/>
    <child link="RL_hip_rotor"/>
    <origin xyz="-0.139985 0.051 0" rpy="0 0 0"/>
  </joint>
  <link name="RL_thigh">
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.0374 0.043"/></geometry>
    </collision>
    <inertial>
      <origin xyz="-0.005607 -0.003877 -0.048199" rpy="0 0 0"/>
      <mass value="0.639"/>
      <inertia ixx="0.004173855" ixy="1.0284e-05" ixz="-0.000318874" iyy="0.004343802" iyz="0.000109233" izz="0.000340136"/>
    </inertial>
  </link>
  <joint name="RL_thigh_joint" type="continuous">
    <parent link="RL_hip"/>
    <child link="RL_thigh"/>
    <origin xyz="0 0.0868 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="35.278" velocity="20"/>
  </joint>
  <link name="RL_thigh_rotor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.146"/>
      <inertia ixx="8.3352e-05" ixy="0" ixz="0" iyy="0.000138702" iyz="0" izz="8.3352e-05"/>
    </inertial>
  </link>
  <joint name="RL_thigh_rotor_fixed" type="fixed">
    <parent link="RL_hip"/>
    <child link="RL_thigh_rotor"/>
    <origin xyz="0 0.0298 0" rpy="0 0 0"/>
  </joint>
  <link name="RL_calf">
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.0208 0.016"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.002781 6.3e-05 -0.142518" rpy="0 0 0"/>
      <mass value="0.207"/>
      <inertia ixx="0.002129279" ixy="3.9e-08" ixz="5.757e-06" iyy="0.002141463" iyz="-5.16e-07" izz="3.7583e-05"/>
    </inertial>
  </link>
  <joint name="RL_calf_joint" type="revolute">
    <parent link="RL_thigh"/>
    <child link="RL_calf"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="44.4" lower="-2.775073510670984" upper="-0.6457718232379019" velocity="15.89"/>
  </joint>
  <link name="RL_calf_rotor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.132"/>
      <inertia ixx="0.000145463" ixy="0" ixz="0" iyy="0.000133031" iyz="0" izz="0.000145463"/>
    </inertial>
  </link>
  <joint name="RL_calf_rotor_fixed" type="fixed">
    <parent link="RL_thigh"/>
    <child link="RL_calf_rotor"/>
    <origin xyz="0 -0.0997 0" rpy="0 0 0"/>
  </joint>
  <link name="RL_foot">
    <!-- foot ball -->
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0265"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="1.6854e-05" ixy="0" ixz="0" iyy="1.6854e-05" iyz="0" izz="1.6854e-05"/>
    </inertial>
  </link>
  <joint name="RL_foot_fixed" type="fixed">
    <parent link="RL_calf"/>
    <child link="RL_foot"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
  </joint>
</robot>
