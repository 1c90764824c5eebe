"""A rosbag2-compatible MCAP bag writer (no rclpy): ``<dir>/<dir>_0.mcap`` plus metadata.yaml.

Layout (docs/design.md#bag-layout, as rosbag2 Jazzy's MCAP storage writes it): header profile ``ros2``; one
schema per type (``ros2msg``, rosbag2's concatenation of the .msg files); one channel per
topic (encoding ``cdr``, metadata ``offered_qos_profiles`` and ``topic_type_hash``); messages
with log_time = receive time and publish_time = send time (ns since the epoch), chunked,
with message indexes, chunk indexes and statistics; a Metadata record ``rosbag2`` holding
``serialized_metadata``; and metadata.yaml version 9 next to the file.

Chunks are written as they fill, and a message waits at most ``flush_interval_s`` in the open
chunk (flush_due_s says when; flush_if_due flushes then), so a killed process loses at most
that much; close() writes the summary.
"""

from __future__ import annotations

import errno
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, Callable, Mapping, Sequence, TypeVar

from mcap.writer import CompressionType, Writer

from snake_msgs_py.bag import metadata as meta
from snake_msgs_py.bag import schema as schema_mod
from snake_msgs_py.errors import BagError

_T = TypeVar('_T')

PROFILE = 'ros2'
LIBRARY = 'snake_msgs_py bag writer (python mcap)'
DEFAULT_CHUNK_SIZE = 256 * 1024
COMPRESSIONS = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
                'lz4': CompressionType.LZ4}


def bag_file_name(bag_dir: Path) -> str:
    """The MCAP file name rosbag2 uses for the first file of a bag directory: <dirname>_0.mcap."""
    return f'{bag_dir.name}_0.mcap'


def _describe_os_error(err: OSError, path: Path, doing: str) -> BagError:
    reason = err.strerror or str(err)
    if err.errno == errno.ENOSPC:
        reason = 'no space left on the device'
    elif err.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        reason = f'not writable ({err.strerror})'
    return BagError(f'cannot {doing} {path}: {reason}')


@dataclass
class _Topic:
    record: meta.TopicRecord
    channel_id: int


