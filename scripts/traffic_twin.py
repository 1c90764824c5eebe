#!/usr/bin/env python3
"""The robot process's ROS traffic with none of its work: the floor under its CPU (a benchmark script).

    scripts/traffic_twin.py [--executor events|python] [--node NAME ...] --ros-args -r __ns:=/twin

Three nodes in one process on the EventsExecutor, as ``scripts/run.sh`` starts the robot
side, that publish and subscribe what servo_driver, kinematics and gait_planner do, at the
rates the default graph runs at (``snake_bag info`` of a ``scripts/run.sh`` bag: joint_states
30 Hz, servo_commands 38 Hz, body_poses, odom and tf 30 Hz, markers 10 Hz, joint_targets
2 Hz, each node's /diagnostics 1 Hz), with messages of the same types and sizes built once
by the nodes' own builders and published as the nodes publish them (the high-rate outputs as
serialised bytes, built once here and not stamped again): no serial port, no move plans, no
world model, no gait. What
this process costs is what any rclpy implementation of the contract pays at these rates;
``scripts/bench_graph.py`` runs it beside the graph, in its own namespace, with a recorder's
floor subscribed to its topics. /diagnostics goes to the namespace's ``diagnostics`` so
that the graph's planner does not read the twin's reports.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Header, UInt8MultiArray
from visualization_msgs.msg import MarkerArray

from snake_kinematics import body, robot_model, ros_output
from snake_msgs_py import cdr, contract, messages, qos
from snake_msgs_py.runtime import spin

POLL_HZ = 30.0                 # servo_driver's poll_rate_hz: a joint_states and a request burst each
COMMANDS_PER_TARGET = 4        # servo_commands per target: 38 Hz with the polls' 30 Hz at 2 Hz targets
STATES_PER_TARGET = 15         # joint_targets at 2 Hz: a gait row every 0.5 s
STATES_PER_MARKERS = 3         # markers at 10 Hz
DIAGNOSTICS_PERIOD_S = 1.0
# A node's report: about the size of each node's own (1.2 kB on average in a run.sh bag).
DIAGNOSTIC_VALUES = 40
TWIN_DIAGNOSTICS = 'diagnostics'
# The body path in markers: what ten cycles lay down at the world model's spacing.
PATH_POINTS = 50


def _diagnostics(node: Node) -> Any:
    """A 1 Hz /diagnostics-like report of one status with DIAGNOSTIC_VALUES values, on the twin's topic."""
    pub = node.create_publisher(DiagnosticArray, TWIN_DIAGNOSTICS, qos.for_topic(contract.DIAGNOSTICS))
    status = DiagnosticStatus(name=f'{node.get_name()}: twin', message='running', hardware_id='twin',
                              values=[KeyValue(key=f'value_{i}', value=str(1000 + i))
                                      for i in range(DIAGNOSTIC_VALUES)])

    def report() -> None:
        pub.publish(DiagnosticArray(header=Header(stamp=node.get_clock().now().to_msg()), status=[status]))
    return node.create_timer(DIAGNOSTICS_PERIOD_S, report)


class TwinDriver(Node):
    """servo_driver's traffic: joint_states and a servo_commands burst per poll, servo_commands per target."""

    def __init__(self) -> None:
        super().__init__('servo_driver')
        names = contract.JOINT_NAMES
        self._state = cdr.write_joint_state(0, 0, names, [0.1] * len(names), [0.0] * len(names))
        self._states = self.create_publisher(JointState, contract.JOINT_STATES, qos.STATES)
        self._commands = self.create_publisher(UInt8MultiArray, contract.SERVO_COMMANDS,
                                               qos.for_topic(contract.SERVO_COMMANDS))
        self._burst = bytes(16)
        self.create_subscription(JointState, contract.JOINT_TARGETS, self._on_target,
                                 qos.for_topic(contract.JOINT_TARGETS))
        self.create_timer(1.0 / POLL_HZ, self._poll)
        self._report = _diagnostics(self)

    def _write(self) -> None:
        now = self.get_clock().now().nanoseconds
        self._commands.publish(messages.servo_commands([self._burst], [(now, now)]))

    def _poll(self) -> None:
        self._write()
        self._states.publish(self._state)

    def _on_target(self, msg: JointState) -> None:
        for _ in range(COMMANDS_PER_TARGET):
            self._write()


