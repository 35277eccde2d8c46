<?xml version="1.0"?>
<!--
Writes assets/ur5e/ur5e.urdf from the UR5e's published kinematic and inertial parameters.

    python3 scripts/ur5e_urdf.py > assets/ur5e/ur5e.urdf      (needs numpy)

Where each number comes from is in docs/arm.md. In short:
- the standard Denavit-Hartenberg table (a, d, alpha) and the link masses and centres of mass
  are Universal Robots' own published figures for the UR5e ("DH parameters for calculations of
  kinematics and dynamics");
- joint limits, speeds and torques are the UR5e's technical specification (every joint
  +-360 deg at 180 deg/s; base, shoulder and elbow 150 N m, the wrists 28 N m);
- UR publishes no inertia tensors, so each link's is that of a solid cylinder of the link's
  mass around its segment, the approximation the ROS-Industrial description uses;
- collision shapes are cylinders around each segment (radii from the UR5e's drawings, rounded).

The URDF's link frames are the DH frames: link i's frame is DH frame i-1 turned by joint i about
its z axis, so joint i's fixed origin is link i-1's DH transform Tz(d) Tx(a) Rx(alpha), and the
flange (`tool0`) is DH frame 6. Only primitive shapes are used, so the simulation, the replay
page and the MCAP export draw the arm from this file alone.
-->
<robot name="ur5e">
  <link name="base_link">
    <collision>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.09"/></geometry>
    </collision>
  </link>
  <link name="shoulder_pan_link">
    <inertial>
      <origin xyz="0 -0.00193 0.13689" rpy="0 0 0"/>
      <mass value="3.761"/>
      <inertia ixx="1.356507e-02" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.356507e-02" iyz="0.000000e+00" izz="1.057781e-02"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.08125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.1625"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_pan_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318531" upper="6.28318531" effort="150.0" velocity="3.14159265"/>
  </joint>
  <link name="shoulder_lift_link">
    <inertial>
      <origin xyz="-0.2125 0 0.11336" rpy="0 0 0"/>
      <mass value="8.058"/>
      <inertia ixx="1.450440e-02" ixy="0.000000e+00" ixz="6.982782e-18" iyy="1.285419e-01" iyz="0.000000e+00" izz="1.285419e-01"/>
    </inertial>
    <collision>
      <origin xyz="-0.2125 0 0" rpy="0 -1.57079633 0"/>
      <geometry><cylinder radius="0.06" length="0.425"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_pan_link"/>
    <child link="shoulder_lift_link"/>
    <origin xyz="0 0 0.1625" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318531" upper="6.28318531" effort="150.0" velocity="3.14159265"/>
  </joint>
  <link name="elbow_link">
    <inertial>
      <origin xyz="-0.2422 0 0.0265" rpy="0 0 0"/>
      <mass value="2.846"/>
      <inertia ixx="3.557500e-03" ixy="0.000000e+00" ixz="2.124911e-18" iyy="3.825993e-02" iyz="0.000000e+00" izz="3.825993e-02"/>
    </inertial>
    <collision>
      <origin xyz="-0.1961 0 0" rpy="0 -1.57079633 0"/>
      <geometry><cylinder radius="0.05" length="0.3922"/></geometry>
    </collision>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="shoulder_lift_link"/>
    <child link="elbow_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318531" upper="6.28318531" effort="150.0" velocity="3.14159265"/>
  </joint>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 -0.01634 0.1315" rpy="0 0 0"/>
      <mass value="1.37"/>
      <inertia ixx="2.722177e-03" ixy="0.000000e+00" ixz="0.000000e+00" iyy="2.722177e-03" iyz="0.000000e+00" izz="1.387125e-03"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.06665" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.1333"/></geometry>
    </collision>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="elbow_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.3922 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318531" upper="6.28318531" effort="28.0" velocity="3.14159265"/>
  </joint>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0.01634 0.0979" rpy="0 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="1.734968e-03" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.734968e-03" iyz="0.000000e+00" izz="1.316250e-03"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.04985" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.0997"/></geometry>
    </collision>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0 0.1333" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318531" upper="6.28318531" effort="28.0" velocity="3.14159265"/>
  </joint>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0 0.098441" rpy="0 0 0"/>
      <mass value="0.365"/>
      <inertia ixx="4.865194e-04" ixy="0.000000e+00" ixz="0.000000e+00" iyy="4.865194e-04" iyz="0.000000e+00" izz="3.695625e-04"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.0498" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.0996"/></geometry>
    </collision>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.0997" rpy="-1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318531" upper="6.28318531" effort="28.0" velocity="3.14159265"/>
  </joint>
  <link name="tool0"/>
  <joint name="flange" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0 0.0996" rpy="0 0 0"/>
  </joint>
</robot>
