"""Bags written by real ROS 2 tools (metadata versions 4 and 7, integer QoS, no rosbag2 record)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from snake_msgs_py.bag import BagReader
from snake_msgs_py.review import cli

SAMPLES = Path(__file__).parent / 'data' / 'rosbag2-samples'


@pytest.fixture
def samples(tmp_path: Path) -> Path:
    """A private copy of the sample bags (the originals stay untouched)."""
    target = tmp_path / 'samples'
    shutil.copytree(SAMPLES, target)
    return target


def test_talker_bag_version_4(samples: Path) -> None:
    reader = BagReader(samples / 'talker')
    assert reader.info.version == 4
    assert reader.rosbag2_metadata is None
    assert {t.name: (t.type, t.message_count) for t in reader.topics.values()} == {
        '/topic': ('std_msgs/msg/String', 10),
        '/rosout': ('rcl_interfaces/msg/Log', 10),
        '/parameter_events': ('rcl_interfaces/msg/ParameterEvent', 0),
    }
    assert reader.message_count == 20
    qos = reader.topics['/rosout'].offered_qos_profiles[0]
    assert (qos.history, qos.reliability, qos.durability, qos.liveliness) == (
        'unknown', 'reliable', 'transient_local', 'automatic')
    assert qos.lifespan == (10, 0)
    texts = [m.data for _, m in reader.decoded(['/topic'])]
    assert texts[0].startswith('Hello, world!') and len(texts) == 10


def test_cdr_test_bag_version_7(samples: Path) -> None:
    reader = BagReader(samples / 'cdr_test')
    assert reader.info.version == 7
    assert {t.name: t.message_count for t in reader.topics.values()} == {
        '/test_topic': 3, '/array_topic': 4}
    assert reader.topics['/array_topic'].offered_qos_profiles[0].depth == 4
    decoded = list(reader.decoded())
    assert len(decoded) == 7
    arrays = [m for msg, m in decoded if msg.topic == '/array_topic']
    assert list(arrays[0].string_values) == ['Complex Hello1', 'Complex Hello2', 'Complex Hello3']
    times = [msg.log_time_ns for msg, _ in decoded]
    assert times == sorted(times)


def test_bare_mcap_file_and_rosbags_agree(samples: Path) -> None:
    reader = BagReader(samples / 'cdr_test' / 'cdr_test_0.mcap')
    with AnyReader([samples / 'cdr_test']) as other:
        assert {c.topic: c.msgcount for c in other.connections} == {
            t.name: t.message_count for t in reader.topics.values()}
        theirs = sorted(bytes(raw) for _, _, raw in other.messages())
    assert sorted(m.data for m in reader.messages()) == theirs


def test_info_command_on_samples(samples: Path, capsys: pytest.CaptureFixture) -> None:
    assert cli.main(['info', str(samples / 'talker')]) == 0
    out = capsys.readouterr().out
    assert '/topic' in out and 'std_msgs/msg/String' in out and 'version 4' in out
    assert cli.main(['info', str(samples / 'missing')]) == cli.EXIT_BAG_ERROR
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'missing' in err[0] and 'does not exist' in err[0]
