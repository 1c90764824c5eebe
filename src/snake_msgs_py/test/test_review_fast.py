"""The review's fast CDR readers give the same fields as rclpy on the same bytes."""

from __future__ import annotations

from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, Pose, PoseArray
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, MultiArrayDimension, UInt8MultiArray
from visualization_msgs.msg import Marker, MarkerArray, UVCoordinate

from snake_msgs_py.bag import BagReader, BagWriter, Schema
from snake_msgs_py.bag.schema import full_text
from snake_msgs_py.review import fast


def _header(msg, frame: str = 'odom') -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_765_000_123, 456_789
    msg.header.frame_id = frame


def test_pose_array_and_odometry() -> None:
    msg = PoseArray()
    _header(msg)
    for k in range(3):
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = k + 0.5, -float(k), 0.25
        pose.orientation.z, pose.orientation.w = 0.6, 0.8
        msg.poses.append(pose)
    got = fast.pose_array(serialize_message(msg))
    assert got.header.frame_id == 'odom' and len(got.poses) == 3
    assert [(p.position.x, p.position.y, p.position.z, p.orientation.z, p.orientation.w)
            for p in got.poses] == [(k + 0.5, -float(k), 0.25, 0.6, 0.8) for k in range(3)]
    odom = Odometry(child_frame_id='link_0')
    _header(odom)
    odom.pose.pose.position.x, odom.pose.pose.orientation.w = 1.5, 1.0
    odom.pose.covariance = [float(i) for i in range(36)]
    odom.twist.twist.linear.x, odom.twist.twist.angular.z = 0.2, -0.3
    odom.twist.covariance = [float(-i) for i in range(36)]
    got = fast.odometry(serialize_message(odom))
    assert got.child_frame_id == 'link_0' and got.pose.pose.position.x == 1.5
    assert got.pose.pose.orientation.w == 1.0
    assert (got.twist.twist.linear.x, got.twist.twist.angular.z) == (0.2, -0.3)


def test_bytes_and_markers() -> None:
    msg = UInt8MultiArray(data=bytes([0x40, 0x41, 0x7f]))
    msg.layout.dim = [MultiArrayDimension(label='x', size=3, stride=3)]
    msg.layout.data_offset = 1
    decoded = fast.uint8_multi_array(serialize_message(msg))
    assert decoded.data == bytes([0x40, 0x41, 0x7f])
    assert [(d.label, d.size, d.stride) for d in decoded.layout.dim] == [('x', 3, 3)]
    assert decoded.layout.data_offset == 1
    markers = MarkerArray()
    for k in range(3):
        m = Marker(ns=f'ns{k}', id=k, type=k + 4, action=k % 2, text=f'text {k}',
                   texture_resource='tex', mesh_resource='mesh', frame_locked=True,
                   mesh_use_embedded_materials=bool(k))
        _header(m)
        m.points = [Point(x=float(i)) for i in range(k * 5)]
        m.colors = [ColorRGBA(r=1.0)] * k
        m.texture.format = 'png'
        m.texture.data = bytes(range(k * 3))
        m.uv_coordinates = [UVCoordinate(u=0.5, v=0.5)] * (k + 1)
        m.mesh_file.filename = 'f.stl'
        m.mesh_file.data = bytes(7 * k)
        markers.markers.append(m)
    got = fast.marker_array(serialize_message(markers))
    assert [(m.ns, m.id, m.type, m.action, len(m.points), m.text) for m in got.markers] == [
        (f'ns{k}', k, k + 4, k % 2, k * 5, f'text {k}') for k in range(3)]


def _bag(path: Path, schema: Schema | None) -> BagReader:
    with BagWriter(path) as writer:
        ch = writer.add_topic('/js', 'sensor_msgs/msg/JointState', schema=schema)
        writer.write(ch, serialize_message(JointState(name=['a'], position=[1.0])), 1)
        dch = writer.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
        writer.write(dch, serialize_message(DiagnosticArray()), 2)
    return BagReader(path)


def test_used_only_for_the_installed_definition(tmp_path: Path) -> None:
    reader = _bag(tmp_path / 'same', None)
    assert fast.review_decoder(reader, '/js') is fast.joint_state
    assert reader.decoder_names['/js'] == 'snake_msgs_py fast CDR'
    assert fast.review_decoder(reader, '/diagnostics') is reader.decoder_for('/diagnostics')
    # Another version of the type (an extra comment is enough): the full decoder.
    other = full_text('sensor_msgs/msg/JointState')
    changed = Schema(other.name, other.encoding, '# another version\n' + other.text)
    reader = _bag(tmp_path / 'other', changed)
    decoder = fast.review_decoder(reader, '/js')
    assert decoder is not fast.joint_state and reader.decoder_names['/js'] == 'mcap_ros2'
    msg = decoder(next(reader.messages()).data)
    assert list(msg.position) == [1.0]


@pytest.mark.parametrize('cut', [3, 20, 60])
def test_truncated_bytes_raise_bag_errors(cut: int) -> None:
    # The review reports a broken message as a bag problem (snake_bag exits 2).
    from snake_msgs_py.errors import BagError
    msg = Odometry(child_frame_id='base_link')
    with pytest.raises(BagError):
        fast.odometry(serialize_message(msg)[:cut])
