<?xml version="1.0"?>
<!-- The 2-link planar arm of params/two_link.yaml as a URDF: the same eq. (1) as the analytic model
     robot.model: planar_arm (test_urdf.py checks D, C q_dot and g to 1e-9). Both joints turn about
     y, in the vertical x-z plane; q = 0 hangs down; joint angles are relative. Links: slender
     tubes of 0.5 m and 0.4 m, 1.5 kg and 0.8 kg, centres of mass at mid-length, inertia about the
     centre m l^2 / 12 (0.031 and 0.011 kg*m^2 as in the analytic file). ixx = iyy (slender along z);
     izz is small and does not enter a planar motion about y. The fixed tool frame at the end of the
     forearm carries no mass: it is merged into the forearm. -->
<robot name="fjedr_two_link">
  <link name="base_link"/>
  <joint name="shoulder" type="revolute">
    <parent link="base_link"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="30" velocity="10"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.031" ixy="0" ixz="0" iyy="0.031" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="elbow" type="continuous">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0 0 -0.5" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.011" ixy="0" ixz="0" iyy="0.011" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="tool_mount" type="fixed">
    <parent link="forearm"/>
    <child link="tool0"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
  </joint>
  <link name="tool0"/>
</robot>
