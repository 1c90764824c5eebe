"""Launch the snake graph: the nodes scripts/run.sh starts, with the parameters it passes them.

    ros2 launch snake_bringup snake.launch.py [namespace:=/snake] [board:=sc16a|dynamixel]
        [port:=/dev/ttyUSB0] [baud:=9600] [control:=table|cmd_vel] [cycles:=0]
        [record:=true] [bag:=DIR] [params_file:=FILE] [separate:=false]

With ``port`` empty the board simulator (board_sim, or dxl_sim for dynamixel) is started, and
the driver (or the container) once the simulator has printed its pseudo-terminal (its one
line on stdout). The planner starts held; ``snake_bringup --attach`` (the bring-up behind
scripts/run.sh) waits until the graph says it is ready (the recorder's /diagnostics report
every topic the run needs, or without a recorder the driver's), starts the gait with
gait/start, and with ``cycles`` > 0 exits when the planner's /diagnostics say it is done,
which ends the launch; the recorder finalises the bag on the way out. With control:=cmd_vel
nothing is started for the planner: cmd_vel drives it. Includeable: every argument has a
default.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, EmitEvent, ExecuteProcess, LogInfo,
                            OpaqueFunction, RegisterEventHandler)
from launch.event_handlers import OnProcessExit, OnProcessIO
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import ExecutableInPackage

from snake_bringup import params_file

ARGUMENTS = {
    'namespace': ('/snake', 'ROS namespace of the graph'),
    'board': ('sc16a', 'servo board: sc16a (Cytron SC16A) or dynamixel (ROBOTIS X series)'),
    'port': ('', 'serial device of a real board; empty: start the simulator'),
    'baud': ('', 'serial baud rate; empty: 9600 for sc16a, 57600 for dynamixel'),
    'control': ('table', 'who drives the planner: table (the gait) or cmd_vel'),
    'cycles': ('0', 'gait cycles to run, then end the launch (0: until Ctrl-C)'),
    'record': ('true', 'record a bag (the recorder node)'),
    'bag': ('', 'bag directory to create; empty: bags/snake_<date>_<time> in the working directory'),
    'params_file': ('', 'a parameters YAML (e.g. the package\'s config/snake.yaml) for every node'),
    'separate': ('false', 'one process per node (debugging); default: servo_driver, kinematics and'
                          ' gait_planner in one process on the events executor, the recorder beside it'),
}


def _flag(context, name: str) -> bool:
    value = LaunchConfiguration(name).perform(context).strip().lower()
    if value not in ('true', 'false', '1', '0'):
        raise ValueError(f'launch argument {name} = {value!r}; expected true or false')
    return value in ('true', '1')


def _graph(context, *_args, **_kwargs):
    arg = {name: LaunchConfiguration(name).perform(context).strip() for name in ARGUMENTS}
    ns = '/' + arg['namespace'].strip('/') if arg['namespace'].strip('/') else '/'
    board = arg['board']
    if board not in ('sc16a', 'dynamixel'):
        raise ValueError(f'launch argument board = {board!r}; expected sc16a or dynamixel')
    if arg['control'] not in ('table', 'cmd_vel'):
        raise ValueError(f'launch argument control = {arg["control"]!r}; expected table or cmd_vel')
    baud = arg['baud'] or ('57600' if board == 'dynamixel' else '9600')
    if not baud.isdigit() or not arg['cycles'].isdigit():
        raise ValueError(f'launch arguments baud = {baud!r}, cycles = {arg["cycles"]!r}; expected whole numbers')
    record, composed = _flag(context, 'record'), not _flag(context, 'separate')
    cycles = int(arg['cycles'])
    bag = arg['bag'] or os.path.join(os.getcwd(), 'bags', time.strftime('snake_%Y%m%d_%H%M%S'))
    bag = os.path.abspath(bag)
    files = [arg['params_file']] if arg['params_file'] else []

    def params(**values):
        return [*files, values] if values else files

    driver_params = ({'board': 'dynamixel', 'dynamixel.baudrate': int(baud)} if board == 'dynamixel'
                     else {'sc16a.baudrate': int(baud)})
    # Held until snake_bringup --attach starts the gait; the first row waits for the driver
    # (and the recorder) to take joint_targets, so the bag holds the whole gait.
    planner_params = {'cycles': cycles, 'autostart': False,
                      'min_subscribers': 2 if record else 1}
    if arg['control'] == 'cmd_vel':
        planner_params['control'] = 'cmd_vel'
    actions = [LogInfo(msg=f'snake graph under {ns}: board {board} at {baud} baud on '
                           f'{arg["port"] or "the simulator"}' + (f', bag {bag}' if record else ''))]
    started = set()

    def once(name, make):
        """Start ``make()``'s actions the first time this is asked for ``name``."""
        if name in started:
            return None
        started.add(name)
        return make()

    def robot(port):
        """The robot-side nodes for a serial device: separate processes, or one container."""
        if composed:
            classes = ['snake_servo_driver.node:ServoDriverNode', 'snake_kinematics.node:KinematicsNode',
                       'snake_gait.node:GaitPlannerNode']
            # Per node, from a file: in one process a parameter given to the container reaches
            # every node that declares it (the planner and the driver both have autostart).
            sections = {'servo_driver': {'port': port, **driver_params}, 'gait_planner': planner_params}
            per_node = params_file.write(Path(tempfile.mkdtemp(prefix='snake_launch_')) / 'params.yaml',
                                         sections)
            # No node name: a __node remap would rename every node in the container.
            container = Node(package='snake_msgs_py', executable='snake_container', namespace=ns,
                             arguments=classes,
                             parameters=[*files, str(per_node), {'executor': 'events'}],
                             output='screen')
            return [container, RegisterEventHandler(OnProcessExit(
                target_action=container, on_exit=[EmitEvent(event=Shutdown(reason='snake_container exited'))]))]
        return [Node(package='snake_servo_driver', executable='servo_driver', namespace=ns,
                     parameters=params(port=port, **driver_params), output='screen')]

    if not composed:
        actions.append(Node(package='snake_kinematics', executable='kinematics', namespace=ns,
                            parameters=params(), output='screen'))
        actions.append(Node(package='snake_gait', executable='gait_planner', namespace=ns,
                            parameters=params(**planner_params), output='screen'))
    if record:
        # Beside the robot process in either layout: the bag's disk and compression work
        # never delays the control loop, and the recorder outlives a crash to finish the bag.
        actions.append(Node(package='snake_msgs_py', executable='recorder', namespace=ns,
                            parameters=params(output=bag), output='screen'))
    if arg['control'] == 'table':
        # Readiness from the graph, gait/start, and the end: the bring-up's own code.
        starter = ExecuteProcess(
            cmd=[ExecutableInPackage('snake_bringup', 'snake_bringup'), '--attach', '--ns', ns,
                 *([] if record else ['--no-record'])],
            name='snake_bringup', output='screen')
        actions.append(starter)
        if cycles > 0:
            actions.append(RegisterEventHandler(OnProcessExit(
                target_action=starter, on_exit=[EmitEvent(event=Shutdown(reason='gait done'))])))

    if arg['port']:
        actions += robot(arg['port'])
    else:
        sim = 'dxl_sim' if board == 'dynamixel' else 'board_sim'
        cmd = [ExecutableInPackage(sim, 'snake_servo_driver'), '--baud', baud]
        if board == 'dynamixel':
            cmd += ['--ids', '1,2,3,4']
        simulator = ExecuteProcess(cmd=cmd, name=sim, output='screen')
        lines = []

        def on_sim_output(event):
            # Its first line on stdout is the pseudo-terminal the driver opens.
            lines.append(event.text.decode(errors='replace'))
            path = ''.join(lines).partition('\n')[0].strip()
            if '\n' in ''.join(lines) and path.startswith('/'):
                return once('robot', lambda: robot(path))
            return None
        actions += [simulator, RegisterEventHandler(OnProcessIO(target_action=simulator,
                                                                on_stdout=on_sim_output))]
    return actions


def generate_launch_description() -> LaunchDescription:
    """The launch description: the arguments, then the graph built from their values."""
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, (default, text) in ARGUMENTS.items()] + [OpaqueFunction(function=_graph)])
