<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>lfd_ros</name>
  <version>0.1.0</version>
  <description>
    Learning robot motions from demonstration for ROS 2 Jazzy: demonstrations from bags,
    Dynamic Movement Primitives and SEDS models, and nodes that learn and run them.
  </description>
  <maintainer email="maintainers@lfd-ros.dev">lfd_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <!-- generator state_source tf; imported only then -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-rosbags</exec_depend>
  <!-- JT-DS's synergy fit (lfd_ros.models.synergy_fit): pip install clarabel -->
  <exec_depend>python3-clarabel</exec_depend>
  <!-- figures of lfd demo (lfd_ros.plotting) -->
  <exec_depend>python3-matplotlib</exec_depend>

  <!-- lfd_ros.nodes.harness (the tests' pytest plugin) imports it -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
