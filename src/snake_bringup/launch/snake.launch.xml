<?xml version="1.0"?>
<!-- The snake graph, for XML launch files: the same arguments as snake.launch.py, which
     builds the graph (it waits for the simulator's pseudo-terminal and the recorder, which
     launch's XML cannot express). Include it with
     <include file="$(find-pkg-share snake_bringup)/launch/snake.launch.xml"/>. -->
<launch>
  <arg name="namespace" default="/snake" description="ROS namespace of the graph"/>
  <arg name="board" default="sc16a" description="servo board: sc16a (Cytron SC16A) or dynamixel (ROBOTIS X series)"/>
  <arg name="port" default="" description="serial device of a real board; empty: start the simulator"/>
  <arg name="baud" default="" description="serial baud rate; empty: 9600 for sc16a, 57600 for dynamixel"/>
  <arg name="control" default="table" description="who drives the planner: table (the gait) or cmd_vel"/>
  <arg name="cycles" default="0" description="gait cycles to run, then end the launch (0: until Ctrl-C)"/>
  <arg name="record" default="true" description="record a bag (the recorder node)"/>
  <arg name="bag" default="" description="bag directory to create; empty: bags/snake_&lt;date&gt;_&lt;time&gt; in the working directory"/>
  <arg name="params_file" default="" description="a parameters YAML (e.g. the package&apos;s config/snake.yaml) for every node"/>
  <arg name="separate" default="false" description="one process per node (debugging); default: servo_driver, kinematics and gait_planner in one process on the events executor, the recorder beside it"/>
  <include file="$(find-pkg-share snake_bringup)/launch/snake.launch.py">
    <arg name="namespace" value="$(var namespace)"/>
    <arg name="board" value="$(var board)"/>
    <arg name="port" value="$(var port)"/>
    <arg name="baud" value="$(var baud)"/>
    <arg name="control" value="$(var control)"/>
    <arg name="cycles" value="$(var cycles)"/>
    <arg name="record" value="$(var record)"/>
    <arg name="bag" value="$(var bag)"/>
    <arg name="params_file" value="$(var params_file)"/>
    <arg name="separate" value="$(var separate)"/>
  </include>
</launch>
