<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>kbcrane_control</name>
  <version>0.1.0</version>
  <description>1 kHz P + velocity feed-forward controller with deadband compensation (eqs 29, 34) and GA gain tuning.</description>
  <maintainer email="kbcrane@example.org">kbcrane developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>kbcrane_msgs</exec_depend>
  <exec_depend>kbcrane_base</exec_depend>
  <!-- the path generator's planner: the tuner's and the closed loop's reference -->
  <exec_depend>kbcrane_path</exec_depend>
  <!-- only for the tuning subpackage (kbcrane_control.tuning, kbcrane tune); the controller
       node imports neither kbcrane_sim nor numba (test_control_node_imports.py) -->
  <exec_depend>kbcrane_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>kbcrane_cli</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
