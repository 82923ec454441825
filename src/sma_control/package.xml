<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sma_control</name>
  <version>0.1.0</version>
  <description>Self-sensing PID control with pre-heating, wire allocation, feed-forward timed mode, autotune and calibration; controller node.</description>
  <maintainer email="maintainers@sma-continuum.org">SMA continuum robot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>sma_description</exec_depend>
  <exec_depend>sma_common</exec_depend>
  <exec_depend>sma_kinematics</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- the calibration tool: the simulator is its default source, rosbags reads recorded bags -->
  <exec_depend>sma_sim_hw</exec_depend>
  <exec_depend>python3-rosbags</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_index_python</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
