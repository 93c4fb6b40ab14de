<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>xy_graph</name>
  <version>0.1.0</version>
  <description>The runtime of the xy-contour node graph: managed (lifecycle) lockstep nodes with their run phases, watchdog and message-integrity gate, the launcher that manages a run's processes, and the ROS domain lease.</description>
  <maintainer email="dev@xy-contour.invalid">xy-contour developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>xy_interfaces_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
