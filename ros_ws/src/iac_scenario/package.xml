<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>iac_scenario</name>
  <version>0.1.0</version>
  <description>Scenario/config layer of the in-air-capturing simulation: YAML scenario files and --set overrides, validated with key-path messages, mapped onto the typed frozen configuration objects of iac_core.config.</description>
  <maintainer email="iac@example.org">IAC simulation team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>iac_core</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
