"""snake_bag export of any type: the real rosbag2 sample bags and service-event-like types."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest
from mcap_ros2._dynamic import serialize_dynamic

from snake_msgs_py.bag import BagReader, BagWriter, Schema
from snake_msgs_py.bag import decoding
from snake_msgs_py.review import cli
from snake_msgs_py.review.export import ARRAY_COLUMNS, export_csv

SAMPLES = Path(__file__).parent / 'data' / 'rosbag2-samples'
T0 = 1_765_200_000_000_000_000
DELIMITER = '\n' + '=' * 80 + '\n'
# A service event as rosbag2 records it (type pkg/srv/Name_Event), for a type no one installed.
EVENT_TYPE = 'rescue_msgs/srv/Locate_Event'
EVENT_SCHEMA = DELIMITER.join([
    'service_msgs/ServiceEventInfo info\nLocate_Request[<=1] request\n'
    'Locate_Response[<=1] response',
    'MSG: service_msgs/ServiceEventInfo\nuint8 REQUEST_SENT = 0\nuint8 event_type\n'
    'builtin_interfaces/Time stamp\nchar[16] client_gid\nint64 sequence_number',
    'MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec',
    'MSG: rescue_msgs/Locate_Request\nstring robot\nfloat64[3] hint\n'
    'geometry_msgs/Point[] waypoints\nint32[40] long_fixed',
    'MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z',
    'MSG: rescue_msgs/Locate_Response\nbool found\ngeometry_msgs/Point where\nuint8[] blob',
])


def _event(seq: int, *, with_request: bool) -> dict:
    return {
        'info': {'event_type': 0 if with_request else 2,
                 'stamp': {'sec': 100 + seq, 'nanosec': 5}, 'client_gid': list(range(16)),
                 'sequence_number': seq},
        'request': [{'robot': f'snake{seq}', 'hint': [1.0, 2.0, 3.5],
                     'waypoints': [{'x': 1.0, 'y': 2.0, 'z': 0.0}] * seq,
                     'long_fixed': list(range(40))}] if with_request else [],
        'response': [] if with_request else [{'found': True, 'where': {'x': 4.0, 'y': 5.0,
                                                                        'z': 6.0},
                                              'blob': [1, 255]}],
    }


def write_foreign_bag(bag: Path, *, only_bad: bool = False) -> None:
    """Service events, an ros2idl topic and a topic of undecodable bytes."""
    # mcap_ros2 refuses '_' in type names; the reader renames them the same way to decode.
    usable = decoding.parseable_schema(Schema(EVENT_TYPE, 'ros2msg', EVENT_SCHEMA))
    encode = serialize_dynamic(usable.name, usable.text)[usable.name]
    with BagWriter(bag) as writer:
        idl = writer.add_topic('/idl_topic', 'rescue_msgs/msg/Thing', type_hash='',
                               schema=Schema('rescue_msgs/msg/Thing', 'ros2idl',
                                             'module rescue_msgs { module msg {'
                                             ' struct Thing { long a; }; }; };'))
        broken = writer.add_topic('/broken', 'std_msgs/msg/String')
        events = None
        if not only_bad:
            events = writer.add_topic('/locate/_service_event', EVENT_TYPE, type_hash='',
                                      schema=Schema(EVENT_TYPE, 'ros2msg', EVENT_SCHEMA))
        for k in range(4):
            t = T0 + k * 10_000_000
            writer.write(idl, b'\x00\x01\x00\x00\x07\x00\x00\x00', t)
            writer.write(broken, b'\x00\x01\x00\x00\xff\xff\xff\x7f', t)  # 2 GB string
            if events is not None:
                writer.write(events, encode(_event(k + 1, with_request=k % 2 == 0)), t + 1)


@pytest.fixture
def samples(tmp_path: Path) -> Path:
    """A private copy of the sample bags."""
    shutil.copytree(SAMPLES, tmp_path / 'samples')
    return tmp_path / 'samples'


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline='') as stream:
        return list(csv.DictReader(stream))


def test_the_sample_bags_export_every_topic_with_messages(samples: Path, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / 'cdr'
    assert cli.main(['export', str(samples / 'cdr_test'), '--out', str(out)]) == 0
    printed = capsys.readouterr()
    assert '/array_topic' in printed.out and '/test_topic' in printed.out
    arrays = _rows(out / 'array_topic.csv')
    assert len(arrays) == 4
    first = arrays[0]
    # Fixed arrays: one column per element; nested messages: dotted names; bytes as hex.
    assert [first[f'string_values.{i}'] for i in range(3)] == [
        'Complex Hello1', 'Complex Hello2', 'Complex Hello3']
    assert 'basic_types_values.2.uint64_value' in first
    assert first['uint8_values'].count(' ') == 2  # three bytes, hex
    basic = _rows(out / 'test_topic.csv')
    assert len(basic) == 3 and basic[0]['int32_value'] == '123'
    out = tmp_path / 'talker'
    assert cli.main(['export', str(samples / 'talker'), '--out', str(out)]) == 0
    printed = capsys.readouterr()
    assert 'not exported: /parameter_events: no messages' in printed.err
    log = _rows(out / 'rosout.csv')
    assert len(log) == 10 and log[0]['name'] == 'minimal_publisher'
    assert int(log[0]['stamp.sec']) > 1_500_000_000 and log[0]['level'] == '20'
    assert _rows(out / 'topic.csv')[9]['data'].startswith('Hello, world!')


@pytest.mark.parametrize('sample', ['cdr_test', 'talker'])
def test_both_decoders_write_the_same_csv(samples: Path, tmp_path: Path, sample: str,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    fast = export_csv(BagReader(samples / sample), tmp_path / 'fast')
    monkeypatch.setattr(decoding, 'installed_decoder', lambda schema: None)
    reader = BagReader(samples / sample)
    slow = export_csv(reader, tmp_path / 'slow')
    assert set(reader.decoder_names.values()) == {'mcap_ros2'}
    assert fast.written.keys() == slow.written.keys() and fast.written
    for topic, path in fast.written.items():
        assert path.read_text() == slow.written[topic].read_text(), topic


def test_service_events_flatten_and_bad_topics_are_named(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture) -> None:
    bag = tmp_path / 'foreign'
    write_foreign_bag(bag)
    out = tmp_path / 'csv'
    assert cli.main(['export', str(bag), '--out', str(out)]) == 0
    printed = capsys.readouterr()
    assert sorted(p.name for p in out.iterdir()) == ['locate__service_event.csv']
    assert 'not exported: /idl_topic: ' in printed.err and 'ros2idl' in printed.err
    assert 'not exported: /broken: ' in printed.err and 'does not decode' in printed.err
    rows = _rows(out / 'locate__service_event.csv')
    assert len(rows) == 4
    header = list(rows[0])
    assert header[:7] == ['time_s', 'log_time_ns', 'publish_time_ns', 'stamp_ns',
                          'info.event_type', 'info.stamp.sec', 'info.stamp.nanosec']
    assert [f'info.client_gid.{i}' for i in range(16)] == header[7:23]
    assert header[23:] == ['info.sequence_number', 'request', 'response']
    assert rows[0]['info.client_gid.15'] == '15' and rows[1]['info.sequence_number'] == '2'
    request = json.loads(rows[2]['request'])  # a bounded array of messages: JSON
    assert request == [{'robot': 'snake3', 'hint': [1.0, 2.0, 3.5],
                        'waypoints': [{'x': 1.0, 'y': 2.0, 'z': 0.0}] * 3,
                        'long_fixed': list(range(40))}]
    assert 40 > ARRAY_COLUMNS
    assert json.loads(rows[1]['response']) == [{'found': True,
                                                'where': {'x': 4.0, 'y': 5.0, 'z': 6.0},
                                                'blob': '01 ff'}]
    assert json.loads(rows[1]['request']) == []


def test_nothing_exportable_exits_non_zero(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bag = tmp_path / 'bad'
    write_foreign_bag(bag, only_bad=True)
    assert cli.main(['export', str(bag), '--out', str(tmp_path / 'csv')]) == \
        cli.EXIT_NOTHING_WRITTEN != 0
    err = capsys.readouterr().err
    assert 'nothing exported' in err and '/idl_topic' in err and '/broken' in err
    assert not (tmp_path / 'csv').exists() or not any((tmp_path / 'csv').iterdir())


# -- service events as rosbag2 Jazzy stores them: the .srv text, request '---' response -----
SRV_EVENT = 'test_msgs/srv/BasicTypes_Event'


def write_srv_event_bag(bag: Path) -> None:
    """Four BasicTypes service events (two requests, two responses), schema as rosbag2 writes."""
    from rclpy.serialization import serialize_message
    from test_msgs.srv import BasicTypes_Event, BasicTypes_Request, BasicTypes_Response

    from snake_msgs_py.bag import schema as schema_mod
    srv_schema = schema_mod.full_text(SRV_EVENT)
    assert '\n---\n' in srv_schema.text.split(DELIMITER)[0]  # the .srv text, not a message
    with BagWriter(bag) as writer:
        events = writer.add_topic('/basic/_service_event', SRV_EVENT, type_hash='',
                                  schema=srv_schema)
        for k in range(4):
            event = BasicTypes_Event()
            event.info.event_type = k
            event.info.stamp.sec = 200 + k
            event.info.sequence_number = k // 2 + 1
            if k % 2 == 0:
                event.request = [BasicTypes_Request(int32_value=-7 - k, string_value=f'q{k}',
                                                    float64_value=0.25)]
            else:
                event.response = [BasicTypes_Response(uint64_value=2 ** 40 + k,
                                                      bool_value=True, string_value=f'a{k}')]
            writer.write(events, serialize_message(event), T0 + k * 1_000_000)


def _check_srv_csv(path: Path) -> None:
    rows = _rows(path)
    assert len(rows) == 4
    assert [r['info.event_type'] for r in rows] == ['0', '1', '2', '3']
    request = json.loads(rows[2]['request'])
    assert len(request) == 1 and request[0]['int32_value'] == -9
    assert request[0]['string_value'] == 'q2' and request[0]['float64_value'] == 0.25
    assert json.loads(rows[2]['response']) == []
    response = json.loads(rows[3]['response'])
    assert response[0]['uint64_value'] == 2 ** 40 + 3 and response[0]['bool_value'] == 1
    assert response[0]['string_value'] == 'a3'


def test_srv_text_service_events_export_with_rclpy_and_from_the_schema(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    bag = tmp_path / 'srv_events'
    write_srv_event_bag(bag)
    reader = BagReader(bag)
    fast = export_csv(reader, tmp_path / 'rclpy')
    assert reader.decoder_names == {'/basic/_service_event': 'rclpy'}, fast.skipped
    _check_srv_csv(fast.written['/basic/_service_event'])
    monkeypatch.setattr(decoding, 'installed_decoder', lambda schema: None)
    reader = BagReader(bag)
    slow = export_csv(reader, tmp_path / 'schema')
    assert reader.decoder_names == {'/basic/_service_event': 'mcap_ros2'}, slow.skipped
    assert slow.written['/basic/_service_event'].read_text() == \
        fast.written['/basic/_service_event'].read_text()


def _foreign_ros_env(tmp_path: Path) -> dict[str, str]:
    """The environment of a process started from another ROS-wheels venv: bootstrap marked
    done, and a library path where rclpy loads but test_msgs' C type support does not."""
    import os
    import sys
    own = Path(sys.prefix) / 'lib'
    other = tmp_path / 'other_venv_lib'
    other.mkdir()
    for lib in own.glob('*.so*'):
        if not lib.name.startswith('libtest_msgs'):
            (other / lib.name).symlink_to(lib)
    parts = [str(other) if Path(p) == own else p
             for p in os.environ.get('LD_LIBRARY_PATH', '').split(os.pathsep) if p]
    env = dict(os.environ, _ROS_WHEELS_BOOTSTRAP_COMPLETE='1',
               LD_LIBRARY_PATH=os.pathsep.join(parts or [str(other)]))
    return env


