#!/usr/bin/env python3
"""Recorder under load: publish the contract topics at their run rates, count what reaches the bag.

Starts the recorder (its own process) and a publisher process in an isolated ROS graph,
publishes joint_states at 1 kHz and joint_targets at 100 Hz (plus the other contract
topics at modest rates) for --duration seconds, stops the recorder with SIGINT and compares
messages published with messages in the bag, per topic. Reports the recorder's CPU use
(as a fraction of one core, and against the publisher's in the same run), bytes per
message in the file, and the machine's load. Usage:

    source scripts/env.sh
    python src/snake_msgs_py/benchmarks/record_load.py --duration 60 [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

NAMESPACE = '/bench'
CLOCK_TICKS = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid: int) -> float:
    """User + system CPU time (s) a live process has used, from /proc."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def run_publisher(args: argparse.Namespace) -> None:
    """Publisher process: the contract topics at the given rates; prints counts as JSON."""
    import rclpy
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Pose, PoseArray
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from std_msgs.msg import UInt8MultiArray
    from visualization_msgs.msg import Marker, MarkerArray

    from snake_msgs_py import contract, diagnostics, messages, qos

    rclpy.init()
    node = rclpy.create_node('bench_publisher', namespace=NAMESPACE)

    def stamp() -> Time:
        return node.get_clock().now().to_msg()

    def joint_state() -> JointState:
        return messages.joint_state(stamp(), contract.JOINT_NAMES, [0.1, -0.2, 0.3, -0.4])

    def target() -> JointState:
        return messages.joint_state(stamp(), contract.JOINT_NAMES, [0.1, -0.2, 0.3, -0.4],
                                    [0.5] * 4)

    def poses() -> PoseArray:
        msg = PoseArray(poses=[Pose() for _ in contract.LINK_FRAMES])
        msg.header.stamp, msg.header.frame_id = stamp(), contract.ODOM_FRAME
        return msg

    def odom() -> Odometry:
        msg = Odometry()
        msg.header.stamp, msg.header.frame_id = stamp(), contract.ODOM_FRAME
        return msg

    def markers() -> MarkerArray:
        return MarkerArray(markers=[Marker(id=i) for i in range(6)])

    def diag() -> DiagnosticArray:
        return diagnostics.array(stamp(), [diagnostics.status('bench', diagnostics.OK, 'ok')])

    plan = [  # topic, type, QoS, rate (Hz), factory
        (contract.JOINT_STATES, JointState, qos.STATES, args.states_hz, joint_state),
        (contract.JOINT_TARGETS, JointState, qos.COMMANDS, args.targets_hz, target),
        (contract.SERVO_COMMANDS, UInt8MultiArray, qos.COMMANDS, args.targets_hz,
         lambda: UInt8MultiArray(data=bytes(range(12)))),
        (contract.BODY_POSES, PoseArray, qos.OUTPUTS, args.poses_hz, poses),
        (contract.ODOM, Odometry, qos.OUTPUTS, args.poses_hz, odom),
        (contract.MARKERS, MarkerArray, qos.OUTPUTS, args.markers_hz, markers),
        (contract.DIAGNOSTICS, DiagnosticArray, qos.DIAGNOSTICS, 1.0, diag),
    ]
    plan = [p for p in plan if p[3] > 0]
    publishers = [node.create_publisher(t, name, profile) for name, t, profile, _, _ in plan]
    deadline = time.monotonic() + 30.0
    while any(p.get_subscription_count() == 0 for p in publishers):
        if time.monotonic() > deadline:
            sys.exit('bench publisher: the recorder did not subscribe within 30 s')
        time.sleep(0.05)
    time.sleep(0.5)  # let the reliable connections settle before the clock starts
    print('ready', flush=True)
    counts = {node.resolve_topic_name(p[0]): 0 for p in plan}
    names = list(counts)
    periods = [1.0 / p[3] for p in plan]
    start = time.monotonic()
    due = [start] * len(plan)
    end = start + args.duration
    cpu0 = time.process_time()
    while True:
        now = time.monotonic()
        if now >= end:
            break
        for i, (_, _, _, _, make) in enumerate(plan):
            while due[i] <= now and due[i] < end:
                publishers[i].publish(make())
                counts[names[i]] += 1
                due[i] += periods[i]
        time.sleep(max(0.0, min(due) - time.monotonic()))
    elapsed = time.monotonic() - start
    print(json.dumps({'published': counts, 'elapsed_s': elapsed,
                      'cpu_s': time.process_time() - cpu0}), flush=True)
    time.sleep(1.0)  # keep the writers alive while the last samples are acknowledged
    node.destroy_node()
    rclpy.try_shutdown()


