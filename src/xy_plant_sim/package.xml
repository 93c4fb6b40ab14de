<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>xy_plant_sim</name>
  <version>0.1.0</version>
  <description>Simulation of an X-Y PMLSM stage (two axes, friction, force limits, encoders, disturbance cases) and plant_node, which owns simulated time.</description>
  <maintainer email="dev@xy-contour.invalid">xy-contour developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>xy_interfaces_py</exec_depend>
  <exec_depend>xy_graph</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
