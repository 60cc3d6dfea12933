<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>iac_campaign</name>
  <version>0.1.0</version>
  <description>Monte Carlo campaigns (ROS-free): campaign specs with dispersions on scenario keys, per-run seeds derived from a master seed, runs on dask.distributed, resume and rerun, statistics.</description>
  <maintainer email="iac@example.org">IAC simulation team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>iac_core</exec_depend>
  <exec_depend>iac_scenario</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>iac_analysis</exec_depend>
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
