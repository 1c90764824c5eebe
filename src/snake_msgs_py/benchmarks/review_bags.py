#!/usr/bin/env python3
"""snake_bag on long bags: time as a ratio to a raw mcap read of the same bag, and peak RSS.

Writes two synthetic bags with the stack's bag writer (zstd chunks, as the recorder writes):
- ``hour``: one hour at the rates a default run.sh graph records (measured on a run.sh bag:
  joint_states 30 Hz, joint_targets 2 Hz with speeds, servo_commands 127 Hz of 2-byte
  position requests plus frames, body_poses 30 Hz of 5 links, odom 30 Hz, markers 30 Hz
  of about 1.8 kB, /diagnostics 4 Hz);
- ``khz``: one minute with joint_states at 1 kHz (the rest as above).
Then, for each bag, runs in a fresh process each: the raw read (``mcap`` ``iter_messages``
over every record, touching the bytes), and ``snake_bag info``, ``export``, ``plot`` and
``report``; reports wall time, the ratio to the raw read, and the process's peak RSS.
Usage:

    source scripts/env.sh
    python src/snake_msgs_py/benchmarks/review_bags.py [--hours 1.0] [--json out.json] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

T0 = 1_766_000_000_000_000_000
NS = '/snake'
JOINTS = ['joint_1', 'joint_2', 'joint_3', 'joint_4']

CHILD = r'''
import json, resource, sys, time
start = time.perf_counter()
mode, argv = sys.argv[1], sys.argv[2:]
if mode == 'raw':
    from mcap.reader import make_reader
    count = size = 0
    with open(argv[0], 'rb') as stream:
        for _, _, message in make_reader(stream).iter_messages(log_time_order=True):
            count += 1
            size += len(message.data)
    code = 0
else:
    import io
    from snake_msgs_py.review import cli
    code = cli.main(argv, out=io.StringIO())
print(json.dumps({'code': code, 'wall_s': time.perf_counter() - start,
                  'peak_rss_mb': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
'''


def write_bag(bag: Path, duration_s: float, states_hz: float) -> dict:
    """A synthetic run of duration_s at the default rates (joint_states at states_hz)."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import serialize_message

    from snake_msgs_py import contract, messages
    from snake_msgs_py.bag import BagWriter

    def stamp(t: float) -> Time:
        ns = T0 + round(t * 1e9)
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    rates = {'joint_states': states_hz, 'joint_targets': 2.0, 'servo_commands': 127.0,
             'body_poses': 30.0, 'odom': 30.0, 'markers': 30.0, 'diagnostics': 4.0}
    counts = {k: 0 for k in rates}
    next_t = {k: 0.0 for k in rates}
    diag = serialize_message(DiagnosticArray(status=[DiagnosticStatus(
        name=f'{NS}/servo_driver: SC16A servo board', message='ok',
        values=[KeyValue(key=f'key_{i}', value=str(i * 1.5)) for i in range(30)])]))
    with BagWriter(bag) as writer:
        channels = {name: writer.add_topic(
            name if name.startswith('/') else f'{NS}/{name}', type_name)
            for name, type_name in contract.TOPIC_TYPES.items()}
        channels['diagnostics'] = channels[contract.DIAGNOSTICS]
        period = {k: 1.0 / v for k, v in rates.items()}
        row = 0
        while True:
            topic = min(next_t, key=next_t.get)
            t = next_t[topic]
            if t > duration_s:
                break
            next_t[topic] = t + period[topic]
            counts[topic] += 1
            sec, nsec = divmod(T0 + round(t * 1e9), 1_000_000_000)
            phase = 2 * math.pi * t / 3.0
            if topic == 'joint_states':
                data = serialize_message(messages.joint_state(
                    stamp(t), JOINTS, [0.7 * math.sin(phase - j) for j in range(4)]))
            elif topic == 'joint_targets':
                row += 1
                data = serialize_message(messages.joint_state(
                    stamp(t), JOINTS, [0.7 * math.sin(row - j) for j in range(4)],
                    [1.0, 0.8, 0.6, 0.4]))
            elif topic == 'servo_commands':
                data = serialize_message_bytes(bytes([0x40, 0x41 + counts[topic] % 4]))
            elif topic == 'body_poses':
                data = serialize_message(pose_array(stamp(t), [
                    (0.01 * t - 0.1 * k, 0.03 * math.sin(phase - k), 0.0, 0.0, 0.0,
                     math.sin(0.1 * math.sin(phase)), math.cos(0.1 * math.sin(phase)))
                    for k in range(5)]))
            elif topic == 'odom':
                data = serialize_message(odometry(stamp(t), 0.01 * t))
            elif topic == 'markers':
                data = serialize_message(marker_array(stamp(t), [
                    ('crosses', 5, 0.004, (0.2, 0.2, 0.2, 1.0), [0.01 * k for k in range(60)]),
                    ('tips', 7, 0.01, (1.0, 0.0, 0.0, 1.0), [0.02 * k for k in range(30)]),
                    ('path', 4, 0.003, (0.0, 0.0, 1.0, 1.0), [0.001 * k for k in range(150)])]))
            else:
                data = diag
            writer.write(channels[topic], data, T0 + round(t * 1e9))
            writer.flush_if_due()
    return counts


