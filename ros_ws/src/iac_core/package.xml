<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>iac_core</name>
  <version>0.1.0</version>
  <description>Pure-Python physics of the in-air-capturing simulation: Earth, EGM96 gravity, USSA76 atmosphere, 3-DOF vehicles, aerodynamics, cable models, integrators. Imports no rclpy.</description>
  <maintainer email="iac-dev@example.org">IAC simulation team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
