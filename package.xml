<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fjedr_ros</name>
  <version>0.1.0</version>
  <description>Voltage-based adaptive control of flexible-joint electrically driven robots: an FJEDR
    plant simulator, the DAFC and FAT (Fourier-series) controllers, a trajectory generator and
    performance metrics, as ROS 2 nodes over a ROS-free numerical core.</description>
  <maintainer email="maintainers@users.noreply.fjedrros.example">fjedr_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>fjedr_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>
  <!-- Debian's python3-dask, -distributed, -pyarrow, -tqdm; where rosdep lacks one, pip install the pin of requirements.txt -->
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-pyarrow</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- rosbags is not in rosdep: pip install rosbags==0.11.9 (see README) -->
  <!-- nor foxglove-sdk, the live view's server: pip install foxglove-sdk==0.30.3 -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
