"""Read rosbag2 MCAP bags (ours and rosbag2's, metadata versions 4-9) without rclpy.

A bag is a directory with metadata.yaml and one .mcap file, or a bare .mcap file (found by
``files``). A file without its summary (the writer was killed) is refused unless
``allow_truncated``; then its records are scanned in file order up to the last complete
chunk (``index``). Either way the caller is told the exact command that rewrites it as a
finished bag (``recover_command``). Messages are decoded as ``decoding`` says.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from mcap.reader import make_reader
from mcap.records import Message

from snake_msgs_py.bag import decoding, index as index_mod
from snake_msgs_py.bag.decoding import parseable_schema
from snake_msgs_py.bag.files import (MCAP_MAGIC, is_finished, recover_command, recovered_path,
                                     resolve_bag)
from snake_msgs_py.bag.index import CORRUPT_ERRORS, TopicSummary
from snake_msgs_py.errors import BagError

# Importable from here as before the split into files, index and decoding.
__all__ = ['MCAP_MAGIC', 'BagMessage', 'BagReader', 'TopicSummary', 'parseable_schema',
           'recover_command', 'recovered_path', 'resolve_bag']


@dataclass(frozen=True)
class BagMessage:
    """One stored message: topic, type (pkg/msg/Type), times (ns since the epoch), CDR bytes."""

    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes


class BagReader:
    """Read-only access to one bag: topics, times, raw messages and decoded messages."""

    def __init__(self, path: str | os.PathLike[str], *, allow_truncated: bool = False,
                 validate_crcs: bool = True) -> None:
        self.source = Path(path)
        self.bag_dir, self.file_path, self.info = resolve_bag(path)
        self.finished = is_finished(self.file_path)
        self.truncated = not self.finished
        if self.truncated and not allow_truncated:
            raise BagError(f'{self.file_path}: truncated MCAP file (no summary; the writer did'
                           f' not finish it); recover it with: {self.recover_command}')
        self._validate_crcs = validate_crcs
        self._decoders: dict[str, Callable[[bytes], Any]] = {}
        self.decoder_names: dict[str, str] = {}
        # topic -> why rclpy could not decode it (its type support did not load).
        self.decoder_notes: dict[str, str] = {}
        try:
            self._index = (index_mod.read_summary(self.file_path, validate_crcs) if self.finished
                           else index_mod.scan(self.file_path, validate_crcs))
            self.topics: dict[str, TopicSummary] = self._index.topics
            self._by_channel = self._index.by_channel
            self.file_order_is_time_order = self._index.file_order_is_time_order
            if not self._index.counted:  # no statistics record: count from the messages
                self._count_by_iteration()
        except BagError:
            raise
        except CORRUPT_ERRORS as err:
            raise BagError(f'{self.file_path}: corrupt MCAP file ({err})') from err
        except OSError as err:
            raise BagError(f'{self.file_path}: cannot read ({err.strerror})') from err
        found = self._index
        self.profile, self.library = found.profile, found.library
        self.rosbag2_metadata = found.rosbag2_metadata
        self.start_ns, self.end_ns = found.start_ns, found.end_ns
        self.message_count = found.message_count
        self.chunk_count = found.chunk_count
        self._merge_metadata()

    # -- loading ------------------------------------------------------------------------
    def _count_by_iteration(self) -> None:
        for message in self.messages():
            self.topics[message.topic].message_count += 1
            self._index.note_time(message.log_time_ns)

    def _merge_metadata(self) -> None:
        """QoS from metadata.yaml where the channel has none (old writers put it only there)."""
        if self.info is None:
            return
        for record in self.info.topics:
            summary = self.topics.get(record.name)
            if summary is None:
                continue
            if not summary.offered_qos_profiles:
                summary.offered_qos_profiles = list(record.offered_qos_profiles)
            if not summary.type_hash:
                summary.type_hash = record.type_description_hash

    # -- access -------------------------------------------------------------------------
    @property
    def recover_command(self) -> str:
        """The exact ``snake_bag recover`` command for this bag (useful when truncated)."""
        return recover_command(self.source, self.bag_dir)

    @property
    def duration_ns(self) -> int:
        """Time from the first to the last message (log time), ns."""
        return max(0, self.end_ns - self.start_ns) if self.message_count else 0

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Stored messages in log-time order (file order for a truncated file), raw bytes."""
        wanted = None if topics is None else set(topics)
        try:
            if self.finished and not self.file_order_is_time_order:
                with open(self.file_path, 'rb') as stream:
                    reader = make_reader(stream, validate_crcs=self._validate_crcs)
                    for _, channel, message in reader.iter_messages(
                            topics=None if wanted is None else sorted(wanted),
                            log_time_order=not self.file_order_is_time_order):
                        summary = self._by_channel.get(channel.id)
                        yield BagMessage(channel.topic, summary.type if summary else '',
                                         message.log_time, message.publish_time,
                                         message.sequence, bytes(message.data))
            else:
                # File order is log-time order (or the file is unfinished): stream the
                # records, one chunk at a time (mcap's unordered iter_messages holds far
                # more: 800 MB for a one-hour bag).
                channels = {cid: t for cid, t in self._by_channel.items()
                            if wanted is None or t.name in wanted}
                for record in index_mod.RecordScan(self.file_path, self._validate_crcs,
                                                    tolerant=not self.finished):
                    if type(record) is not Message:
                        continue
                    summary = channels.get(record.channel_id)
                    if summary is None:
                        continue
                    yield BagMessage(summary.name, summary.type, record.log_time,
                                     record.publish_time, record.sequence, bytes(record.data))
        except CORRUPT_ERRORS as err:
            raise BagError(f'{self.file_path}: corrupt MCAP data ({err})') from err

    def decoder_for(self, topic: str) -> Callable[[bytes], Any]:
        """A function CDR bytes -> message object for a topic; BagError saying why if none.

        The fastest correct decoder at hand (``decoding.schema_decoder``): rclpy's C
        deserializer when the type is installed and its definition is the one in the bag,
        else mcap_ros2's decoder built from the bag's own schema. ``decoder_names`` records
        which one each topic got, ``decoder_notes`` why rclpy's type support was not used.
        """
        decoder = self._decoders.get(topic)
        if decoder is not None:
            return decoder
        summary = self.topics.get(topic)
        if summary is None:
            raise BagError(f'{self.file_path}: no topic {topic}')
        decoder, name = decoding.schema_decoder(topic, summary.type, summary.schema,
                                                summary.channel_id, self.decoder_notes)
        self._decoders[topic] = decoder
        self.decoder_names[topic] = name
        return decoder

    def decoded(self, topics: Iterable[str] | None = None) -> Iterator[tuple[BagMessage, Any]]:
        """(message, decoded object) pairs in one pass (decoder: see decoder_for)."""
        wanted = sorted(self.topics) if topics is None else list(topics)
        decoders = {t: self.decoder_for(t) for t in wanted}
        for message in self.messages(wanted):
            yield message, decoders[message.topic](message.data)

    def __enter__(self) -> 'BagReader':
        return self

    def __exit__(self, *exc: object) -> None:
        return None
