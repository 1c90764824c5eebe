"""CSV export: one file per topic, one row per message (per status/marker for arrays of them)."""

from __future__ import annotations

import csv
import re
from pathlib import Path
from typing import Any, Iterator

from snake_msgs_py.bag.reader import BagMessage, BagReader

NS_PER_S = 1e9


def _stamp_ns(msg: Any) -> int | str:
    stamp = getattr(getattr(msg, 'header', None), 'stamp', None)
    return stamp.sec * 1_000_000_000 + stamp.nanosec if stamp is not None else ''


def _joint_state(rows: list[tuple[BagMessage, Any]]) -> tuple[list[str], Iterator[list]]:
    names: list[str] = []
    for _, msg in rows:
        names.extend(n for n in msg.name if n not in names)
    header = [f'{kind}_{n}' for kind in ('position', 'velocity', 'effort') for n in names]

    def body() -> Iterator[list]:
        for _, msg in rows:
            values = []
            for field in ('position', 'velocity', 'effort'):
                data = dict(zip(msg.name, getattr(msg, field)))
                values.extend(data.get(n, '') for n in names)
            yield values
    return header, body()


def _pose_array(rows: list[tuple[BagMessage, Any]]) -> tuple[list[str], Iterator[list]]:
    count = max((len(msg.poses) for _, msg in rows), default=0)
    header = ['frame_id'] + [f'pose{i}_{k}' for i in range(count)
                             for k in ('x', 'y', 'z', 'qx', 'qy', 'qz', 'qw')]

    def body() -> Iterator[list]:
        for _, msg in rows:
            values = [msg.header.frame_id]
            for p in msg.poses:
                values += [p.position.x, p.position.y, p.position.z, p.orientation.x,
                           p.orientation.y, p.orientation.z, p.orientation.w]
            yield values
    return header, body()


def _odometry(rows: list[tuple[BagMessage, Any]]) -> tuple[list[str], Iterator[list]]:
    header = ['frame_id', 'child_frame_id', 'x', 'y', 'z', 'qx', 'qy', 'qz', 'qw',
              'vx', 'vy', 'vz', 'wx', 'wy', 'wz']

    def body() -> Iterator[list]:
        for _, msg in rows:
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            v, w = msg.twist.twist.linear, msg.twist.twist.angular
            yield [msg.header.frame_id, msg.child_frame_id, p.x, p.y, p.z, q.x, q.y, q.z, q.w,
                   v.x, v.y, v.z, w.x, w.y, w.z]
    return header, body()


def _bytes(rows: list[tuple[BagMessage, Any]]) -> tuple[list[str], Iterator[list]]:
    return ['length', 'hex'], ([len(bytes(msg.data)), bytes(msg.data).hex(' ')]
                               for _, msg in rows)


def _rows_per_item(rows, items: str, header: list[str], fields) -> tuple[list[str], Iterator]:
    def body() -> Iterator[list]:
        for _, msg in rows:
            for item in getattr(msg, items):
                yield fields(item)
    return header, body()


def _diagnostics(rows):
    return _rows_per_item(rows, 'status', ['name', 'level', 'message', 'hardware_id', 'values'],
                          lambda s: [s.name, int.from_bytes(bytes(s.level), 'little')
                                     if isinstance(s.level, (bytes, bytearray)) else s.level,
                                     s.message, s.hardware_id,
                                     '; '.join(f'{kv.key}={kv.value}' for kv in s.values)])


def _markers(rows):
    return _rows_per_item(rows, 'markers', ['ns', 'id', 'type', 'action', 'points', 'text'],
                          lambda m: [m.ns, m.id, m.type, m.action, len(m.points), m.text])


EXPORTERS = {
    'sensor_msgs/msg/JointState': _joint_state,
    'geometry_msgs/msg/PoseArray': _pose_array,
    'nav_msgs/msg/Odometry': _odometry,
    'std_msgs/msg/UInt8MultiArray': _bytes,
    'diagnostic_msgs/msg/DiagnosticArray': _diagnostics,
    'visualization_msgs/msg/MarkerArray': _markers,
}


def csv_name(topic: str) -> str:
    """File name for a topic: '/snake/joint_states' -> 'snake_joint_states.csv'."""
    return re.sub(r'[^A-Za-z0-9_.-]+', '_', topic.strip('/')) + '.csv'


def export_csv(reader: BagReader, out_dir: Path) -> dict[str, Path]:
    """Write one CSV per topic of a known type into out_dir; topic -> path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = {}
    origin = reader.start_ns
    for topic in sorted(reader.topics):
        exporter = EXPORTERS.get(reader.topics[topic].type)
        if exporter is None or reader.topics[topic].message_count == 0:
            continue
        rows = list(reader.decoded([topic]))
        header, body = exporter(rows)
        path = out_dir / csv_name(topic)
        with open(path, 'w', newline='', encoding='utf-8') as stream:
            writer = csv.writer(stream)
            writer.writerow(['time_s', 'log_time_ns', 'publish_time_ns', 'stamp_ns'] + header)
            per_item = exporter in (_diagnostics, _markers)
            if per_item:
                # One row per status/marker: repeat the message's times on each.
                for (message, msg) in rows:
                    single_header, single = exporter([(message, msg)])
                    for values in single:
                        writer.writerow(_times(message, msg, origin) + values)
            else:
                for (message, msg), values in zip(rows, body):
                    writer.writerow(_times(message, msg, origin) + values)
        written[topic] = path
    return written


def _times(message: BagMessage, msg: Any, origin: int) -> list:
    return [f'{(message.log_time_ns - origin) / NS_PER_S:.9f}', message.log_time_ns,
            message.publish_time_ns, _stamp_ns(msg)]
