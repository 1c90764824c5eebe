"""Read rosbag2 MCAP bags (ours and rosbag2's, metadata versions 4-9) without rclpy.

A bag is a directory with metadata.yaml and one .mcap file, or a bare .mcap file. A file
without its summary (the writer was killed) is refused unless ``allow_truncated``; then its
records are scanned in file order up to the last complete chunk. Either way the caller is told
the exact command that rewrites it as a finished bag (``recover_command``).
"""

from __future__ import annotations

import os
import re
import shlex
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema as McapSchema
from mcap.records import Chunk
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk

from snake_msgs_py.bag import metadata as meta
from snake_msgs_py.bag import schema as schema_mod
from snake_msgs_py.errors import BagError

MCAP_MAGIC = b'\x89MCAP0\r\n'


@dataclass(frozen=True)
class BagMessage:
    """One stored message: topic, type (pkg/msg/Type), times (ns since the epoch), CDR bytes."""

    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes


@dataclass
class TopicSummary:
    """A topic of a bag with its schema, QoS offered, type hash and message count."""

    name: str
    type: str
    message_count: int = 0
    offered_qos_profiles: list[meta.QosProfile] = field(default_factory=list)
    type_hash: str = ''
    schema: schema_mod.Schema | None = None
    channel_id: int = 0


def recovered_path(bag_dir: Path) -> Path:
    """Where ``snake_bag recover`` writes the finished copy by default: <bag>_recovered beside it."""
    return bag_dir.parent / f'{bag_dir.name}_recovered'


def recover_command(source: str | os.PathLike[str], bag_dir: str | os.PathLike[str] | None = None) -> str:
    """The shell command that rewrites an unfinished bag (dir or .mcap) as a finished copy."""
    source = Path(source)
    bag_dir = Path(bag_dir) if bag_dir is not None else source
    return (f'snake_bag recover {shlex.quote(str(source))}'
            f' --out {shlex.quote(str(recovered_path(bag_dir)))}')


def _check_magic(path: Path) -> bool:
    """True when the file ends with the MCAP magic (finished); BagError if it is not MCAP."""
    try:
        size = path.stat().st_size
        with open(path, 'rb') as stream:
            head = stream.read(len(MCAP_MAGIC))
            if len(head) < len(MCAP_MAGIC) and MCAP_MAGIC.startswith(head):
                raise BagError(f'{path}: {size} bytes, shorter than the MCAP magic; the writer'
                               ' stopped before writing anything, nothing to read or recover')
            if head != MCAP_MAGIC:
                raise BagError(f'{path}: not an MCAP file (no MCAP magic at the start)')
            if size < 2 * len(MCAP_MAGIC):
                return False
            stream.seek(size - len(MCAP_MAGIC))
            return stream.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    except FileNotFoundError as err:
        raise BagError(f'{path}: no such file') from err
    except IsADirectoryError as err:
        raise BagError(f'{path}: is a directory, expected an MCAP file') from err
    except OSError as err:
        raise BagError(f'{path}: cannot read ({err.strerror})') from err


def _installed_decoder(schema: schema_mod.Schema) -> Callable[[bytes], Any] | None:
    """rclpy's deserializer for a schema whose type is installed with the same definition."""
    try:
        import importlib

        from rclpy.serialization import deserialize_message
        package, namespace, name = schema_mod.split_type(schema.name)
        cls = getattr(importlib.import_module(f'{package}.{namespace}'), name)
        if schema_mod.full_text(schema.name).text != schema.text:
            return None  # another version of the type: only the bag's own schema is right
    except (ImportError, AttributeError, BagError, OSError):
        return None
    return lambda data: deserialize_message(data, cls)


def parseable_schema(schema: schema_mod.Schema) -> schema_mod.Schema:
    """The schema with underscores dropped from its type names (service events: Name_Event).

    mcap_ros2's parser refuses message names outside ``[A-Z][A-Za-z0-9]*``, which rosbag2's
    service-event types (``pkg/srv/Name_Event``, ``Name_Request``) are; names do not enter
    the CDR bytes, so renaming them consistently changes nothing in what is decoded.
    """
    parts = schema_mod.split_full_text(schema.text)
    names = [schema.name] + [part.name for part in parts[1:]]
    taken = {n.rsplit('/', 1)[-1] for n in names}
    renames = {}
    for name in names:
        base = name.rsplit('/', 1)[-1]
        if '_' in base and base not in renames:
            new = base.replace('_', '')
            while new in taken:
                new += 'X'
            taken.add(new)
            renames[base] = new
    if not renames:
        return schema
    pattern = re.compile(r'(?m)^(\s*(?:[A-Za-z0-9_]+/)?)(' + '|'.join(
        re.escape(b) for b in sorted(renames, key=len, reverse=True)) + r')(?=[\[\s<])')

    def fix_text(text: str) -> str:
        return pattern.sub(lambda m: m.group(1) + renames[m.group(2)], text)

    def fix_name(name: str) -> str:
        head, _, base = name.rpartition('/')
        return f'{head}/{renames.get(base, base)}' if head else renames.get(base, base)

    pieces = [fix_text(parts[0].text)]
    pieces += [f'MSG: {fix_name(part.name)}\n{fix_text(part.text)}' for part in parts[1:]]
    return schema_mod.Schema(fix_name(schema.name), schema.encoding,
                             ('\n' + schema_mod.DELIMITER).join(pieces))


