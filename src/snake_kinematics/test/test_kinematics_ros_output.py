"""The node's output messages: serialized body_poses and odom decode to the poses given."""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message

from snake_kinematics import body, ros_output


def _yaw(q) -> float:
    return 2.0 * math.atan2(q.z, q.w)


def test_body_poses_decode_to_the_link_poses():
    poses = body.link_poses(np.radians([-3.0, 19.0, -30.0, 38.0]), 0.05, (0.3, -0.1, 2.9))
    msg = deserialize_message(ros_output.pose_array(Time(sec=7, nanosec=8), 'odom', poses), PoseArray)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (7, 8, 'odom')
    assert len(msg.poses) == 5
    for p, (x, y, yaw) in zip(msg.poses, poses):
        assert (p.position.x, p.position.y, p.position.z) == (x, y, 0.0)
        assert p.orientation.x == p.orientation.y == 0.0
        assert math.hypot(p.orientation.z, p.orientation.w) == pytest.approx(1.0)
        assert math.remainder(_yaw(p.orientation) - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_odometry_decodes_to_pose_and_twist():
    data = ros_output.odometry(Time(sec=1, nanosec=2), 'odom', 'link_1', (0.5, -0.25, -3.0),
                               (0.01, -0.002, 0.3))
    msg = deserialize_message(data, Odometry)
    assert (msg.header.frame_id, msg.child_frame_id) == ('odom', 'link_1')
    assert (msg.pose.pose.position.x, msg.pose.pose.position.y) == (0.5, -0.25)
    assert math.remainder(_yaw(msg.pose.pose.orientation) + 3.0, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    t = msg.twist.twist
    assert (t.linear.x, t.linear.y, t.linear.z, t.angular.z) == (0.01, -0.002, 0.0, 0.3)
    assert list(msg.pose.covariance) == [0.0] * 36
