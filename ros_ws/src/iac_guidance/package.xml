<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>iac_guidance</name>
  <version>0.1.0</version>
  <description>Guidance API of the in-air-capturing simulation (GuidanceLaw, load_law, the example MatchDescentGuidance; ROS-free) and the guidance participant node.</description>
  <maintainer email="iac@example.org">IAC simulation team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>iac_interfaces</exec_depend>
  <exec_depend>iac_core</exec_depend>
  <exec_depend>iac_runtime</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
