<?xml version="1.0"?>
<!--
  SCHUNK Dexterous Hand (SDH2), simplified for liftcell: primitive (box) collision shapes with
  the real dimensions and masses of docs/sdh_protocol.md §4 (proximal link 86.5 mm, distal
  link 68.5 mm, finger bases 66 mm apart, knuckles at (0.01905, +-0.033, 0.0745), thumb base
  at (-0.03811, 0, 0.0745), proximal joints 16.5 mm above the knuckles).

  Conventions liftcell relies on:
  - Actuated joints are named axis_<N>_..., N = the SDH firmware axis (0 base rotation;
    1, 2 finger 0; 3, 4 finger 1 = thumb; 5, 6 finger 2). axis_0 drives both knuckles
    (finger 0 mimics finger 2 with the opposite rotation axis).
  - Positive angles flex a finger toward the palm centre (toward the thumb at base 0 deg,
    toward the opposite finger at base 90 deg, the pinch posture).
  - Tactile pads are links pad_m<K> fixed to their finger link, K = DSA matrix index
    (finger*2 + part, 0 proximal, 1 distal); the box's -x face (+x for the thumb) is the
    sensing surface: 6 x 14 texels (proximal) or 6 x 13 (distal) of 3.4 mm.
  - The distal links' collision boxes are recessed 6 mm behind the pad, which covers the
    whole inner face (a fingertip pad may be simulated as a curved surface).
  - Limits: base [0, 90] deg, other axes [-90, 90] deg; effort = motor torque limit (N m),
    velocity = firmware velocity limit (rad/s).