def test_export_in_another_ros_venv_falls_back_to_the_schemas_without_a_traceback(
        samples: Path, tmp_path: Path) -> None:
    import subprocess
    import sys
    env = _foreign_ros_env(tmp_path)
    bag = tmp_path / 'srv_events'
    write_srv_event_bag(bag)
    expected = export_csv(BagReader(samples / 'cdr_test'), tmp_path / 'here')
    for source, topics in ((samples / 'cdr_test', 2), (samples / 'talker', 2), (bag, 1)):
        out = tmp_path / f'{source.name}_csv'
        proc = subprocess.run(
            [str(Path(sys.executable).parent / 'snake_bag'), 'export', str(source),
             '--out', str(out)], env=env, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        assert 'Traceback' not in proc.stderr, proc.stderr
        assert len(list(out.glob('*.csv'))) == topics, proc.stdout + proc.stderr
        if source.name != 'talker':  # std_msgs' support is where rclpy's is; test_msgs' not
            assert proc.stderr.count('snake_bag: note: ') == 1, proc.stderr
            assert 'decoded from the bag\'s embedded schemas' in proc.stderr
            assert 'test_msgs' in proc.stderr and ' mcap_ros2)' in proc.stdout
    _check_srv_csv(tmp_path / 'srv_events_csv' / 'basic__service_event.csv')
    for topic, path in expected.written.items():
        assert (tmp_path / 'cdr_test_csv' / path.name).read_text() == path.read_text(), topic


def test_an_unforeseen_failure_is_one_line_not_a_traceback(
        samples: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture) -> None:
    from snake_msgs_py.review import export

    def broken(reader: BagReader, out_dir: Path) -> None:
        raise RuntimeError('disk on fire')
    monkeypatch.setattr(export, 'export_csv', broken)
    code = cli.main(['export', str(samples / 'talker'), '--out', str(tmp_path / 'csv')])
    err = capsys.readouterr().err
    assert code == cli.EXIT_BAG_ERROR != 0
    assert err.count('\n') == 1 and 'RuntimeError: disk on fire' in err and 'Traceback' not in err
