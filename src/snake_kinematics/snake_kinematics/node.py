"""The kinematics node: joint_states in, body_poses (and /diagnostics) out. A thin adapter."""

from __future__ import annotations

import math
from typing import Sequence

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Pose, PoseArray
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from snake_msgs_py import contract, diagnostics, messages, qos, spin
from snake_msgs_py.errors import ContractError
from snake_kinematics import body

# Measured joints may sit a little past eq. 12 (servo overshoot, calibration rounding):
# accept them up to this margin, reject anything further as a bad message.
DEFAULT_LIMIT_MARGIN_RAD = math.radians(5.0)


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` rad about z."""
    return (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


def fill_pose(pose: Pose, x: float, y: float, yaw: float) -> Pose:
    """Write a planar pose (m, m, rad) into a geometry_msgs/Pose."""
    pose.position.x = float(x)
    pose.position.y = float(y)
    pose.position.z = 0.0
    qx, qy, qz, qw = yaw_to_quaternion(float(yaw))
    pose.orientation.x, pose.orientation.y = qx, qy
    pose.orientation.z, pose.orientation.w = qz, qw
    return pose


class KinematicsNode(Node):
    """Computes the body shape from measured joint angles and publishes the link poses."""

    def __init__(self) -> None:
        super().__init__('kinematics')
        self.declare_parameter('l', body.DEFAULT_HALF_LENGTH_M, ParameterDescriptor(
            description='Link half-length l in m: half the centre member and the transverse '
                        'half-length of each cross (r = sqrt(2)*l)',
            floating_point_range=[FloatingPointRange(from_value=1e-3, to_value=10.0)]))
        self.declare_parameter('joint_count', contract.NUM_JOINTS, ParameterDescriptor(
            description='Number of joints (links = joints + 1); names joint_1..joint_N',
            read_only=True, integer_range=[IntegerRange(from_value=1, to_value=64, step=1)]))
        self.declare_parameter(
            'joint_limit_rad', contract.JOINT_LIMIT_RAD + DEFAULT_LIMIT_MARGIN_RAD,
            ParameterDescriptor(
                description='Largest |joint angle| in rad accepted from joint_states '
                            '(eq. 12 limit plus a margin for measurement); beyond it a message '
                            'is rejected',
                floating_point_range=[FloatingPointRange(from_value=0.01, to_value=math.pi)]))
        self.declare_parameter('diagnostics_period_s', 1.0, ParameterDescriptor(
            description='Period of the /diagnostics report in s', read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.05, to_value=60.0)]))
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._joint_names = contract.joint_names(
            self.get_parameter('joint_count').get_parameter_value().integer_value)
        self._l = self.get_parameter('l').get_parameter_value().double_value
        self._limit = self.get_parameter('joint_limit_rad').get_parameter_value().double_value

        self._received = 0
        self._published = 0
        self._rejected = 0
        self._rejected_since_report = 0
        self._last_error = ''

        self._poses_pub = self.create_publisher(PoseArray, contract.BODY_POSES,
                                                qos.for_topic(contract.BODY_POSES))
        self._diag_pub = self.create_publisher(
            DiagnosticArray, contract.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.create_subscription(JointState, contract.JOINT_STATES, self._on_joint_state,
                                 qos.for_topic(contract.JOINT_STATES))
        period = self.get_parameter('diagnostics_period_s').get_parameter_value().double_value
        self.create_timer(period, self._report)
        self.get_logger().info(
            f'kinematics: {len(self._joint_names)} joints, l = {self._l:.4f} m, '
            f'joint limit ±{math.degrees(self._limit):.1f}°')

    def _on_set_parameters(self, params: Sequence[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name in ('l', 'joint_limit_rad'):
                value = p.value
                if not isinstance(value, float) or not math.isfinite(value) or value <= 0.0:
                    return SetParametersResult(
                        successful=False,
                        reason=f'{p.name} = {value!r}; expected a finite float > 0')
        for p in params:
            if p.name == 'l':
                self._l = float(p.value)
            elif p.name == 'joint_limit_rad':
                self._limit = float(p.value)
        return SetParametersResult(successful=True)

    def _on_joint_state(self, msg: JointState) -> None:
        self._received += 1
        try:
            joints = messages.read_joint_state(msg, self._joint_names, limit_rad=self._limit)
        except ContractError as err:
            self._rejected += 1
            self._rejected_since_report += 1
            self._last_error = str(err)
            self.get_logger().warn(f'ignoring joint_states: {err}', throttle_duration_sec=1.0)
            return
        poses = body.link_poses(joints.positions, self._l)
        out = PoseArray()
        stamp = msg.header.stamp
        out.header.stamp = (stamp if (stamp.sec or stamp.nanosec)
                            else self.get_clock().now().to_msg())
        out.header.frame_id = contract.ODOM_FRAME
        out.poses = [fill_pose(Pose(), x, y, yaw) for x, y, yaw in poses]
        self._poses_pub.publish(out)
        self._published += 1

    def _report(self) -> None:
        if self._rejected_since_report:
            level, text = diagnostics.WARN, f'rejected {self._rejected_since_report} joint_states: {self._last_error}'
        elif self._received == 0:
            level, text = diagnostics.WARN, 'no joint_states received yet'
        else:
            level, text = diagnostics.OK, 'computing body poses'
        self._rejected_since_report = 0
        status = diagnostics.status(
            f'{self.get_name()}: kinematics', level, text, hardware_id='snake_kinematics',
            values={'received': self._received, 'published': self._published,
                    'rejected': self._rejected, 'last_error': self._last_error,
                    'l_m': self._l, 'joint_count': len(self._joint_names)})
        self._diag_pub.publish(diagnostics.array(self.get_clock().now().to_msg(), [status]))


def main(args: list[str] | None = None) -> None:
    """Run the kinematics node until Ctrl-C / SIGTERM."""
    spin.run(KinematicsNode, args)


if __name__ == '__main__':
    main()
