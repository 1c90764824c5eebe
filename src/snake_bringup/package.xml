<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>snake_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of the snake robot graph: starts, watches and stops the nodes (simulated or real board), records the run, and holds the configuration, launch files and robot model.</description>
  <maintainer email="dev@snake-robotics.example">Snake robot developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>snake_msgs_py</exec_depend>
  <exec_depend>snake_gait</exec_depend>
  <exec_depend>snake_kinematics</exec_depend>
  <exec_depend>snake_servo_driver</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
