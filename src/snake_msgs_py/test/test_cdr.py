"""The hand-written CDR of PoseArray and Odometry is what rclpy serializes.

Same length, same layout (rclpy reads it back to an equal message); only the padding bytes
may differ: rclpy leaves them as whatever was in its buffer, ours are zero.
"""

import math

import pytest
from geometry_msgs.msg import Pose, PoseArray
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message

from snake_msgs_py import cdr
from snake_msgs_py.errors import ContractError

# Frame names of every length mod 8, so the alignment before the doubles takes every padding.
FRAMES = ['', 'o', 'od', 'odo', 'odom', 'world', 'snake1', 'map_link', 'snake/link_10']


def assert_same_message(ours: bytes, ref) -> None:
    """ours has the length of rclpy's serialization of ref and decodes to what that decodes to.

    (Decoded, not ref itself: float32 fields come back rounded from the Python floats.)
    """
    theirs = serialize_message(ref)
    assert len(ours) == len(theirs)
    assert deserialize_message(ours, type(ref)) == deserialize_message(theirs, type(ref))


def _pose(k: int) -> tuple[float, ...]:
    yaw = 0.37 * k - 1.0
    return (0.1 * k, -0.2 * k, 0.0, 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


def _reference_pose_array(sec, nanosec, frame, poses) -> PoseArray:
    msg = PoseArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.header.frame_id = frame
    for x, y, z, qx, qy, qz, qw in poses:
        p = Pose()
        p.position.x, p.position.y, p.position.z = x, y, z
        p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = qx, qy, qz, qw
        msg.poses.append(p)
    return msg


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('count', [0, 1, 5, 51])
def test_pose_array_matches_rclpy(frame, count):
    poses = [_pose(k) for k in range(count)]
    for sec, nanosec in [(0, 0), (1797274239, 539474806), (-5, 999_999_999)]:
        ref = _reference_pose_array(sec, nanosec, frame, poses)
        assert_same_message(cdr.pose_array(sec, nanosec, frame, poses), ref)


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('child', ['', 'link_1', 'base_link', 'snake2/base_link'])
def test_odometry_matches_rclpy(frame, child):
    pose, twist = _pose(3), (0.01, -0.02, 0.0, 0.0, 0.0, 0.3)
    pose_cov = [0.001 * i for i in range(36)]
    twist_cov = [-0.5 * i for i in range(36)]
    ref = Odometry()
    ref.header.stamp.sec, ref.header.stamp.nanosec = 12, 34
    ref.header.frame_id, ref.child_frame_id = frame, child
    p = ref.pose.pose
    p.position.x, p.position.y, p.position.z = pose[:3]
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = pose[3:]
    t = ref.twist.twist
    t.linear.x, t.linear.y, t.linear.z = twist[:3]
    t.angular.x, t.angular.y, t.angular.z = twist[3:]
    ref.pose.covariance = pose_cov
    ref.twist.covariance = twist_cov
    assert_same_message(cdr.odometry(12, 34, frame, child, pose, twist, pose_cov, twist_cov), ref)
    # Zero covariances by default, as an Odometry() has.
    ref.pose.covariance = [0.0] * 36
    ref.twist.covariance = [0.0] * 36
    assert_same_message(cdr.odometry(12, 34, frame, child, pose, twist), ref)


def test_utf8_frame_names_count_bytes_not_characters():
    frame = 'glied_ü'
    assert_same_message(cdr.pose_array(1, 2, frame, [_pose(1)]),
                        _reference_pose_array(1, 2, frame, [_pose(1)]))


def test_padding_is_zero_so_equal_messages_give_equal_bytes():
    # After the encapsulation header: stamp (8 bytes), length (4), 'odom' + NUL (5), then
    # three padding bytes to align the pose count.
    data = cdr.pose_array(0, 0, 'odom', [_pose(1)])
    assert data[4 + 8 + 4 + 5:4 + 8 + 4 + 8] == b'\x00\x00\x00'
    assert data == cdr.pose_array(0, 0, 'odom', [_pose(1)])


@pytest.mark.parametrize('call, match', [
    (lambda: cdr.pose_array(1, 2, 'odom', [(0.0,) * 6]), 'expected 7 per pose'),
    (lambda: cdr.odometry(1, 2, 'odom', 'l', (0.0,) * 7, (0.0,) * 5), 'expected 7 and 6'),
    (lambda: cdr.odometry(1, 2, 'odom', 'l', (0.0,) * 7, (0.0,) * 6, (0.0,) * 35), 'expected 36'),
    (lambda: cdr.pose_array(2 ** 31, 0, 'odom', []), 'int32 value'),
    (lambda: cdr.pose_array(0, -1, 'odom', []), 'uint32 value'),
])
def test_bad_fields_raise_a_contract_error_naming_them(call, match):
    with pytest.raises(ContractError, match=match):
        call()


def _reference_markers(sec, nanosec, frame, specs):
    from builtin_interfaces.msg import Duration
    from geometry_msgs.msg import Point
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker, MarkerArray
    out = MarkerArray()
    for spec in specs:
        m = Marker()
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
        m.header.frame_id = frame
        m.ns, m.id, m.type, m.action = spec.ns, spec.id, spec.type, spec.action
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = spec.scale
        m.color = ColorRGBA(r=spec.color[0], g=spec.color[1], b=spec.color[2], a=spec.color[3])
        m.lifetime = Duration()
        m.points = [Point(x=spec.xyz[i], y=spec.xyz[i + 1], z=spec.xyz[i + 2])
                    for i in range(0, len(spec.xyz), 3)]
        out.markers.append(m)
    return out


@pytest.mark.parametrize('frame', FRAMES)
def test_marker_array_matches_rclpy(frame):
    specs = [
        cdr.PointsMarker('crosses', 5, 0.005, (0.2, 0.4, 0.9, 1.0),
                         [0.01 * i for i in range(3 * 20)]),
        cdr.PointsMarker('scale_tips', 7, 0.0125, (0.6, 0.6, 0.6, 1.0), [1.5, -2.0, 0.0], id=3),
        cdr.PointsMarker('gripping_tips', 7, 0.02, (0.9, 0.1, 0.1, 1.0), []),
        cdr.PointsMarker('p', 4, 0.0025, (0.1, 0.7, 0.2, 0.5), [], action=2),
    ]
    for count in (0, 1, 4):
        ref = _reference_markers(3, 4, frame, specs[:count])
        assert_same_message(cdr.marker_array(3, 4, frame, specs[:count]), ref)


def test_a_marker_with_a_partial_point_is_refused():
    with pytest.raises(ContractError, match='expected x, y, z per point'):
        cdr.marker_array(0, 0, 'odom', [cdr.PointsMarker('m', 4, 0.1, (1, 1, 1, 1), [0.0, 1.0])])


def test_marker_points_as_an_array_encode_like_the_flat_list():
    import numpy as np
    xyz = [0.5 * i for i in range(3 * 7)]
    flat = cdr.marker_array(1, 2, 'odom', [cdr.PointsMarker('m', 4, 0.1, (1, 1, 1, 1), xyz)])
    array = cdr.marker_array(1, 2, 'odom', [cdr.PointsMarker('m', 4, 0.1, (1, 1, 1, 1),
                                                             np.array(xyz).reshape(7, 3))])
    assert flat == array