-->
<robot name="sdh2">
  <link name="palm">
    <inertial>
      <origin xyz="-0.0095 0 0.0355" rpy="0 0 0"/>
      <mass value="1.0288"/>
      <inertia ixx="1.784e-03" ixy="0" ixz="0" iyy="1.603e-03" iyz="0" izz="2.371e-03"/>
    </inertial>
    <collision>
      <origin xyz="-0.0095 0 0.0355" rpy="0 0 0"/>
      <geometry><box size="0.113 0.122 0.077"/></geometry>
    </collision>
  </link>
  <link name="f0_knuckle">
    <inertial>
      <origin xyz="0 0.00205 0.01525" rpy="0 0 0"/>
      <mass value="0.047"/>
      <inertia ixx="1.301e-05" ixy="0" ixz="0" iyy="1.150e-05" iyz="0" izz="1.723e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0.00205 0.01525" rpy="0 0 0"/>
      <geometry><box size="0.0448 0.0489 0.0305"/></geometry>
    </collision>
  </link>
  <joint name="axis_0_f0_knuckle" type="revolute">
    <parent link="palm"/>
    <child link="f0_knuckle"/>
    <origin xyz="0.01905 -0.033 0.0745" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0.000000" upper="1.570796" effort="5" velocity="1.3963"/>
    <mimic joint="axis_0_f2_knuckle" multiplier="1" offset="0"/>
  </joint>
  <link name="f0_proximal">
    <inertial>
      <origin xyz="0.0005 0 0.04325" rpy="0 0 0"/>
      <mass value="0.167"/>
      <inertia ixx="1.150e-04" ixy="0" ixz="0" iyy="1.158e-04" iyz="0" izz="2.261e-05"/>
    </inertial>
    <collision>
      <origin xyz="0.0005 0 0.04325" rpy="0 0 0"/>
      <geometry><box size="0.029 0.028 0.0865"/></geometry>
    </collision>
  </link>
  <joint name="axis_1_f0_proximal" type="revolute">
    <parent link="f0_knuckle"/>
    <child link="f0_proximal"/>
    <origin xyz="0 0 0.0165" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.570796" upper="1.570796" effort="6.0" velocity="1.7453"/>
  </joint>
  <link name="f0_distal">
    <inertial>
      <origin xyz="0.0005 0 0.03425" rpy="0 0 0"/>
      <mass value="0.0929"/>
      <inertia ixx="4.240e-05" ixy="0" ixz="0" iyy="4.284e-05" iyz="0" izz="1.258e-05"/>
    </inertial>
    <collision>
      <origin xyz="0.0035 0 0.03425" rpy="0 0 0"/>
      <geometry><box size="0.023 0.028 0.0685"/></geometry>
    </collision>
  </link>
  <joint name="axis_2_f0_distal" type="revolute">
    <parent link="f0_proximal"/>
    <child link="f0_distal"/>
    <origin xyz="0 0 0.0865" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.570796" upper="1.570796" effort="3.0" velocity="1.7453"/>
  </joint>
  <link name="pad_m0">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.002 0.020399999999999998 0.047599999999999996"/></geometry>
    </collision>
  </link>
  <joint name="pad_m0_mount" type="fixed">
    <parent link="f0_proximal"/>
    <child link="pad_m0"/>
    <origin xyz="-0.015 0 0.04325" rpy="0 0 0"/>
  </joint>
  <link name="pad_m1">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.002 0.020399999999999998 0.044199999999999996"/></geometry>
    </collision>
  </link>
  <joint name="pad_m1_mount" type="fixed">
    <parent link="f0_distal"/>
    <child link="pad_m1"/>
    <origin xyz="-0.015 0 0.035" rpy="0 0 0"/>
  </joint>
  <link name="f2_knuckle">
    <inertial>
      <origin xyz="0 0.00205 0.01525" rpy="0 0 0"/>
      <mass value="0.047"/>
      <inertia ixx="1.301e-05" ixy="0" ixz="0" iyy="1.150e-05" iyz="0" izz="1.723e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0.00205 0.01525" rpy="0 0 0"/>
      <geometry><box size="0.0448 0.0489 0.0305"/></geometry>
    </collision>
  </link>
  <joint name="axis_0_f2_knuckle" type="revolute">
    <parent link="palm"/>
    <child link="f2_knuckle"/>
    <origin xyz="0.01905 0.033 0.0745" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.000000" upper="1.570796" effort="5" velocity="1.3963"/>
  </joint>
  <link name="f2_proximal">
    <inertial>
      <origin xyz="0.0005 0 0.04325" rpy="0 0 0"/>
      <mass value="0.167"/>
      <inertia ixx="1.150e-04" ixy="0" ixz="0" iyy="1.158e-04" iyz="0" izz="2.261e-05"/>
    </inertial>
    <collision>
      <origin xyz="0.0005 0 0.04325" rpy="0 0 0"/>
      <geometry><box size="0.029 0.028 0.0865"/></geometry>
    </collision>
  </link>
  <joint name="axis_5_f2_proximal" type="revolute">
    <parent link="f2_knuckle"/>
    <child link="f2_proximal"/>
    <origin xyz="0 0 0.0165" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.570796" upper="1.570796" effort="6.0" velocity="1.7453"/>
  </joint>
  <link name="f2_distal">
    <inertial>
      <origin xyz="0.0005 0 0.03425" rpy="0 0 0"/>
      <mass value="0.0929"/>
      <inertia ixx="4.240e-05" ixy="0" ixz="0" iyy="4.284e-05" iyz="0" izz="1.258e-05"/>
    </inertial>
    <collision>
      <origin xyz="0.0035 0 0.03425" rpy="0 0 0"/>
      <geometry><box size="0.023 0.028 0.0685"/></geometry>
    </collision>
  </link>
  <joint name="axis_6_f2_distal" type="revolute">
    <parent link="f2_proximal"/>
    <child link="f2_distal"/>
    <origin xyz="0 0 0.0865" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.570796" upper="1.570796" effort="3.0" velocity="1.7453"/>
  </joint>
  <link name="pad_m4">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.002 0.020399999999999998 0.047599999999999996"/></geometry>
    </collision>
  </link>
  <joint name="pad_m4_mount" type="fixed">
    <parent link="f2_proximal"/>
    <child link="pad_m4"/>
    <origin xyz="-0.015 0 0.04325" rpy="0 0 0"/>
  </joint>
  <link name="pad_m5">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.002 0.020399999999999998 0.044199999999999996"/></geometry>
    </collision>
  </link>
  <joint name="pad_m5_mount" type="fixed">
    <parent link="f2_distal"/>
    <child link="pad_m5"/>
    <origin xyz="-0.015 0 0.035" rpy="0 0 0"/>
  </joint>
  <link name="f1_proximal">
    <inertial>
      <origin xyz="-0.0005 0 0.04325" rpy="0 0 0"/>
      <mass value="0.167"/>
      <inertia ixx="1.150e-04" ixy="0" ixz="0" iyy="1.158e-04" iyz="0" izz="2.261e-05"/>
    </inertial>
    <collision>
      <origin xyz="-0.0005 0 0.04325" rpy="0 0 0"/>
      <geometry><box size="0.029 0.028 0.0865"/></geometry>
    </collision>
  </link>
  <joint name="axis_3_f1_proximal" type="revolute">
    <parent link="palm"/>
    <child link="f1_proximal"/>
    <origin xyz="-0.03811 0 0.091" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.570796" upper="1.570796" effort="6.0" velocity="1.7453"/>
  </joint>
  <link name="f1_distal">
    <inertial>
      <origin xyz="-0.0005 0 0.03425" rpy="0 0 0"/>
      <mass value="0.0929"/>
      <inertia ixx="4.240e-05" ixy="0" ixz="0" iyy="4.284e-05" iyz="0" izz="1.258e-05"/>
    </inertial>
    <collision>
      <origin xyz="-0.0035 0 0.03425" rpy="0 0 0"/>
      <geometry><box size="0.023 0.028 0.0685"/></geometry>
    </collision>
  </link>
  <joint name="axis_4_f1_distal" type="revolute">
    <parent link="f1_proximal"/>
    <child link="f1_distal"/>
    <origin xyz="0 0 0.0865" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.570796" upper="1.570796" effort="3.0" velocity="1.7453"/>
  </joint>
  <link name="pad_m2">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.002 0.020399999999999998 0.047599999999999996"/></geometry>
    </collision>
  </link>
  <joint name="pad_m2_mount" type="fixed">
    <parent link="f1_proximal"/>
    <child link="pad_m2"/>
    <origin xyz="0.015 0 0.04325" rpy="0 0 0"/>
  </joint>
  <link name="pad_m3">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.002 0.020399999999999998 0.044199999999999996"/></geometry>
    </collision>
  </link>
  <joint name="pad_m3_mount" type="fixed">
    <parent link="f1_distal"/>
    <child link="pad_m3"/>
    <origin xyz="0.015 0 0.035" rpy="0 0 0"/>
  </joint>
</robot>
