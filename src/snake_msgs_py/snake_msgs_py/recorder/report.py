"""The recorder's /diagnostics report: messages written, per-topic counts, topics waiting or skipped.

Bounded whatever the graph holds: at most MAX_TOPIC_VALUES per-topic counts (the contract's
come first, as they were wanted first) and LISTED_TOPICS names quoted in the message.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Mapping

from snake_msgs_py import contract, diagnostics
from snake_msgs_py.bag.writer import BagWriter
from snake_msgs_py.recorder.disk import DiskState

if TYPE_CHECKING:   # the topics' module talks to rclpy; only its type is needed here
    from snake_msgs_py.recorder.topics import RecordedTopic

MAX_TOPIC_VALUES = 100   # per-topic counts in one /diagnostics report (the contract's come first)
LISTED_TOPICS = 3   # topic names quoted in a /diagnostics message (the report's cap is 240 characters)


def fill_status(stat: diagnostics.StatusWrapper, topics: Mapping[str, RecordedTopic],
                writer: BagWriter, disk: DiskState | None = None) -> None:
    """The recorder's state for /diagnostics: counts per topic, waiting, skipped, the disk."""
    values: dict[str, object] = {'bag': str(writer.file_path), 'messages': writer.message_count,
                                 'log_time_raised': writer.reordered}
    if disk is not None:
        values.update(disk.values())
    for i, (name, e) in enumerate(topics.items()):
        if i == MAX_TOPIC_VALUES:
            values['topics_not_listed'] = len(topics) - MAX_TOPIC_VALUES
            break
        values[name] = e.count
    waiting = [name for name, e in topics.items() if e.subscription is None and not e.skipped]
    skipped = [name for name, e in topics.items() if e.skipped]
    message = f'recording {writer.message_count} messages'
    if waiting:
        message += (f'; waiting for publishers on {len(waiting)} topics'
                    f' {contract.quote_names(waiting, LISTED_TOPICS)}')
    level = diagnostics.OK
    if skipped:
        level = diagnostics.WARN
        message += (f'; {len(skipped)} topics not recordable (no message definition):'
                    f' {contract.quote_names(skipped, LISTED_TOPICS)}')
    if disk is not None and disk.level:
        # First, so the cap on the message never cuts it off.
        level = diagnostics.level_of(max(disk.level, 1 if level == diagnostics.WARN else 0))
        message = f'{disk.message}; {message}'
    stat.summary(level, message)
    stat.update(values)
