"""The bag writer: rosbag2 layout, read back by rosbags, the mcap reader and our reader."""

from __future__ import annotations

import errno
import io
import shutil
from pathlib import Path

import pytest
import yaml
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, PoseArray
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from std_msgs.msg import UInt8MultiArray

from snake_msgs_py import messages
from snake_msgs_py.bag import BagReader, BagWriter, QosProfile
from snake_msgs_py.bag import schema as S
from snake_msgs_py.errors import BagError

T0 = 1_765_000_000_000_000_000
QOS_KEYS = ['history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions']


def _joint_state(i: int):
    return messages.joint_state(Time(sec=i, nanosec=7), ['joint_1', 'joint_2'],
                                [0.01 * i, -0.02 * i], [0.5, 0.25])


def _write_sample(bag_dir: Path, n: int = 40) -> dict[str, list[bytes]]:
    sent: dict[str, list[bytes]] = {'/snake/joint_states': [], '/snake/servo_commands': [],
                                    '/snake/body_poses': []}
    with BagWriter(bag_dir, chunk_size=4096) as writer:
        js = writer.add_topic('/snake/joint_states', 'sensor_msgs/msg/JointState',
                              [QosProfile(depth=10)])
        sc = writer.add_topic('/snake/servo_commands', 'std_msgs/msg/UInt8MultiArray',
                              [QosProfile(depth=5, reliability='best_effort')])
        bp = writer.add_topic('/snake/body_poses', 'geometry_msgs/msg/PoseArray', [])
        for i in range(n):
            data = serialize_message(_joint_state(i))
            writer.write(js, data, T0 + i * 1_000_000, T0 + i * 1_000_000 - 1000, i)
            sent['/snake/joint_states'].append(data)
            if i % 4 == 0:
                data = serialize_message(UInt8MultiArray(data=bytes([0x80, i, 0x7F])))
                writer.write(sc, data, T0 + i * 1_000_000 + 10)
                sent['/snake/servo_commands'].append(data)
            if i % 10 == 0:
                msg = PoseArray(poses=[Pose() for _ in range(5)])
                msg.header.frame_id = 'odom'
                data = serialize_message(msg)
                writer.write(bp, data, T0 + i * 1_000_000 + 20)
                sent['/snake/body_poses'].append(data)
    return sent


def test_layout_and_metadata_yaml(tmp_path: Path) -> None:
    bag = tmp_path / 'run_a'
    _write_sample(bag)
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'run_a_0.mcap']
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['run_a_0.mcap']
    assert info['message_count'] == 40 + 10 + 4
    assert info['files'][0]['message_count'] == 54
    assert info['duration']['nanoseconds'] == 39 * 1_000_000
    assert info['starting_time']['nanoseconds_since_epoch'] == T0
    assert 'ros_distro' in info and 'custom_data' in info
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    js = topics['/snake/joint_states']
    assert js['message_count'] == 40
    assert js['topic_metadata']['type'] == 'sensor_msgs/msg/JointState'
    assert js['topic_metadata']['serialization_format'] == 'cdr'
    assert js['topic_metadata']['type_description_hash'] == S.type_hash(
        'sensor_msgs/msg/JointState')
    profiles = js['topic_metadata']['offered_qos_profiles']
    assert isinstance(profiles, list) and list(profiles[0]) == QOS_KEYS
    assert profiles[0]['deadline'] == {'sec': 0, 'nsec': 0}
    assert topics['/snake/servo_commands']['topic_metadata']['offered_qos_profiles'][0][
        'reliability'] == 'best_effort'


