<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sma_hardware_interface</name>
  <version>0.1.0</version>
  <description>The contract between the SMA driver and its hardware: the Backend protocol, its errors, the backend registry (entry points) and the serial current-source board's byte protocol (pure Python: numpy).</description>
  <maintainer email="maintainers@sma-continuum.org">SMA continuum robot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-flake8</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
