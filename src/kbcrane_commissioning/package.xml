<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>kbcrane_commissioning</name>
  <version>0.1.0</version>
  <description>Commissioning a crane: identify deadbands, top speeds and natural frequencies through the valves (kbcrane identify).</description>
  <maintainer email="kbcrane@example.org">kbcrane developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>kbcrane_msgs</exec_depend>
  <exec_depend>kbcrane_base</exec_depend>
  <exec_depend>kbcrane_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>kbcrane_control</test_depend>
  <test_depend>kbcrane_path</test_depend>
  <test_depend>kbcrane_hw</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
