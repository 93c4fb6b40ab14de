<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>xy_interfaces_py</name>
  <version>0.1.0</version>
  <description>xy-contour contract: errors, declarative parameters, params-file reader (pure Python over standard messages).</description>
  <maintainer email="dev@xy-contour.invalid">xy-contour developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
