<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sma_driver</name>
  <version>0.1.0</version>
  <description>Hardware-abstraction node for SMA wire current sources: sim, serial and I2C backends, hard safety limits and diagnostics.</description>
  <maintainer email="maintainers@sma-continuum.org">SMA continuum robot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>sma_description</exec_depend>
  <exec_depend>sma_common</exec_depend>
  <exec_depend>sma_hardware_interface</exec_depend>
  <exec_depend>sma_kinematics</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-smbus2</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-flake8</test_depend>
  <!-- the tests run the driver on the simulated hardware (backend sim, bus emulated) and
       close the shipped control loops through the firmware image -->
  <test_depend>sma_sim_hw</test_depend>
  <test_depend>python3-scipy</test_depend>
  <test_depend>python3-yaml</test_depend>
  <test_depend>sma_control</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
