"""CSV export of every topic whose schema is in the bag: one file per topic, one pass, streamed.

Every row starts with ``time_s`` (log time since the bag's first message), ``log_time_ns``,
``publish_time_ns`` and ``stamp_ns`` (header stamp, empty without a header).

Our own types keep their friendly columns (``position_joint_1``..., ``pose0_x``..., one row
per diagnostic status or marker). Any other type is flattened from its schema (ros2msg) as
``flatten`` says: dotted names for nested fields, a column per element of a short fixed
array, JSON for the other arrays, hex for byte arrays.

A topic that cannot be exported (no messages, no schema, a schema encoding other than
ros2msg, data that does not decode) is named with the reason; ``export_csv`` returns both.
"""

from __future__ import annotations

import csv
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, TextIO

from snake_msgs_py.bag.reader import BagMessage, BagReader
from snake_msgs_py.bag.schema import service_event_schema
from snake_msgs_py.errors import BagError
from snake_msgs_py.review.fast import header_stamp_ns, review_decoder
from snake_msgs_py.review.flatten import ARRAY_COLUMNS, Row, SchemaFlattener, as_int

# ARRAY_COLUMNS and SchemaFlattener: importable from here as before flatten was split off.
__all__ = ['ARRAY_COLUMNS', 'FRIENDLY', 'TIME_COLUMNS', 'ExportResult', 'SchemaFlattener',
           'csv_name', 'export_csv']

NS_PER_S = 1e9
TIME_COLUMNS = ['time_s', 'log_time_ns', 'publish_time_ns', 'stamp_ns']
# Decoding failures named per topic before the rest are only counted.
MAX_REASON_CHARS = 200

RowsOf = Callable[[Any], Iterator[Row]]


# -- our own types: friendly columns (columns from the first message) ---------------------
def _joint_state(first: Any) -> tuple[list[str], RowsOf]:
    names = list(first.name)
    header = [f'{kind}_{n}' for kind in ('position', 'velocity', 'effort') for n in names]

    def rows(msg: Any) -> Iterator[Row]:
        values: Row = []
        for kind in ('position', 'velocity', 'effort'):
            data = dict(zip(msg.name, getattr(msg, kind)))
            values.extend(data.get(n, '') for n in names)
        yield values
    return header, rows


def _pose_array(first: Any) -> tuple[list[str], RowsOf]:
    count = len(first.poses)
    header = ['frame_id'] + [f'pose{i}_{k}' for i in range(count)
                             for k in ('x', 'y', 'z', 'qx', 'qy', 'qz', 'qw')]

    def rows(msg: Any) -> Iterator[Row]:
        values: Row = [msg.header.frame_id]
        for p in msg.poses[:count]:
            values += [p.position.x, p.position.y, p.position.z, p.orientation.x,
                       p.orientation.y, p.orientation.z, p.orientation.w]
        yield values
    return header, rows


def _odometry(first: Any) -> tuple[list[str], RowsOf]:
    header = ['frame_id', 'child_frame_id', 'x', 'y', 'z', 'qx', 'qy', 'qz', 'qw',
              'vx', 'vy', 'vz', 'wx', 'wy', 'wz']

    def rows(msg: Any) -> Iterator[Row]:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        v, w = msg.twist.twist.linear, msg.twist.twist.angular
        yield [msg.header.frame_id, msg.child_frame_id, p.x, p.y, p.z, q.x, q.y, q.z, q.w,
               v.x, v.y, v.z, w.x, w.y, w.z]
    return header, rows


def _bytes(first: Any) -> tuple[list[str], RowsOf]:
    def rows(msg: Any) -> Iterator[Row]:
        data = bytes(msg.data)
        yield [len(data), data.hex(' ')]
    return ['length', 'hex'], rows


def _diagnostics(first: Any) -> tuple[list[str], RowsOf]:
    def rows(msg: Any) -> Iterator[Row]:
        for s in msg.status:
            yield [s.name, as_int(s.level), s.message, s.hardware_id,
                   '; '.join(f'{kv.key}={kv.value}' for kv in s.values)]
    return ['name', 'level', 'message', 'hardware_id', 'values'], rows


def _markers(first: Any) -> tuple[list[str], RowsOf]:
    def rows(msg: Any) -> Iterator[Row]:
        for m in msg.markers:
            yield [m.ns, m.id, m.type, m.action, len(m.points), m.text]
    return ['ns', 'id', 'type', 'action', 'points', 'text'], rows