def pose_array(stamp: object, poses: list[tuple[float, ...]]) -> object:
    """geometry_msgs/PoseArray in odom of (x, y, z, qx, qy, qz, qw) tuples."""
    from geometry_msgs.msg import Pose, PoseArray
    msg = PoseArray()
    msg.header.stamp, msg.header.frame_id = stamp, 'odom'
    for x, y, z, qx, qy, qz, qw in poses:
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = x, y, z
        o = pose.orientation
        o.x, o.y, o.z, o.w = qx, qy, qz, qw
        msg.poses.append(pose)
    return msg


def odometry(stamp: object, x: float) -> object:
    """nav_msgs/Odometry of base_link at (x, 0) moving at 0.01 m/s."""
    from nav_msgs.msg import Odometry
    msg = Odometry()
    msg.header.stamp, msg.header.frame_id, msg.child_frame_id = stamp, 'odom', 'base_link'
    msg.pose.pose.position.x = x
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.x = 0.01
    return msg


def marker_array(stamp: object, markers: list[tuple]) -> object:
    """visualization_msgs/MarkerArray of POINTS-like markers (ns, type, scale, rgba, coords)."""
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray
    out = MarkerArray()
    for i, (ns, kind, scale, rgba, coords) in enumerate(markers):
        m = Marker()
        m.header.stamp, m.header.frame_id = stamp, 'odom'
        m.ns, m.id, m.type = ns, i, kind
        m.scale.x = m.scale.y = m.scale.z = scale
        m.color.r, m.color.g, m.color.b, m.color.a = rgba
        m.points = [Point(x=c, y=-c, z=0.0) for c in coords]
        out.markers.append(m)
    return out


def serialize_message_bytes(payload: bytes) -> bytes:
    """std_msgs/UInt8MultiArray of payload (empty layout), CDR."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import UInt8MultiArray
    return serialize_message(UInt8MultiArray(data=payload))


def run_child(mode: str, argv: list[str]) -> dict:
    """One measured process: raw read or a snake_bag command."""
    proc = subprocess.run([sys.executable, '-c', CHILD, mode, *argv], capture_output=True,
                          text=True, check=False)
    if proc.returncode != 0 or not proc.stdout.strip():
        raise RuntimeError(f'{mode} {argv} failed ({proc.returncode}): {proc.stderr[-2000:]}')
    return json.loads(proc.stdout.strip().splitlines()[-1])


def measure(bag: Path, work: Path) -> dict:
    """Raw read and each snake_bag command on one bag."""
    mcap_file = next(bag.glob('*.mcap'))
    results = {'bag_bytes': mcap_file.stat().st_size}
    raw = run_child('raw', [str(mcap_file)])
    results['raw'] = raw
    for command in ('info', 'export', 'plot', 'report'):
        argv = [command, str(bag)] + ([] if command == 'info' else
                                      ['--out', str(work / f'{bag.name}_{command}')])
        result = run_child('cmd', argv)
        result['ratio'] = result['wall_s'] / raw['wall_s']
        results[command] = result
    return results


def main() -> None:
    """Write the bags, measure, print a table (and JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--hours', type=float, default=1.0, help='length of the long bag (h)')
    parser.add_argument('--khz-minutes', type=float, default=1.0,
                        help='length of the 1 kHz bag (min)')
    parser.add_argument('--json', help='write the results here too')
    parser.add_argument('--keep', help='write the bags into this directory (kept)')
    args = parser.parse_args()
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix='review_bench_'))
    work.mkdir(parents=True, exist_ok=True)
    report = {'load_average': os.getloadavg(), 'bags': {}}
    for name, duration, rate in (('hour', args.hours * 3600, 30.0),
                                 ('khz', args.khz_minutes * 60, 1000.0)):
        bag = work / name
        if not bag.exists():
            start = time.perf_counter()
            counts = write_bag(bag, duration, rate)
            print(f'{name}: wrote {sum(counts.values())} messages in'
                  f' {time.perf_counter() - start:.0f} s', file=sys.stderr)
        results = measure(bag, work)
        report['bags'][name] = results
        print(f'\n{name}: {results["bag_bytes"] / 1e6:.1f} MB, raw read'
              f' {results["raw"]["wall_s"]:.2f} s, {results["raw"]["peak_rss_mb"]:.0f} MB')
        print(f'{"command":<8} {"wall (s)":>9} {"x raw":>7} {"peak RSS (MB)":>14}')
        for command in ('info', 'export', 'plot', 'report'):
            r = results[command]
            code = '' if r['code'] == 0 else f'  exit {r["code"]}'
            print(f'{command:<8} {r["wall_s"]:9.2f} {r["ratio"]:7.2f} {r["peak_rss_mb"]:14.0f}'
                  f'{code}')
    report['load_average_after'] = os.getloadavg()
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + '\n')


if __name__ == '__main__':
    main()
