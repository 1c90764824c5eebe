"""The node's output messages: body_poses, odom and markers, through serialization, hold the poses given."""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message

from snake_kinematics import body, ros_output


def _wire(msg, msg_type):
    """msg (a message or its bytes) as a subscriber gets it: deserialized by rclpy."""
    return deserialize_message(msg if isinstance(msg, bytes) else serialize_message(msg), msg_type)


def _yaw(q) -> float:
    return 2.0 * math.atan2(q.z, q.w)


def test_body_poses_decode_to_the_link_poses():
    poses = body.link_poses(np.radians([-3.0, 19.0, -30.0, 38.0]), 0.05, (0.3, -0.1, 2.9))
    msg = _wire(ros_output.pose_array(Time(sec=7, nanosec=8), 'odom', poses), PoseArray)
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
    msg = _wire(data, Odometry)
    assert (msg.header.frame_id, msg.child_frame_id) == ('odom', 'link_1')
    assert (msg.pose.pose.position.x, msg.pose.pose.position.y) == (0.5, -0.25)
    assert math.remainder(_yaw(msg.pose.pose.orientation) + 3.0, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    t = msg.twist.twist
    assert (t.linear.x, t.linear.y, t.linear.z, t.angular.z) == (0.01, -0.002, 0.0, 0.3)
    assert list(msg.pose.covariance) == [0.0] * 36


def test_odometry_carries_both_covariances():
    pose_cov = np.arange(36, dtype=float) * 0.01
    twist_cov = [0.5 * i for i in range(36)]
    data = ros_output.odometry(Time(sec=1, nanosec=2), 'odom', 'base_link', (0.0, 0.0, 0.0),
                               (0.0, 0.0, 0.0), pose_cov, twist_cov)
    msg = _wire(data, Odometry)
    assert msg.child_frame_id == 'base_link'
    assert list(msg.pose.covariance) == pose_cov.tolist()
    assert list(msg.twist.covariance) == twist_cov


def test_markers_decode_to_crosses_tips_grips_and_path():
    from visualization_msgs.msg import Marker, MarkerArray
    geometry = body.CrossGeometry(0.05)
    poses = body.link_poses(np.radians([-45.0, 45.0, -45.0, 45.0]), geometry.l, (0.1, 0.2, 0.3))
    gripping = np.zeros((5, 2), dtype=bool)
    gripping[0, body.RIGHT] = gripping[2, body.RIGHT] = True
    gripping[1, body.LEFT] = True          # a plain link: never drawn as a scale tip
    path = np.array([[0.0, 0.0], [0.01, 0.0], [0.02, 0.001]])
    points = ros_output.PathPoints()
    assert points.update(path)
    data = ros_output.markers(Time(sec=5), 'odom', poses, geometry, gripping, points.points)
    msg = _wire(data, MarkerArray)
    by_ns = {m.ns: m for m in msg.markers}
    assert list(by_ns) == ['crosses', 'scale_tips', 'gripping_tips', 'path']
    for m in msg.markers:
        assert (m.header.frame_id, m.header.stamp.sec, m.pose.orientation.w) == ('odom', 5, 1.0)
    crosses = by_ns['crosses']
    assert crosses.type == Marker.LINE_LIST and len(crosses.points) == 5 * 4
    ends = body.member_ends(poses, geometry.l)
    tips = body.scale_tips(poses, geometry.half_width)
    link3 = [(p.x, p.y) for p in crosses.points[8:12]]
    assert link3 == [tuple(ends[2, 0]), tuple(ends[2, 1]), tuple(tips[2, 0]), tuple(tips[2, 1])]
    grips = [(p.x, p.y) for p in by_ns['gripping_tips'].points]
    assert grips == [tuple(tips[0, body.RIGHT]), tuple(tips[2, body.RIGHT])]
    assert len(by_ns['scale_tips'].points) == 6 - 2
    assert [(p.x, p.y) for p in by_ns['path'].points] == [tuple(p) for p in path]
    assert by_ns['path'].action == Marker.ADD
    # A path of one point cannot be drawn as a strip: the path marker is deleted instead.
    assert points.update(path[:1])
    one = _wire(ros_output.markers(Time(sec=5), 'odom', poses, geometry, gripping, points.points),
                MarkerArray)
    assert one.markers[3].action == Marker.DELETE
    # Without a path (unchanged since it was last sent) the array holds the other three.
    assert [m.ns for m in ros_output.markers(Time(sec=5), 'odom', poses, geometry, gripping,
                                             None).markers] == ['crosses', 'scale_tips', 'gripping_tips']


def test_path_points_are_rebuilt_only_for_a_new_path_array():
    points = ros_output.PathPoints()
    path = np.array([[0.0, 0.0], [0.01, 0.0]])
    assert points.update(path)
    first = points.points
    assert not points.update(path)
    assert points.points is first
    assert points.update(np.vstack([path, [[0.02, 0.0]]]))
    assert [(p.x, p.y) for p in points.points] == [(0.0, 0.0), (0.01, 0.0), (0.02, 0.0)]


def test_reused_markers_equal_fresh_ones():
    """Updating the previous markers in place gives what building new ones gives, whatever changed."""
    from visualization_msgs.msg import MarkerArray
    geometry = body.CrossGeometry(0.05)
    points = ros_output.PathPoints()
    points.update(np.array([[0.0, 0.0], [0.01, 0.0]]))
    previous = None
    for k, (theta, grips, path) in enumerate([
            ([-45.0, 45.0, -45.0, 45.0], [(0, 1)], points.points),
            ([-3.0, 19.0, -30.0, 38.0], [(0, 0), (2, 1), (4, 0)], None),
            ([35.0, -25.0, 13.0, 3.0], [], points.points[:1]),
            ([45.0, -45.0, 45.0, -45.0], [(4, 1)], points.points)]):
        poses = body.link_poses(np.radians(theta), geometry.l, (0.1 * k, -0.2, 0.3 * k))
        gripping = np.zeros((5, 2), dtype=bool)
        for link, side in grips:
            gripping[link, side] = True
        stamp = Time(sec=k, nanosec=k)
        fresh = ros_output.markers(stamp, 'odom', poses, geometry, gripping, path)
        reused = ros_output.markers(stamp, 'odom', poses, geometry, gripping, path, previous)
        if k:
            assert reused is previous
        assert _wire(reused, MarkerArray) == _wire(fresh, MarkerArray)
        previous = reused


@pytest.mark.parametrize('frame', ['', 'o', 'od', 'odo', 'odom', 'snake/odom_frame'])
def test_serialised_outputs_equal_the_message_objects(frame):
    """The bytes read back by rclpy are the messages rclpy would build, for frame names of every alignment."""
    from geometry_msgs.msg import Pose, TransformStamped

    poses = body.link_poses(np.radians([35.0, -25.0, 13.0, 3.0]), 0.05, (0.3, -0.1, 2.9))
    stamp = Time(sec=-3, nanosec=999_999_999)
    expected = PoseArray()
    expected.header.stamp, expected.header.frame_id = stamp, frame
    expected.poses = [Pose() for _ in poses]
    for p, (x, y, yaw) in zip(expected.poses, poses.tolist()):
        p.position.x, p.position.y = x, y
        p.orientation.z, p.orientation.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    assert _wire(ros_output.pose_array(stamp, frame, poses), PoseArray) == expected

    cov = np.arange(36, dtype=float) * 0.5
    odom = Odometry()
    odom.header.stamp, odom.header.frame_id, odom.child_frame_id = stamp, frame, frame + '_child'
    odom.pose.pose.position.x, odom.pose.pose.position.y = 0.5, -0.25
    odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = math.sin(-1.5), math.cos(-1.5)
    odom.twist.twist.linear.x, odom.twist.twist.linear.y, odom.twist.twist.angular.z = 0.01, -0.002, 0.3
    odom.pose.covariance, odom.twist.covariance = cov, 2 * cov
    assert _wire(ros_output.odometry(stamp, frame, frame + '_child', (0.5, -0.25, -3.0),
                                     (0.01, -0.002, 0.3), cov, 2 * cov), Odometry) == odom

    planar = [(frame, 'base_link', 0.1, 0.2, 0.3), ('base_link', frame + 'x', -0.1, 0.0, -2.0)]
    expected_tf = []
    for parent, child, x, y, yaw in planar:
        t = TransformStamped()
        t.header.stamp, t.header.frame_id, t.child_frame_id = stamp, parent, child
        t.transform.translation.x, t.transform.translation.y = x, y
        t.transform.rotation.z, t.transform.rotation.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
        expected_tf.append(t)
    data = ros_output.transforms(stamp, planar)
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:   # the ROS wheels lack tf2_msgs: read the layout with the stack's reader
        assert _read_tf(data) == [(t.header.stamp.sec, t.header.stamp.nanosec, t.header.frame_id,
                                   t.child_frame_id, t.transform.translation.x, t.transform.translation.y,
                                   t.transform.translation.z, t.transform.rotation.x, t.transform.rotation.y,
                                   t.transform.rotation.z, t.transform.rotation.w) for t in expected_tf]
        return
    assert list(_wire(data, TFMessage).transforms) == expected_tf


def _read_tf(data: bytes) -> list[tuple]:
    """tf2_msgs/TFMessage's transforms as (sec, nanosec, frame, child, translation xyz, rotation xyzw)."""
    from snake_msgs_py import cdr
    cursor = cdr.Cursor(data)
    out = []
    for _ in range(cursor.u32()):
        header = cursor.header()
        child = cursor.string()
        out.append((header.stamp.sec, header.stamp.nanosec, header.frame_id, child, *cursor.doubles(7)))
    assert cursor.pos == len(data)
    return out


def test_odometry_refuses_covariances_of_the_wrong_size():
    from snake_kinematics.errors import KinematicsError
    with pytest.raises(KinematicsError, match='35'):
        ros_output.odometry(Time(), 'odom', 'base_link', (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), [0.0] * 35)
