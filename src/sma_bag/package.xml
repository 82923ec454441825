<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sma_bag</name>
  <version>0.1.0</version>
  <description>rosbag2 bags with MCAP storage without rosbag2: writer, reader, metadata, QoS rules, message definitions, recovery of a bag whose recorder was killed, playback timing (no rclpy outside its one adapter module).</description>
  <maintainer email="maintainers@sma-continuum.org">SMA continuum robot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-mcap</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- sma_bag.ros, the rclpy adapter of the record and play tools -->
  <exec_depend>rclpy</exec_depend>
  <!-- sma_bag.testing, the helpers that write test bags -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-rosbags</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-flake8</test_depend>
  <test_depend>sensor_msgs</test_depend>
  <test_depend>std_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
