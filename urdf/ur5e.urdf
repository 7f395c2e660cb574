<?xml version="1.0"?>
<!-- A Universal Robots UR5e, kinematics and inertias only (no meshes), for fjedr_ros.
     Where each number comes from:
     - kinematics: UR's published DH parameters of the UR5e ("DH parameters for calculations of
       kinematics and dynamics", universal-robots.com): a = [0, -0.425, -0.3922, 0, 0, 0] m,
       d = [0.1625, 0, 0, 0.1333, 0.0997, 0.0996] m, alpha = [pi/2, 0, 0, pi/2, -pi/2, 0];
     - masses [3.761, 8.058, 2.846, 1.37, 1.3, 0.365] kg and centres of mass (in DH frame i): the
       same page;
     - inertia tensors at the centres of mass, in DH frame i's orientation: UniversalRobots'
       Universal_Robots_ROS2_Description, config/ur5e/physical_parameters.yaml ("tensor"; its
       "rotation" entries turn its link frames back to the DH frames, which this file uses).
     Joint limits: +-2 pi; effort 150 N*m (base, shoulder, elbow) and 28 N*m (wrists), UR's data
     sheet. Frames: the URDF frame of link i is DH frame i-1 turned by q_i about its z; joint i+1
     sits at Tz(d_i) Tx(a_i) Rx(alpha_i) from it, so that the inertial of link i is placed at that
     transform of its DH centre of mass. q = 0 is UR's zero (the arm stretched out horizontally).
     The drive of each joint (gear, motor, coupling) is in params/ur5e.yaml, not here.
     Written by tools/ur5e_urdf.py from the numbers above. -->
<robot name="ur5e">
  <link name="base_link"/>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150" velocity="3.14159265"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 -0.00193 0.13689" rpy="1.570796327 0 0"/>
      <mass value="3.761"/>
      <inertia ixx="0.0070021" ixy="7.3e-07" ixz="-1.053e-05" iyy="0.00648091" iyz="0.00049994" izz="0.00657286"/>
    </inertial>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0.1625" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150" velocity="3.14159265"/>
  </joint>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="-0.2125 0 0.11336" rpy="0 0 0"/>
      <mass value="8.058"/>
      <inertia ixx="0.01505885" ixy="-5.4e-05" ixz="5.63e-06" iyy="0.33388086" iyz="-1.81e-06" izz="0.33247207"/>
    </inertial>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150" velocity="3.14159265"/>
  </joint>
  <link name="forearm_link">
    <inertial>
      <origin xyz="-0.2422 0 0.0265" rpy="0 0 0"/>
      <mass value="2.846"/>
      <inertia ixx="0.00399632" ixy="-1.365e-05" ixz="0.00137272" iyy="0.07879254" iyz="-6.6e-06" izz="0.0784851"/>
    </inertial>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.3922 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28" velocity="3.14159265"/>
  </joint>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 -0.01634 0.1315" rpy="1.570796327 0 0"/>
      <mass value="1.37"/>
      <inertia ixx="0.00165491" ixy="-2.82e-06" ixz="-4.38e-06" iyy="0.00135962" iyz="0.00010157" izz="0.00126279"/>
    </inertial>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0 0.1333" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28" velocity="3.14159265"/>
  </joint>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0.01634 0.0979" rpy="-1.570796327 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.00135617" ixy="-2.74e-06" ixz="4.44e-06" iyy="0.00127827" iyz="-5.048e-05" izz="0.00096614"/>
    </inertial>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.0997" rpy="-1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28" velocity="3.14159265"/>
  </joint>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0 0.098441" rpy="0 0 0"/>
      <mass value="0.365"/>
      <inertia ixx="0.00018694" ixy="6e-08" ixz="-1.7e-07" iyy="0.00018908" iyz="-9.2e-07" izz="0.00025756"/>
    </inertial>
  </link>
  <joint name="flange" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0 0.0996" rpy="0 0 0"/>
  </joint>
  <link name="tool0"/>
</robot>