class TwinKinematics(Node):
    """kinematics' traffic: body_poses, odom and tf per joint_states, markers at a third of them."""

    def __init__(self) -> None:
        super().__init__('kinematics')
        geometry = body.CrossGeometry()
        theta = [0.3, -0.3, 0.3, -0.3][:contract.NUM_JOINTS]
        self._poses = body.link_poses(theta, geometry.l)
        stamp = self.get_clock().now().to_msg()
        frame, base = 'odom', contract.BASE_FRAME
        self._pose_msg = ros_output.pose_array(stamp, frame, self._poses)
        self._odom_msg = ros_output.odometry(stamp, frame, base, (0.1, 0.0, 0.05), (0.01, 0.0, 0.0),
                                             [1e-4] * 36, [1e-4] * 36)
        gripping = np.zeros((len(self._poses), 2), dtype=bool)
        path = ros_output.PathPoints()
        path.update(np.column_stack([np.linspace(0.0, 0.5, PATH_POINTS), np.zeros(PATH_POINTS)]))
        self._markers_msg = ros_output.markers(stamp, frame, self._poses, geometry, gripping,
                                               path.points)
        self._count = 0
        self._pubs = [self.create_publisher(PoseArray, contract.BODY_POSES, qos.for_topic(contract.BODY_POSES)),
                      self.create_publisher(Odometry, contract.ODOM, qos.for_topic(contract.ODOM))]
        self._markers = self.create_publisher(MarkerArray, contract.MARKERS, qos.for_topic(contract.MARKERS))
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:   # as the kinematics node: no tf2_msgs, no tf
            self._tf = None
        else:
            planar = [(frame, base, 0.1, 0.0, 0.05)] + robot_model.body_transforms(
                (0.1, 0.0, 0.05), self._poses, geometry.l, base)
            self._tf_msg = ros_output.transforms(stamp, planar)
            self._tf = self.create_publisher(TFMessage, contract.TF, qos.TF)
        self.create_subscription(JointState, contract.JOINT_STATES, self._on_state, qos.STATES)
        self._report = _diagnostics(self)

    def _on_state(self, msg: JointState) -> None:
        self._pubs[0].publish(self._pose_msg)
        self._pubs[1].publish(self._odom_msg)
        if self._tf is not None:
            self._tf.publish(self._tf_msg)
        self._count += 1
        if self._count % STATES_PER_MARKERS == 0:
            for marker in self._markers_msg.markers:
                marker.header.stamp = msg.header.stamp
            self._markers.publish(self._markers_msg)


class TwinPlanner(Node):
    """gait_planner's traffic: joint_states and /diagnostics in, a joint_targets per gait row."""

    def __init__(self) -> None:
        super().__init__('gait_planner')
        names = contract.JOINT_NAMES
        self._target = messages.joint_state(self.get_clock().now().to_msg(), names, [0.2] * len(names),
                                            [1.0] * len(names))
        self._targets = self.create_publisher(JointState, contract.JOINT_TARGETS,
                                              qos.for_topic(contract.JOINT_TARGETS))
        self._count = 0
        self.create_subscription(JointState, contract.JOINT_STATES, self._on_state, qos.STATES)
        self.create_subscription(DiagnosticArray, TWIN_DIAGNOSTICS, lambda msg: None,
                                 qos.for_topic(contract.DIAGNOSTICS))
        self._report = _diagnostics(self)

    def _on_state(self, msg: JointState) -> None:
        self._count += 1
        if self._count % STATES_PER_TARGET == 0:
            self._target.header.stamp = msg.header.stamp
            self._targets.publish(self._target)


TWINS = {'servo_driver': TwinDriver, 'kinematics': TwinKinematics, 'gait_planner': TwinPlanner}


def main(args: list[str] | None = None) -> int:
    """Run the twins (all three in one process by default) until SIGINT or SIGTERM."""
    import argparse

    from rclpy.utilities import remove_ros_args
    argv = sys.argv if args is None else args
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--executor', choices=('events', 'python'), default='events',
                        help='the executor (default events, as run.sh)')
    parser.add_argument('--node', action='append', choices=sorted(TWINS),
                        help='run only this twin (repeat for more; default all three, as run.sh)')
    opts = parser.parse_args(remove_ros_args(argv)[1:])
    makers = [TWINS[name] for name in opts.node] if opts.node else list(TWINS.values())
    return spin.run_nodes(makers, argv, lambda nodes: opts.executor)


if __name__ == '__main__':
    sys.exit(main())
