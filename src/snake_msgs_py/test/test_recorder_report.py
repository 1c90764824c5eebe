"""The recorder's /diagnostics report without a ROS graph (recorder.report)."""

from pathlib import Path

from diagnostic_msgs.msg import DiagnosticStatus

from snake_msgs_py import diagnostics
from snake_msgs_py.bag import BagWriter
from snake_msgs_py.recorder.report import MAX_TOPIC_VALUES, fill_status
from snake_msgs_py.recorder.topics import RecordedTopic


def _status(topics: dict[str, RecordedTopic], bag: Path) -> diagnostics.StatusWrapper:
    stat = diagnostics.StatusWrapper('/snake/recorder: recorder')
    with BagWriter(bag) as writer:
        fill_status(stat, topics, writer)
    return stat


def test_counts_waiting_and_skipped_topics(tmp_path: Path) -> None:
    topics = {
        '/a': RecordedTopic('/a', 'std_msgs/msg/String', subscription=object(), count=5),
        '/b': RecordedTopic('/b', ''),
        '/c': RecordedTopic('/c', 'odd_msgs/msg/Gone', skipped=True),
    }
    stat = _status(topics, tmp_path / 'bag')
    assert stat.level == DiagnosticStatus.WARN
    assert 'waiting for publishers on 1 topics' in stat.message and "'/b'" in stat.message
    assert '1 topics not recordable' in stat.message and "'/c'" in stat.message
    assert stat.values['/a'] == '5' and stat.values['messages'] == '0'
    assert stat.values['bag'].startswith(str(tmp_path / 'bag'))


def test_all_subscribed_is_ok_and_the_counts_are_capped(tmp_path: Path) -> None:
    topics = {f'/t{i:03d}': RecordedTopic(f'/t{i:03d}', 'std_msgs/msg/String',
                                          subscription=object())
              for i in range(MAX_TOPIC_VALUES + 7)}
    stat = _status(topics, tmp_path / 'bag')
    assert stat.level == DiagnosticStatus.OK and stat.message == 'recording 0 messages'
    assert sum(k.startswith('/t') for k in stat.values) == MAX_TOPIC_VALUES
    assert stat.values['topics_not_listed'] == '7'