def wait_for(predicate, timeout_s: float, what: str) -> None:
    """Poll predicate until true; SystemExit naming what after timeout_s."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            sys.exit(f'benchmark: timed out waiting for {what}')
        time.sleep(0.05)


def run_benchmark(args: argparse.Namespace) -> dict:
    """Recorder + publisher processes; returns the numbers."""
    from snake_msgs_py.bag import BagReader
    from snake_msgs_py.testing import NodeProcess, isolated_env

    env = isolated_env()
    work = Path(tempfile.mkdtemp(prefix='record_load-'))
    bag = work / 'bag'
    recorder = NodeProcess(
        [sys.executable, '-m', 'snake_msgs_py.recorder.node', '--ros-args', '-r',
         f'__ns:={NAMESPACE}', '-p', f'output:={bag}', '-p', f'compression:={args.compression}',
         '-p', f'executor:={args.executor}'],
        env, name='recorder', workdir=work)
    wait_for(lambda: 'recording' in recorder.stderr() or not recorder.alive(), 60.0,
             'the recorder to start')
    publisher = NodeProcess(
        [sys.executable, __file__, '--publisher', '--duration', str(args.duration),
         '--states-hz', str(args.states_hz), '--targets-hz', str(args.targets_hz),
         '--poses-hz', str(args.poses_hz), '--markers-hz', str(args.markers_hz)],
        env, name='publisher', workdir=work)
    load_before = os.getloadavg()
    wait_for(lambda: not publisher.alive() or 'ready' in publisher.stdout(), 60.0,
             'the publisher to start')
    rec_cpu0 = cpu_seconds(recorder.proc.pid)
    t0 = time.monotonic()
    wait_for(lambda: not publisher.alive(), args.duration + 120.0, 'the publisher to finish')
    wall = time.monotonic() - t0
    rec_cpu = cpu_seconds(recorder.proc.pid) - rec_cpu0
    load_after = os.getloadavg()
    if publisher.stop() != 0:
        sys.exit(f'benchmark: the publisher failed: {publisher.stderr()}')
    result = json.loads(publisher.stdout().strip().splitlines()[-1])
    time.sleep(2.0)  # the recorder drains its queues (benchmark only; tests never sleep)
    code = recorder.stop(signal.SIGINT, timeout_s=60.0)
    if code != 0:
        sys.exit(f'benchmark: the recorder exited with {code}: {recorder.stderr()}')
    reader = BagReader(bag)
    recorded = {t.name: t.message_count for t in reader.topics.values()}
    # /diagnostics also holds the recorder's own reports: count only the publisher's.
    own = 0
    for _, msg in reader.decoded(['/diagnostics']):
        own += not any(s.name == 'bench' for s in msg.status)
    recorded['/diagnostics'] = recorded.get('/diagnostics', 0) - own
    published = result['published']
    size = reader.file_path.stat().st_size
    payload = sum(len(m.data) for m in reader.messages())
    total_recorded = sum(recorded.get(t, 0) for t in published)
    return {
        'duration_s': args.duration,
        'publisher_elapsed_s': round(result['elapsed_s'], 3),
        'rates_hz': {'joint_states': args.states_hz, 'joint_targets': args.targets_hz,
                     'servo_commands': args.targets_hz, 'body_poses': args.poses_hz,
                     'odom': args.poses_hz, 'markers': args.markers_hz, 'diagnostics': 1.0},
        'topics': {t: {'published': n, 'recorded': recorded.get(t, 0),
                       'lost': n - recorded.get(t, 0)} for t, n in published.items()},
        'recorder_own_diagnostics': own,
        'messages_published': sum(published.values()),
        'messages_recorded': total_recorded,
        'recorder_cpu_core_fraction': round(rec_cpu / wall, 3),
        'publisher_cpu_core_fraction': round(result['cpu_s'] / result['elapsed_s'], 3),
        'recorder_cpu_per_message_us': round(1e6 * rec_cpu / max(1, total_recorded), 1),
        'file_bytes': size,
        'file_bytes_per_message': round(size / max(1, reader.message_count), 1),
        'payload_bytes_per_message': round(payload / max(1, reader.message_count), 1),
        'compression': args.compression,
        'executor': args.executor,
        'chunks': reader.chunk_count,
        'load_average_1min_before_after': [round(load_before[0], 2), round(load_after[0], 2)],
        'cpus': os.cpu_count(),
        'bag': str(bag),
    }


def main() -> None:
    """Parse arguments; run either the publisher side or the whole benchmark."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=60.0, help='seconds of publishing')
    parser.add_argument('--states-hz', type=float, default=1000.0)
    parser.add_argument('--targets-hz', type=float, default=100.0)
    parser.add_argument('--poses-hz', type=float, default=50.0)
    parser.add_argument('--markers-hz', type=float, default=10.0)
    parser.add_argument('--compression', default='zstd', choices=['none', 'zstd', 'lz4'])
    parser.add_argument('--executor', default='events', choices=['events', 'python'],
                        help="the recorder's executor parameter (default events, the recorder's own)")
    parser.add_argument('--json', help='also write the numbers to this file')
    parser.add_argument('--publisher', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publisher:
        run_publisher(args)
        return
    numbers = run_benchmark(args)
    text = json.dumps(numbers, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + '\n')


if __name__ == '__main__':
    main()
