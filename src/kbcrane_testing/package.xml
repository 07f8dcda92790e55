<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>kbcrane_testing</name>
  <version>0.1.0</version>
  <description>Test support shared by the kbcrane packages' tests: start nodes as separate processes, a node in the test, graph helpers.</description>
  <maintainer email="kbcrane@example.org">kbcrane developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>kbcrane_base</exec_depend>
  <exec_depend>kbcrane_cli</exec_depend>
  <exec_depend>python3-pytest</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