def resolve_bag(path: str | os.PathLike[str]) -> tuple[Path, Path, meta.BagInfo | None]:
    """(bag directory, .mcap file, parsed metadata.yaml or None) for a bag dir or .mcap file."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag (the path does not exist)')
    if path.is_file():
        bag_dir, file_path = path.parent, path
    else:
        bag_dir, file_path = path, None
    info = None
    yaml_path = bag_dir / 'metadata.yaml'
    if yaml_path.is_file():
        try:
            info = meta.parse_metadata(yaml_path.read_text(encoding='utf-8'), str(yaml_path))
        except OSError as err:
            raise BagError(f'{yaml_path}: cannot read ({err.strerror})') from err
        if file_path is not None and file_path.name not in (
                Path(p).name for p in info.relative_file_paths):
            info = None  # the metadata describes other files
    if file_path is None:
        if info is not None and info.relative_file_paths:
            if len(info.relative_file_paths) > 1:
                raise BagError(f'{bag_dir}: split bags ({len(info.relative_file_paths)} files)'
                               ' are not supported')
            file_path = bag_dir / Path(info.relative_file_paths[0]).name
            if not file_path.exists():
                raise BagError(f'{file_path}: listed in metadata.yaml but missing')
        else:
            candidates = sorted(bag_dir.glob('*.mcap'))
            if not candidates:
                raise BagError(f'{bag_dir}: no metadata.yaml and no .mcap file; not a bag')
            if len(candidates) > 1:
                raise BagError(f'{bag_dir}: no metadata.yaml and {len(candidates)} .mcap files')
            file_path = candidates[0]
    return bag_dir, file_path, info


class BagReader:
    """Read-only access to one bag: topics, times, raw messages and decoded messages."""

    def __init__(self, path: str | os.PathLike[str], *, allow_truncated: bool = False,
                 validate_crcs: bool = True) -> None:
        self.source = Path(path)
        self.bag_dir, self.file_path, self.info = resolve_bag(path)
        self.finished = _check_magic(self.file_path)
        self.truncated = not self.finished
        if self.truncated and not allow_truncated:
            raise BagError(f'{self.file_path}: truncated MCAP file (no summary; the writer did'
                           f' not finish it); recover it with: {self.recover_command}')
        self._validate_crcs = validate_crcs
        self._decoders: dict[str, Callable[[bytes], Any]] = {}
        self.decoder_names: dict[str, str] = {}
        self._scanned_chunks = 0
        self.profile = ''
        self.library = ''
        self.rosbag2_metadata: str | None = None
        self.topics: dict[str, TopicSummary] = {}
        self._by_channel: dict[int, TopicSummary] = {}
        self.start_ns = 0
        self.end_ns = 0
        self.message_count = 0
        self.chunk_count = 0
        self.file_order_is_time_order = False
        try:
            if self.finished:
                self._load_summary()
            else:
                self._scan()
        except BagError:
            raise
        except (McapError, CRCValidationError, struct.error, ValueError, EOFError) as err:
            raise BagError(f'{self.file_path}: corrupt MCAP file ({err})') from err
        except OSError as err:
            raise BagError(f'{self.file_path}: cannot read ({err.strerror})') from err
        self._merge_metadata()

    # -- loading ------------------------------------------------------------------------
    def _add_channel(self, channel: Channel, schemas: dict[int, McapSchema]) -> TopicSummary:
        schema_record = schemas.get(channel.schema_id)
        type_name = schema_record.name if schema_record else ''
        summary = TopicSummary(
            name=channel.topic,
            type=type_name,
            offered_qos_profiles=meta.parse_qos(channel.metadata.get('offered_qos_profiles')),
            type_hash=channel.metadata.get('topic_type_hash', ''),
            schema=(schema_mod.Schema(schema_record.name, schema_record.encoding,
                                      schema_record.data.decode('utf-8'))
                    if schema_record else None),
            channel_id=channel.id,
        )
        self.topics[channel.topic] = summary
        self._by_channel[channel.id] = summary
        return summary

    def _load_summary(self) -> None:
        with open(self.file_path, 'rb') as stream:
            reader = make_reader(stream, validate_crcs=self._validate_crcs)
            header = reader.get_header()
            self.profile, self.library = header.profile, header.library
            summary = reader.get_summary()
            if summary is None:
                raise BagError(f'{self.file_path}: MCAP file has no summary section')
            for channel in summary.channels.values():
                self._add_channel(channel, summary.schemas)
            chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
            # Chunks that follow each other in time (every writer that appends in log-time
            # order): file order is log-time order, and no merge of chunks is needed.
            self.file_order_is_time_order = all(
                b.message_start_time >= a.message_end_time for a, b in zip(chunks, chunks[1:]))
            stats = summary.statistics
            if stats is not None:
                for channel_id, count in stats.channel_message_counts.items():
                    if channel_id in self._by_channel:
                        self._by_channel[channel_id].message_count = count
                self.message_count = stats.message_count
                self.start_ns, self.end_ns = stats.message_start_time, stats.message_end_time
                self.chunk_count = stats.chunk_count
            else:  # no statistics record: count from the chunk-level message indexes
                self._count_by_iteration()
            for record in reader.iter_metadata():
                if record.name == 'rosbag2':
                    self.rosbag2_metadata = record.metadata.get('serialized_metadata')

    def _count_by_iteration(self) -> None:
        for message in self.messages():
            self.topics[message.topic].message_count += 1
            self._note_time(message.log_time_ns)

    def _note_time(self, log_time_ns: int) -> None:
        if self.message_count == 0:
            self.start_ns = self.end_ns = log_time_ns
        self.start_ns = min(self.start_ns, log_time_ns)
        self.end_ns = max(self.end_ns, log_time_ns)
        self.message_count += 1

    def _scan_records(self, tolerant: bool = True) -> Iterator[Any]:
        """Records in file order, one chunk in memory at a time; ``tolerant``: stop quietly
        at the torn end of a truncated file (else a bad record raises).

        Chunks are opened here (CRC-checked when validate_crcs) so they can be counted; the
        chunk the writer was filling when it died is incomplete and ends the scan.
        """
        with open(self.file_path, 'rb') as stream:
            reader = StreamReader(stream, validate_crcs=False, emit_chunks=True)
            iterator = reader.records
            while True:
                try:
                    record = next(iterator)
                    if isinstance(record, Chunk):
                        inner = breakup_chunk(record, validate_crc=self._validate_crcs)
                except StopIteration:
                    return
                except (McapError, struct.error, EOFError, ValueError, CRCValidationError):
                    if not tolerant:
                        raise
                    return  # a torn record at the end: everything before it is intact
                if isinstance(record, Chunk):
                    self._scanned_chunks += 1
                    yield from inner
                else:
                    yield record

    def _scan(self) -> None:
        self._scanned_chunks = 0
        schemas: dict[int, McapSchema] = {}
        for record in self._scan_records():
            if isinstance(record, McapSchema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                self._add_channel(record, schemas)
            elif isinstance(record, Message):
                summary = self._by_channel.get(record.channel_id)
                if summary is not None:
                    summary.message_count += 1
                self._note_time(record.log_time)
            elif isinstance(record, Metadata) and record.name == 'rosbag2':
                self.rosbag2_metadata = record.metadata.get('serialized_metadata')
            elif type(record).__name__ == 'Header':
                self.profile, self.library = record.profile, record.library
        self.chunk_count = self._scanned_chunks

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
                for record in self._scan_records(tolerant=not self.finished):
                    if type(record) is not Message:
                        continue
                    summary = channels.get(record.channel_id)
                    if summary is None:
                        continue
                    yield BagMessage(summary.name, summary.type, record.log_time,
                                     record.publish_time, record.sequence, bytes(record.data))
        except (McapError, CRCValidationError, struct.error, ValueError, EOFError) as err:
            raise BagError(f'{self.file_path}: corrupt MCAP data ({err})') from err

    def decoder_for(self, topic: str) -> Callable[[bytes], Any]:
        """A function CDR bytes -> message object for a topic; BagError saying why if none.

        The fastest correct decoder at hand: rclpy's C deserializer when the type is installed
        and its definition is the one in the bag (same schema text), else mcap_ros2's decoder
        built from the bag's own schema. ``decoder_names`` records which one each topic got.
        """
        decoder = self._decoders.get(topic)
        if decoder is not None:
            return decoder
        summary = self.topics.get(topic)
        if summary is None:
            raise BagError(f'{self.file_path}: no topic {topic}')
        if summary.schema is None:
            raise BagError(f'{topic}: the bag holds no schema for {summary.type or "its type"}')
        if summary.schema.encoding != 'ros2msg':
            raise BagError(f'{topic}: schema encoding {summary.schema.encoding!r}; only ros2msg'
                           ' schemas are decoded')
        decoder = _installed_decoder(summary.schema)
        name = 'rclpy'
        if decoder is None:
            from mcap_ros2.decoder import DecoderFactory

            try:
                usable = parseable_schema(summary.schema)
                record = McapSchema(id=summary.channel_id, name=usable.name,
                                    encoding=usable.encoding, data=usable.data)
                decoder = DecoderFactory().decoder_for('cdr', record)
            except Exception as err:  # mcap_ros2's schema parser raises bare Exceptions
                raise BagError(f'{topic}: its {summary.type} schema does not parse'
                               f' ({type(err).__name__}: {str(err)[:120]})') from err
            if decoder is None:
                raise BagError(f'{topic}: no decoder for its {summary.schema.encoding} schema')
            name = 'mcap_ros2'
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
