<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>iac_cable_node</name>
  <version>0.1.0</version>
  <description>Cable node of the in-air-capturing simulation: integrates the AC-CD cable (modal beam, lumped mass or rigid) with iac_core and publishes end forces with the CD-end impedance.</description>
  <maintainer email="iac@example.org">IAC simulation team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <exec_depend>iac_interfaces</exec_depend>
  <exec_depend>iac_core</exec_depend>
  <exec_depend>iac_runtime</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
