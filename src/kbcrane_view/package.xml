<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>kbcrane_view</name>
  <version>0.1.0</version>
  <description>kbcrane view: the crane live as a Foxglove WebSocket server (3D scene, the kbcrane topics, a layout) and an offline web page (side and top views, error and valve plots, path status, Stop / E-stop).</description>
  <maintainer email="kbcrane@example.org">kbcrane developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>kbcrane_msgs</exec_depend>
  <exec_depend>kbcrane_base</exec_depend>
  <exec_depend>kbcrane_cli</exec_depend>
  <exec_depend>kbcrane_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- foxglove-sdk is on PyPI only: pip install foxglove-sdk on a robot PC -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-selenium</test_depend>
  <test_depend>chromium-driver</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
