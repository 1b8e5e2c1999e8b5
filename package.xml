<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!--
  ROS 2 manifest: the repository root is the ament_python package edt_ros (colcon
  finds this file; setup.py / setup.cfg install lib/edt_ros/edt_sim and share/edt_ros/).
  Version follows pyproject.toml. The pip-only dependencies (numba, scikit-sundae,
  mcap) have no rosdep keys: install them with `pip install .` (see README).
-->
<package format="3">
  <name>edt_ros</name>
  <version>0.1.0</version>
  <description>Verified simulator of an electrodynamic tether in low Earth orbit (Ellis &amp; Hall 2009 model): the edt_sim simulation node and the edt_dynamics core</description>
  <maintainer email="maintainers@users.noreply.edtsim.example">edt-sim maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
