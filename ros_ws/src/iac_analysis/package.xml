<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>iac_analysis</name>
  <version>0.1.0</version>
  <description>Offline analysis of recorded runs (ROS-free: rosbags, numpy, matplotlib, iac_core): bag reading with the message definitions stored in the bag, metrics, figures, reference comparison.</description>
  <maintainer email="iac@example.org">IAC simulation team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>iac_core</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
