"""Every contract type written to a bag reads back with rosbags and with the mcap library."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Pose, PoseArray, Quaternion, Twist, Vector3
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, MultiArrayDimension, String, UInt8MultiArray
from visualization_msgs.msg import Marker, MarkerArray

from snake_msgs_py import contract
from snake_msgs_py.bag import BagWriter
from snake_msgs_py.bag import schema as S

T0 = 1_765_000_000_000_000_000


def _joint_state(effort: list[float]) -> JointState:
    msg = JointState(name=list(contract.JOINT_NAMES), position=[0.1, -0.2, 0.3, -0.4],
                     velocity=[0.5, 0.6, 0.7, 0.8], effort=effort)
    msg.header.stamp = Time(sec=12, nanosec=345)
    return msg


def _samples() -> dict[str, tuple[str, object]]:
    poses = PoseArray(poses=[Pose(position=Point(x=0.1 * i, y=-0.05 * i, z=0.0),
                                  orientation=Quaternion(z=0.1 * i, w=1.0)) for i in range(5)])
    poses.header.frame_id = contract.ODOM_FRAME
    odom = Odometry(child_frame_id='link_1')
    odom.header.frame_id = contract.ODOM_FRAME
    odom.pose.pose.position.x = 1.25
    odom.pose.covariance = [float(i) for i in range(36)]
    odom.twist.twist.linear.x = 0.03
    marker = Marker(ns='envelope', id=7, type=Marker.LINE_STRIP, action=Marker.ADD,
                    points=[Point(x=1.0), Point(y=2.0)], colors=[ColorRGBA(r=1.0, a=1.0)],
                    text='swept', lifetime=Duration(sec=2), frame_locked=True)
    marker.header.frame_id = contract.ODOM_FRAME
    diag = DiagnosticArray(status=[DiagnosticStatus(
        level=DiagnosticStatus.WARN, name='servo_driver: link', message='late reply',
        hardware_id='sc16a', values=[KeyValue(key='retries', value='3')])])
    commands = UInt8MultiArray(data=bytes([0x80, 0x01, 0x7F, 0xFF]))
    commands.layout.dim = [MultiArrayDimension(label='bytes', size=4, stride=4)]
    return {
        '/snake/joint_targets': ('sensor_msgs/msg/JointState', _joint_state([1.0, 2.0, 3.0, 4.0])),
        '/snake/joint_states': ('sensor_msgs/msg/JointState', _joint_state([])),
        '/snake/servo_commands': ('std_msgs/msg/UInt8MultiArray', commands),
        '/snake/servo_config': ('std_msgs/msg/String', String(data='{"board":"sc16a"}')),
        '/snake/body_poses': ('geometry_msgs/msg/PoseArray', poses),
        '/snake/odom': ('nav_msgs/msg/Odometry', odom),
        '/snake/markers': ('visualization_msgs/msg/MarkerArray', MarkerArray(markers=[marker])),
        '/snake/cmd_vel': ('geometry_msgs/msg/Twist',
                           Twist(linear=Vector3(x=0.02), angular=Vector3(z=-0.1))),
        '/diagnostics': ('diagnostic_msgs/msg/DiagnosticArray', diag),
    }


# Fast CDR leaves alignment padding uninitialised, so two serialisations of one message
# may differ in their padding bytes: compare with the bytes that were written.
WRITTEN: dict[str, list[bytes]] = {}


@pytest.fixture(scope='module')
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp('compat') / 'compat'
    WRITTEN.clear()
    with BagWriter(path, chunk_size=2048) as writer:
        channels = {topic: writer.add_topic(topic, type_name)
                    for topic, (type_name, _) in _samples().items()}
        for i in range(3):
            for topic, (_, msg) in _samples().items():
                data = serialize_message(msg)
                WRITTEN.setdefault(topic, []).append(data)
                writer.write(channels[topic], data, T0 + i * 1000)
    return path


def test_contract_covers_every_type() -> None:
    assert {t for t, _ in _samples().values()} == set(contract.TOPIC_TYPES.values())


def test_rosbags_lists_and_decodes_with_its_own_cdr(bag: Path) -> None:
    samples = _samples()
    with AnyReader([bag]) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == {t: 3 for t in samples}
        for connection in reader.connections:
            assert connection.msgtype == samples[connection.topic][0]
            assert connection.digest == S.type_hash(connection.msgtype)
        decoded: dict[str, list] = {t: [] for t in samples}
        raws: dict[str, list[bytes]] = {t: [] for t in samples}
        for connection, _, raw in reader.messages():
            raws[connection.topic].append(bytes(raw))
            if connection.topic == '/snake/joint_states':
                # Reader quirk (docs/design.md#reader-quirks): Fast CDR pads the empty trailing float64[] with 4 bytes,
                # more than rosbags' decoder accepts. The bytes stay as published.
                with pytest.raises(Exception, match='size mismatch'):
                    reader.deserialize(raw, connection.msgtype)
                continue
            decoded[connection.topic].append(reader.deserialize(raw, connection.msgtype))
    assert raws == WRITTEN
    assert len(decoded['/snake/joint_states']) == 0
    targets = decoded['/snake/joint_targets'][0]
    assert list(targets.name) == list(contract.JOINT_NAMES)
    assert np.allclose(targets.effort, [1.0, 2.0, 3.0, 4.0])
    assert targets.header.stamp.nanosec == 345
    assert bytes(decoded['/snake/servo_commands'][0].data) == bytes([0x80, 0x01, 0x7F, 0xFF])
    assert decoded['/snake/servo_commands'][0].layout.dim[0].label == 'bytes'
    poses = decoded['/snake/body_poses'][0]
    assert poses.header.frame_id == 'odom' and len(poses.poses) == 5
    assert poses.poses[4].position.x == pytest.approx(0.4)
    odom = decoded['/snake/odom'][0]
    assert odom.child_frame_id == 'link_1' and np.allclose(odom.pose.covariance, range(36))
    marker = decoded['/snake/markers'][0].markers[0]
    assert (marker.ns, marker.id, marker.text, marker.frame_locked) == (
        'envelope', 7, 'swept', True)
    assert marker.lifetime.sec == 2 and marker.points[1].y == 2.0
    status = decoded['/diagnostics'][0].status[0]
    assert (status.level, status.values[0].key, status.values[0].value) == (1, 'retries', '3')


def test_mcap_reader_with_crcs_decodes_everything(bag: Path) -> None:
    samples = _samples()
    with open(bag / 'compat_0.mcap', 'rb') as stream:
        reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
        raws: dict[str, list[bytes]] = {t: [] for t in samples}
        for _, channel, message, decoded in reader.iter_decoded_messages():
            raws[channel.topic].append(bytes(message.data))
            original = samples[channel.topic][1]
            if channel.topic == '/snake/joint_states':
                assert list(decoded.effort) == [] and list(decoded.name) == list(
                    contract.JOINT_NAMES)
                assert list(decoded.position) == pytest.approx(list(original.position))
            if channel.topic == '/snake/markers':
                assert decoded.markers[0].text == 'swept'
    assert raws == WRITTEN


def test_schema_of_each_type_is_the_rule(bag: Path) -> None:
    with open(bag / 'compat_0.mcap', 'rb') as stream:
        schemas = make_reader(stream).get_summary().schemas.values()
    assert {s.name for s in schemas} == set(contract.TOPIC_TYPES.values())
    for schema in schemas:
        assert schema.encoding == 'ros2msg'
        assert schema.data == S.full_text(schema.name).data
        # The root part is the type's own .msg file, unchanged.
        assert S.split_full_text(schema.data.decode())[0].text == S.definition_path(
            schema.name).read_text()