FRIENDLY = {
    'sensor_msgs/msg/JointState': _joint_state,
    'geometry_msgs/msg/PoseArray': _pose_array,
    'nav_msgs/msg/Odometry': _odometry,
    'std_msgs/msg/UInt8MultiArray': _bytes,
    'diagnostic_msgs/msg/DiagnosticArray': _diagnostics,
    'visualization_msgs/msg/MarkerArray': _markers,
}


def _stamp_cell(msg: Any) -> int | str:
    stamp_ns = header_stamp_ns(msg)
    return '' if stamp_ns is None else stamp_ns


def csv_name(topic: str) -> str:
    """File name for a topic: '/snake/joint_states' -> 'snake_joint_states.csv'."""
    return re.sub(r'[^A-Za-z0-9_.-]+', '_', topic.strip('/')) + '.csv'


@dataclass
class ExportResult:
    """What export_csv did: topic -> file written, topic -> why it was not, rows per topic."""

    written: dict[str, Path] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)
    rows: dict[str, int] = field(default_factory=dict)
    undecodable: dict[str, int] = field(default_factory=dict)


class _TopicOut:
    """The open CSV of one topic (header written with its first message)."""

    def __init__(self, path: Path, rows_of: Callable[[Any], tuple[list[str], RowsOf]] | None,
                 flattener: SchemaFlattener | None) -> None:
        self.path = path
        self.rows_of = rows_of
        self.flattener = flattener
        self.stream: TextIO | None = None
        self.writer: Any = None
        self.rows: RowsOf | None = None

    def _columns(self, first: Any) -> tuple[list[str], RowsOf]:
        if self.rows_of is not None:
            return self.rows_of(first)
        flattener = self.flattener
        if flattener is None:
            raise BagError(f'{self.path.name}: neither friendly columns nor a schema')
        return flattener.columns, lambda m: iter([flattener.row(m)])

    def write(self, message: BagMessage, msg: Any, origin_ns: int) -> int:
        rows = self.rows
        if rows is None:
            header, rows = self._columns(msg)
            self.rows = rows
            self.stream = open(self.path, 'w', newline='', encoding='utf-8')
            self.writer = csv.writer(self.stream)
            self.writer.writerow(TIME_COLUMNS + header)
        times = [f'{(message.log_time_ns - origin_ns) / NS_PER_S:.9f}', message.log_time_ns,
                 message.publish_time_ns, _stamp_cell(msg)]
        count = 0
        for values in rows(msg):
            self.writer.writerow(times + values)
            count += 1
        return count

    def close(self) -> None:
        if self.stream is not None:
            self.stream.close()


def export_csv(reader: BagReader, out_dir: Path) -> ExportResult:
    """Write one CSV per exportable topic into out_dir in one pass over the bag."""
    result = ExportResult()
    outputs: dict[str, _TopicOut] = {}
    decoders: dict[str, Callable[[bytes], Any]] = {}
    for name in sorted(reader.topics):
        topic = reader.topics[name]
        if topic.message_count == 0:
            result.skipped[name] = 'no messages'
            continue
        try:
            decoders[name] = review_decoder(reader, name)
            rows_of = FRIENDLY.get(topic.type)
            flattener = None
            if rows_of is None:
                if topic.schema is None:
                    raise BagError('no schema in the bag')
                flattener = SchemaFlattener(topic.type,
                                            service_event_schema(topic.schema).text)
        except BagError as err:
            result.skipped[name] = str(err)[:MAX_REASON_CHARS]
            continue
        outputs[name] = _TopicOut(out_dir / csv_name(name), rows_of, flattener)
    if outputs:
        out_dir.mkdir(parents=True, exist_ok=True)
    origin = reader.start_ns
    failed: set[str] = set()
    try:
        for message in reader.messages(sorted(outputs)):
            name = message.topic
            if name in failed:
                result.undecodable[name] += 1
                continue
            try:
                msg = decoders[name](message.data)
                count = outputs[name].write(message, msg, origin)
            except (BagError, ValueError, TypeError, AttributeError, IndexError, KeyError,
                    UnicodeDecodeError, EOFError, RuntimeError, struct.error) as err:
                # A message that does not decode against its own schema: the topic stops
                # here, with the reason; the others go on.
                failed.add(name)
                result.undecodable[name] = 1
                result.skipped[name] = (f'message at log time {message.log_time_ns} does not'
                                        f' decode: {type(err).__name__}: {err}'
                                        )[:MAX_REASON_CHARS]
                continue
            result.rows[name] = result.rows.get(name, 0) + count
    finally:
        for out in outputs.values():
            out.close()
    for name, out in outputs.items():
        if out.stream is not None:
            result.written[name] = out.path
    return result
