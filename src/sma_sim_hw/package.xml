<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sma_sim_hw</name>
  <version>0.1.0</version>
  <description>Physics of SMA wires and continuum backbones; simulated hardware, serial board emulator and I2C chip emulators.</description>
  <maintainer email="maintainers@sma-continuum.org">SMA continuum robot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>sma_description</exec_depend>
  <exec_depend>sma_common</exec_depend>
  <exec_depend>sma_hardware_interface</exec_depend>
  <exec_depend>sma_kinematics</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-serial</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-flake8</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-smbus2</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