def test_mcap_records_with_crc_checks(tmp_path: Path) -> None:
    bag = tmp_path / 'run_b'
    sent = _write_sample(bag)
    with open(bag / 'run_b_0.mcap', 'rb') as stream:
        reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {'sensor_msgs/msg/JointState', 'std_msgs/msg/UInt8MultiArray',
                                'geometry_msgs/msg/PoseArray'}
        for name, schema in schemas.items():
            assert schema.encoding == 'ros2msg'
            assert schema.data == S.full_text(name).data
        for channel in summary.channels.values():
            assert channel.message_encoding == 'cdr'
            assert set(channel.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        qos_text = {c.topic: c.metadata['offered_qos_profiles'] for c in summary.channels.values()}
        assert yaml.safe_load(qos_text['/snake/joint_states'])[0]['history'] == 'keep_last'
        assert qos_text['/snake/body_poses'] == '[]'
        assert summary.statistics.message_count == 54
        assert summary.statistics.chunk_count == len(summary.chunk_indexes) > 1
        assert all(ci.message_index_length > 0 for ci in summary.chunk_indexes)
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        stored = yaml.safe_load(metadata['rosbag2']['serialized_metadata'])
        assert stored['version'] == 9 and stored['message_count'] == 54
        got: dict[str, list[bytes]] = {k: [] for k in sent}
        last = 0
        for _, channel, message in reader.iter_messages(log_time_order=False):
            assert message.log_time >= last
            last = message.log_time
            got[channel.topic].append(bytes(message.data))
        assert got == sent
        decoded = [m for _, _, _, m in reader.iter_decoded_messages(
            topics=['/snake/joint_states'])]
        assert list(decoded[3].name) == ['joint_1', 'joint_2']
        assert list(decoded[3].position) == pytest.approx([0.03, -0.06])


def test_rosbags_opens_and_lists(tmp_path: Path) -> None:
    bag = tmp_path / 'run_c'
    sent = _write_sample(bag)
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == {k: len(v) for k, v in sent.items()}
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types['/snake/servo_commands'] == 'std_msgs/msg/UInt8MultiArray'
        got = {k: [] for k in sent}
        for connection, _, raw in reader.messages():
            got[connection.topic].append(bytes(raw))
        assert got == sent
        # No Fast CDR padding quirk here (no empty float64[] at the end): rosbags decodes.
        servo = [c for c in reader.connections if c.topic == '/snake/servo_commands'][0]
        _, _, raw = next(reader.messages([servo]))
        assert bytes(reader.deserialize(raw, servo.msgtype).data) == bytes([0x80, 0, 0x7F])


def test_our_reader_decodes_everything(tmp_path: Path) -> None:
    bag = tmp_path / 'run_d'
    sent = _write_sample(bag)
    reader = BagReader(bag)
    assert reader.finished and not reader.truncated
    assert {t.name: t.message_count for t in reader.topics.values()} == {
        k: len(v) for k, v in sent.items()}
    assert reader.duration_ns == 39 * 1_000_000
    decoded = list(reader.decoded(['/snake/joint_states']))
    assert [m.sequence for m, _ in decoded] == list(range(40))
    assert decoded[0][0].publish_time_ns == T0 - 1000
    assert decoded[5][1].header.stamp.sec == 5
    assert reader.topics['/snake/joint_states'].offered_qos_profiles == [QosProfile(depth=10)]


def test_refuses_to_overwrite(tmp_path: Path) -> None:
    bag = tmp_path / 'run_e'
    _write_sample(bag, n=2)
    before = (bag / 'run_e_0.mcap').read_bytes()
    with pytest.raises(BagError, match='already exists'):
        BagWriter(bag)
    assert (bag / 'run_e_0.mcap').read_bytes() == before
    (tmp_path / 'empty').mkdir()
    BagWriter(tmp_path / 'empty').close()  # an empty directory is fine
    assert (tmp_path / 'empty' / 'empty_0.mcap').exists()


def test_unusable_directory_is_a_clear_error(tmp_path: Path) -> None:
    (tmp_path / 'a_file').write_text('x')
    with pytest.raises(BagError, match='a_file'):
        BagWriter(tmp_path / 'a_file' / 'bag')
    with pytest.raises(BagError, match='a file of that name exists'):
        BagWriter(tmp_path / 'a_file')


class _FullDisk(io.RawIOBase):
    """A file that accepts ``room`` bytes, then fails like a full disk."""

    def __init__(self, room: int) -> None:
        self.room = room
        self.size = 0

    def writable(self) -> bool:
        return True

    def write(self, data) -> int:
        if self.size + len(data) > self.room:
            raise OSError(errno.ENOSPC, 'No space left on device')
        self.size += len(data)
        return len(data)

    def tell(self) -> int:
        return self.size


def test_full_disk_is_a_clear_error(tmp_path: Path) -> None:
    writer = BagWriter(tmp_path / 'full', chunk_size=1024, opener=lambda _: _FullDisk(2000))
    channel = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    with pytest.raises(BagError, match='no space left'):
        for i in range(1000):
            writer.write(channel, serialize_message(_joint_state(i)), T0 + i)


def test_unflushed_writer_reads_up_to_last_chunk(tmp_path: Path) -> None:
    # What a SIGKILL leaves: the file without summary, and no metadata.yaml.
    bag = tmp_path / 'killed'
    writer = BagWriter(bag, chunk_size=2048)
    channel = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    for i in range(30):
        writer.write(channel, serialize_message(_joint_state(i)), T0 + i)
    writer.flush()
    for i in range(30, 33):
        writer.write(channel, serialize_message(_joint_state(i)), T0 + i)
    copy = tmp_path / 'copy'
    copy.mkdir()
    shutil.copy(bag / 'killed_0.mcap', copy / 'killed_0.mcap')
    writer.close()
    with pytest.raises(BagError, match='truncated'):
        BagReader(copy)
    reader = BagReader(copy, allow_truncated=True)
    assert reader.truncated
    got = [m.log_time_ns - T0 for m in reader.messages()]
    assert got == list(range(30))
    assert reader.topics['/joint_states'].message_count == 30
    assert [m.header.stamp.sec for _, m in reader.decoded()] == list(range(30))


def test_a_message_waits_at_most_the_flush_interval_and_none_means_nothing_waits(tmp_path: Path) -> None:
    now = [100.0]
    writer = BagWriter(tmp_path / 'due', flush_interval_s=0.5, clock=lambda: now[0])
    channel = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    assert writer.flush_due_s() is None            # nothing written: no wake needed
    now[0] = 103.0
    writer.write(channel, serialize_message(_joint_state(0)), T0)
    now[0] = 103.4
    writer.write(channel, serialize_message(_joint_state(1)), T0 + 1)
    assert writer.flush_due_s() == 103.5           # from the oldest unflushed message
    assert not writer.flush_if_due()
    now[0] = 103.5
    assert writer.flush_if_due()
    assert writer.flush_due_s() is None
    writer.close()
    assert writer.flush_due_s() is None


def test_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(BagError, match='compression'):
        BagWriter(tmp_path / 'x', compression='gzip')
    writer = BagWriter(tmp_path / 'y')
    with pytest.raises(BagError, match='channel id 99'):
        writer.write(99, b'', T0)
    writer.close()
    with pytest.raises(BagError, match='closed'):
        writer.add_topic('/a', 'std_msgs/msg/String')
