"""CSV export of every topic whose schema is in the bag: one file per topic, one pass, streamed.

Every row starts with ``time_s`` (log time since the bag's first message), ``log_time_ns``,
``publish_time_ns`` and ``stamp_ns`` (header stamp, empty without a header).

Our own types keep their friendly columns (``position_joint_1``..., ``pose0_x``..., one row
per diagnostic status or marker). Any other type is flattened from its schema (ros2msg):
- nested messages become dotted column names (``header.stamp.sec``, ``pose.pose.position.x``);
- fixed-size arrays of at most ARRAY_COLUMNS elements get one column per element,
  ``name.0`` .. ``name.N-1`` (arrays of messages: ``name.0.field`` ...);
- variable-length or bounded arrays, and longer fixed arrays, are one column holding JSON
  (messages as objects); byte and uint8 arrays are one column of hex (``01 ff``) instead;
- constants are not columns (they are the same in every message).

A topic that cannot be exported (no messages, no schema, a schema encoding other than
ros2msg, data that does not decode) is named with the reason; ``export_csv`` returns both.
"""

from __future__ import annotations

import csv
import json
import math
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, TextIO

from snake_msgs_py.bag.reader import BagMessage, BagReader
from snake_msgs_py.bag.schema import split_full_text
from snake_msgs_py.errors import BagError
from snake_msgs_py.review.fast import review_decoder

NS_PER_S = 1e9
ARRAY_COLUMNS = 16
BYTE_TYPES = frozenset({'byte', 'uint8'})
TIME_COLUMNS = ['time_s', 'log_time_ns', 'publish_time_ns', 'stamp_ns']
# Decoding failures named per topic before the rest are only counted.
MAX_REASON_CHARS = 200

Row = list[Any]
Getter = Callable[[Any], Any]
RowsOf = Callable[[Any], Iterator[Row]]


def _stamp_ns(msg: Any) -> int | str:
    stamp = getattr(getattr(msg, 'header', None), 'stamp', None)
    return stamp.sec * 1_000_000_000 + stamp.nanosec if stamp is not None else ''


def _hex(value: Any) -> str:
    if isinstance(value, (list, tuple)):  # rclpy gives byte[N] as a list of 1-byte bytes
        value = b''.join(v if isinstance(v, bytes) else bytes([v]) for v in value)
    return bytes(value).hex(' ')


def _then(outer: Getter, inner: Getter) -> Getter:
    """outer(inner(m)): a column's value from a field's."""
    return lambda m: outer(inner(m))


def _int(value: Any) -> int:
    # rclpy gives byte fields as 1-byte bytes, mcap_ros2 as int.
    return value[0] if isinstance(value, (bytes, bytearray)) and len(value) == 1 else value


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
            yield [s.name, _int(s.level), s.message, s.hardware_id,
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


# -- any type: columns from the schema ----------------------------------------------------
class SchemaFlattener:
    """Columns and row values of one ros2msg schema, flattened as the module docstring says."""

    def __init__(self, type_name: str, text: str) -> None:
        from mcap_ros2._vendor.rosidl_adapter.parser import parse_message_string

        self.specs: dict[str, Any] = {}
        short: dict[str, list[str]] = {}
        for part in split_full_text(text):
            name = part.name or type_name
            package, _, base = _split(name)
            try:
                # The parser refuses '_' in message names (service events); the column names
                # do not use the message names, and nested types are looked up by ours.
                spec = parse_message_string(package, base.replace('_', '') or 'X', part.text)
            except Exception as err:  # the vendored parser raises bare Exceptions
                raise BagError(f'schema of {name} does not parse: {err}') from err
            self.specs[f'{package}/{base}'] = spec
            short.setdefault(base, []).append(f'{package}/{base}')
        self._short = short
        root = '/'.join(_split(type_name)[::2])
        self.columns: list[str] = []
        self._getters: list[Callable[[Any], Any]] = []
        self._build(self.specs[root], '', lambda m: m)

    def _spec(self, package: str | None, base: str) -> Any:
        spec = self.specs.get(f'{package}/{base}')
        if spec is None:
            candidates = self._short.get(base, [])
            if len(candidates) != 1:
                raise BagError(f'schema refers to {package}/{base}, which it does not define')
            spec = self.specs[candidates[0]]
        return spec

    def _build(self, spec: Any, prefix: str, get: Callable[[Any], Any]) -> None:
        for f in spec.fields:
            name, kind = prefix + f.name, f.type

            def getter(m: Any, _n: str = f.name, _g: Getter = get) -> Any:
                return getattr(_g(m), _n)

            fixed = kind.is_array and kind.array_size is not None and not kind.is_upper_bound
            if kind.is_array and kind.type in BYTE_TYPES and kind.pkg_name is None:
                self._add(name, _then(_hex, getter))
            elif kind.is_array and fixed and kind.array_size <= ARRAY_COLUMNS:
                for i in range(kind.array_size):
                    def item(m: Any, _i: int = i, _g: Getter = getter) -> Any:
                        return _g(m)[_i]
                    if kind.is_primitive_type():
                        self._add(f'{name}.{i}', _then(_scalar, item))
                    else:
                        self._build(self._spec(kind.pkg_name, kind.type), f'{name}.{i}.', item)
            elif kind.is_array:
                element = (None if kind.is_primitive_type()
                           else self._spec(kind.pkg_name, kind.type))

                def as_json(values: Any, _e: Any = element) -> str:
                    return json.dumps([self._plain(v, _e) for v in values],
                                      separators=(',', ':'))
                self._add(name, _then(as_json, getter))
            elif kind.is_primitive_type():
                self._add(name, _then(_scalar, getter))
            else:
                self._build(self._spec(kind.pkg_name, kind.type), name + '.', getter)

    def _add(self, column: str, getter: Callable[[Any], Any]) -> None:
        self.columns.append(column)
        self._getters.append(getter)

    def _plain(self, value: Any, spec: Any) -> Any:
        """A decoded value as JSON-ready data (messages as dicts)."""
        if spec is None:
            value = _scalar(value)
            return value if not isinstance(value, float) or math.isfinite(value) else str(value)
        out: dict[str, Any] = {}
        for f in spec.fields:
            item = getattr(value, f.name)
            kind = f.type
            if kind.is_array and kind.type in BYTE_TYPES and kind.pkg_name is None:
                out[f.name] = _hex(item)
            elif kind.is_array:
                nested = None if kind.is_primitive_type() else self._spec(kind.pkg_name,
                                                                            kind.type)
                out[f.name] = [self._plain(v, nested) for v in item]
            elif kind.is_primitive_type():
                out[f.name] = self._plain(item, None)
            else:
                out[f.name] = self._plain(item, self._spec(kind.pkg_name, kind.type))
        return out

    def row(self, msg: Any) -> Row:
        """The values of one decoded message, in column order."""
        return [g(msg) for g in self._getters]


def _scalar(value: Any) -> Any:
    value = _int(value)
    if isinstance(value, bool):
        return int(value)
    return value


def _split(name: str) -> tuple[str, str, str]:
    pieces = name.split('/')
    if len(pieces) == 3:
        return pieces[0], pieces[1], pieces[2]
    if len(pieces) == 2:
        return pieces[0], 'msg', pieces[1]
    raise BagError(f'type name {name!r} is not pkg/Type or pkg/msg/Type')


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
                 message.publish_time_ns, _stamp_ns(msg)]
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
                flattener = SchemaFlattener(topic.type, topic.schema.text)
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
