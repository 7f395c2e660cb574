<?xml version="1.0"?>
<!-- The paper's single-link rig (params/single_link.yaml), as a URDF: the same eq. (1) as the
     analytic model robot.model: single_link (test_urdf.py checks D and g to 1e-9).
     q = 0 hangs down; the joint turns about y, so that g(q) = mgl sin q.
     The link is one rigid body: a steel tube 0.8 m x 30 x 2 mm (1.105 kg), a 1.4 kg payload at its
     end and a 4.2 kg counterweight 0.30 m behind the pivot (docs/parameters.md). Its mass
     properties are those of the analytic model: m = 6.705 kg, its centre of mass c below the pivot
     with m g c = 2.962 N*m (c = 2.962 / (9.81 * 6.705) m), and an inertia about the axis of
     1.5097 kg*m^2 (iyy at the centre of mass = 1.5097 - m c^2). ixx is taken equal to iyy (a
     slender body along z) and izz small; they do not enter a single joint about y. -->
<robot name="fjedr_single_link">
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="20" velocity="10"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 -0.045031588245265570" rpy="0 0 0"/>
      <mass value="6.705"/>
      <inertia ixx="1.49610330638303" ixy="0" ixz="0" iyy="1.49610330638303" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.4" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.8"/></geometry>
    </visual>
  </link>
</robot>
