<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>xy_contour_control</name>
  <version>0.1.0</version>
  <description>Contour control of an X-Y stage: M1 P-PI-PI cascade, M2 cross-coupled control, M3 ACPDC (LADRC + LESO + APC); the offline simulator, CEAM, the axis, coupling, trajectory and recorder nodes, and the xyc command line.</description>
  <maintainer email="dev@xy-contour.invalid">xy-contour developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>xy_interfaces_py</exec_depend>
  <exec_depend>xy_graph</exec_depend>
  <exec_depend>xy_plant_sim</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- keys the rosdistro lacks: rosdep/xy_contour.yaml -->
  <exec_depend>python3-mcap</exec_depend>
  <exec_depend>python3-mcap-ros2-support</exec_depend>
  <exec_depend>python3-rosbags</exec_depend>
  <exec_depend>python3-foxglove-sdk</exec_depend>
  <exec_depend>python3-pandas</exec_depend>
  <exec_depend>python3-xarray</exec_depend>
  <!-- from PyPI (no rosdep key; setup.py install_requires and requirements.txt pin them):
       mcap, mcap-ros2-support (reading bags), rosbags (writing the bag directory) -->
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
