<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>snake_servo_driver</name>
  <version>0.1.0</version>
  <description>Servo driver of the snake robot: JointState targets to servo commands on a serial port, for two boards, the Cytron SC16A (its serial protocol) and ROBOTIS Dynamixel X servos (Protocol 2.0 through dynamixel_sdk, e.g. on a U2D2), with a simulator of each on a pseudo-terminal.</description>
  <maintainer email="dev@snake-robotics.example">Snake robot developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>snake_msgs_py</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- ROBOTIS's SDK, imported only when board is dynamixel -->
  <exec_depend>dynamixel_sdk</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