class BagWriter:
    """Writes one bag directory; refuses an existing bag (BagError), never overwrites."""

    def __init__(
        self,
        bag_dir: str | os.PathLike[str],
        *,
        compression: str = 'zstd',
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        flush_interval_s: float = 1.0,
        schema_loader: schema_mod.Loader = schema_mod.file_loader,
        custom_data: Mapping[str, str] | None = None,
        clock: Callable[[], float] = time.monotonic,
        opener: Callable[[Path], BinaryIO] | None = None,
    ) -> None:
        if compression not in COMPRESSIONS:
            raise BagError(f'compression {compression!r} is not one of {sorted(COMPRESSIONS)}')
        if chunk_size < 1024:
            raise BagError(f'chunk_size {chunk_size} B is too small; expected at least 1024 B')
        self.path = Path(bag_dir)
        self.file_path = self.path / bag_file_name(self.path)
        self._compression = compression
        self._chunk_size = int(chunk_size)
        self._flush_interval_s = float(flush_interval_s)
        self._schema_loader = schema_loader
        self._custom_data = dict(custom_data or {})
        self._clock = clock
        # Tests pass an opener to simulate a failing disk; the default refuses existing files.
        self._opener = opener or (lambda path: open(path, 'xb'))
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        self._by_channel: dict[int, meta.TopicRecord] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._last_log_ns = 0
        self._unflushed_since: float | None = None   # clock time of the oldest unflushed message
        self._closed = False
        self.reordered = 0  # messages whose log_time was raised to keep the order non-decreasing
        self._stream, self._mcap = self._open()

    # -- life cycle ---------------------------------------------------------------------
    def _open(self) -> tuple[BinaryIO, Writer]:
        if self.path.exists():
            if not self.path.is_dir():
                raise BagError(f'cannot create the bag {self.path}: a file of that name exists')
            if any(self.path.iterdir()):
                raise BagError(
                    f'the bag {self.path} already exists and is not empty; refusing to'
                    ' overwrite it (choose another output directory or delete it)')
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            stream = self._opener(self.file_path)
        except FileExistsError as err:
            raise BagError(f'{self.file_path} already exists; refusing to overwrite it') from err
        except OSError as err:
            raise _describe_os_error(err, self.file_path, 'create') from err
        mcap = Writer(stream, chunk_size=self._chunk_size,
                      compression=COMPRESSIONS[self._compression])
        self._guard(lambda: mcap.start(profile=PROFILE, library=LIBRARY), 'write')
        return stream, mcap

    def _guard(self, action: Callable[[], _T], doing: str) -> _T:
        try:
            return action()
        except OSError as err:
            raise _describe_os_error(err, self.file_path, doing) from err

    @property
    def flush_interval_s(self) -> float:
        """Longest time (s) a message waits in the open chunk before flush_if_due writes it."""
        return self._flush_interval_s

    @flush_interval_s.setter
    def flush_interval_s(self, value: float) -> None:
        if not value > 0.0:
            raise BagError(f'flush interval {value} s must be > 0')
        self._flush_interval_s = float(value)

    @property
    def closed(self) -> bool:
        """True once close() ran."""
        return self._closed

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- topics -------------------------------------------------------------------------
    def add_topic(
        self,
        name: str,
        type_name: str,
        offered_qos_profiles: Sequence[meta.QosProfile] = (),
        type_hash: str | None = None,
        schema: schema_mod.Schema | None = None,
    ) -> int:
        """Register a topic (its schema once per type); returns the channel id for write()."""
        self._check_open()
        if name in self._topics:
            return self._topics[name].channel_id
        type_name = schema_mod.normalise_type(type_name)
        if type_name not in self._schemas:
            if schema is None:
                schema = schema_mod.full_text(type_name, self._schema_loader)
            known = schema
            self._schemas[type_name] = self._guard(
                lambda: self._mcap.register_schema(type_name, known.encoding, known.data),
                'write')
        if type_hash is None:
            type_hash = schema_mod.type_hash(type_name)
        profiles = list(offered_qos_profiles)
        channel_id = self._guard(lambda: self._mcap.register_channel(
            topic=name, message_encoding='cdr', schema_id=self._schemas[type_name],
            metadata={'offered_qos_profiles': meta.qos_to_yaml(profiles),
                      'topic_type_hash': type_hash}), 'write')
        record = meta.TopicRecord(name, type_name, profiles, type_hash)
        self._topics[name] = _Topic(record, channel_id)
        self._by_channel[channel_id] = record
        return channel_id

    def topics(self) -> list[meta.TopicRecord]:
        """The topics registered so far, with their message counts."""
        return [t.record for t in self._topics.values()]

    # -- messages -----------------------------------------------------------------------
    def write(self, channel_id: int, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None, sequence: int = 0) -> None:
        """Append one serialized message (bytes stored unchanged); times in ns since the epoch."""
        record = self._by_channel.get(channel_id)
        if record is None:
            self._check_open()
            raise BagError(f'channel id {channel_id} was not returned by add_topic')
        if log_time_ns < self._last_log_ns:
            # MCAP readers expect non-decreasing log times within the data section.
            self.reordered += 1
            log_time_ns = self._last_log_ns
        self._last_log_ns = log_time_ns
        try:
            self._mcap.add_message(channel_id, log_time_ns, data,
                                   log_time_ns if publish_time_ns is None else publish_time_ns,
                                   sequence & 0xFFFFFFFF)
        except OSError as err:
            raise _describe_os_error(err, self.file_path, 'write') from err
        record.message_count += 1
        if self._unflushed_since is None:
            self._unflushed_since = self._clock()
        if self._start_ns is None:
            self._start_ns = log_time_ns
        self._end_ns = log_time_ns

    def flush(self) -> None:
        """Close the open chunk and hand everything written to the OS."""
        self._check_open()
        self._guard(self._mcap.flush, 'write')
        self._unflushed_since = None

    def flush_due_s(self) -> float | None:
        """When (the writer's clock, s) the oldest unflushed message has waited flush_interval_s; None if none waits."""
        if self._closed or self._unflushed_since is None:
            return None
        return self._unflushed_since + self._flush_interval_s

    def flush_if_due(self) -> bool:
        """flush() when a message has waited flush_interval_s; True if it flushed."""
        due = self.flush_due_s()
        if due is None or self._clock() < due:
            return False
        self.flush()
        return True

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(t.record.message_count for t in self._topics.values())

    def information(self) -> dict[str, Any]:
        """The rosbag2_bagfile_information mapping for what is written so far."""
        start = self._start_ns or 0
        duration = (self._end_ns - start) if self._start_ns is not None else 0
        return meta.bag_information(self.file_path.name, self.topics(), start, duration,
                                    self._custom_data)

    def close(self) -> None:
        """Finish the file (chunk, metadata record, summary), write metadata.yaml; idempotent."""
        if self._closed:
            return
        self._closed = True
        information = self.information()
        try:
            self._mcap.flush()
            self._mcap.add_metadata('rosbag2', {
                'serialized_metadata': meta.dump_yaml(information).rstrip('\n')})
            self._mcap.finish()
            self._stream.flush()
            if hasattr(self._stream, 'fileno'):
                os.fsync(self._stream.fileno())
        except OSError as err:
            raise _describe_os_error(err, self.file_path, 'finish') from err
        finally:
            try:
                self._stream.close()
            except OSError:
                pass
        target = self.path / 'metadata.yaml'
        temporary = self.path / '.metadata.yaml.tmp'
        try:
            temporary.write_text(meta.metadata_yaml(information), encoding='utf-8')
            os.replace(temporary, target)
        except OSError as err:
            raise _describe_os_error(err, target, 'write') from err

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f'the bag {self.path} is closed')
