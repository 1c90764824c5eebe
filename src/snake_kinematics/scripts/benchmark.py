#!/usr/bin/env python3
"""Benchmark of the kinematics: pose updates per second and the node's CPU share at 1 kHz.

1. Body-shape pose updates per second for 5 and 50 links: a plain per-link Python loop
   (the baseline, measured in the same run), body.link_poses one vector at a time, and
   body.link_poses batched (many θ vectors in one numpy call). Reported as ratios to the loop.
2. World-motion step solve time (friction.py), per step, for 5 links.
3. Per-message work of the node without transport (validate + shape + the three output
   messages) and, end to end, the kinematics node as a process fed 1 kHz joint_states along
   the Table 1 gait at 95 °/s: its CPU time over wall time (from /proc) and how many
   messages it answered.

Writes src/snake_kinematics/BENCHMARKS.md. Run:
  source scripts/env.sh && python src/snake_kinematics/scripts/benchmark.py [--seconds 5]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from snake_kinematics import body, chassis, friction, ros_output, world

ROOT = Path(__file__).resolve().parents[3]
OUT = ROOT / 'src' / 'snake_kinematics' / 'BENCHMARKS.md'
L = 0.05

TABLE1_DEG = np.array([(-45, 45, -45, 45), (-3, 19, -30, 38), (35, -25, 13, 3), (45, -45, 45, -45),
                       (1, -17, 28, -37), (-36, 27, -16, 0), (-45, 45, -45, 45)], dtype=float)


def loop_poses(theta: list[float], l: float) -> list[tuple[float, float, float]]:
    """Baseline: link poses with a plain per-link Python loop (same convention as body.py)."""
    x, y, yaw = 0.0, 0.0, 0.0
    out = [(x, y, yaw)]
    for t in theta:
        x -= l * math.cos(yaw)
        y -= l * math.sin(yaw)
        yaw += t
        x -= l * math.cos(yaw)
        y -= l * math.sin(yaw)
        out.append((x, y, yaw))
    return out


def rate(fn, min_time_s: float = 0.5) -> float:
    """Calls of fn per second (repeated until min_time_s has passed)."""
    n, start = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        elapsed = time.perf_counter() - start
        if elapsed >= min_time_s:
            return n / elapsed


def shape_rates(links: int, batch: int = 1000) -> dict[str, float]:
    """Pose updates (one whole body each) per second, three ways."""
    rng = np.random.default_rng(0)
    theta = rng.uniform(-0.7, 0.7, size=(batch, links - 1))
    one = theta[0]
    one_list = one.tolist()
    np.testing.assert_allclose(np.array(loop_poses(one_list, L)), body.link_poses(one, L), atol=1e-12)
    return {
        'loop': rate(lambda: loop_poses(one_list, L)),
        'numpy one at a time': rate(lambda: body.link_poses(one, L)),
        'numpy batched': rate(lambda: body.link_poses(theta, L)) * batch,
    }


def gait_samples(rate_hz: float, speed_deg_s: float = 95.0) -> np.ndarray:
    """Joint vectors (rad) along the Table 1 gait, the largest move of each row at speed_deg_s."""
    rows = np.radians(TABLE1_DEG)
    out = []
    for a, b in zip(rows[:-1], rows[1:]):
        duration = math.radians(np.max(np.abs(np.degrees(b - a)))) / math.radians(speed_deg_s)
        n = max(1, int(round(duration * rate_hz)))
        for k in range(n):
            out.append(a + (b - a) * k / n)
    return np.array(out)


def solve_time_ms() -> tuple[float, int]:
    """Mean world-motion step time (ms) over one Table 1 cycle with 2° steps (the node's default)."""
    model = world.WorldModel(4, body.CrossGeometry(L), friction.Friction(), max_step_rad=math.radians(2))
    rows = np.radians(TABLE1_DEG)
    model.reset(rows[0])
    start = time.perf_counter()
    for row in rows[1:]:
        model.update(row)
    return 1e3 * (time.perf_counter() - start) / model.state.steps, model.state.steps


def per_message_us(min_time_s: float = 1.0) -> float:
    """Node work per joint_states without transport: validate, preview shape, build the three outputs (µs)."""
    from builtin_interfaces.msg import Time

    from snake_msgs_py import contract, messages

    model = world.WorldModel(4, body.CrossGeometry(L))
    model.reset(np.radians(TABLE1_DEG[0]))
    msg = messages.joint_state(Time(sec=1), contract.JOINT_NAMES, np.radians(TABLE1_DEG[0]).tolist())
    stamp = Time(sec=1)
    tracker, twist = chassis.ChassisTracker(), chassis.TwistEstimator()
    drift = chassis.DriftModel(chassis.DriftRates(0.003, 4e-4, 0.01, 0.2))
    clock = iter(range(10 ** 12))
    markers: list = [None]   # the node updates the markers it sent last in place

    def work() -> None:
        joints = messages.read_joint_state(msg, contract.JOINT_NAMES, limit_rad=1.0)
        model.pending(joints.positions)
        poses = model.preview(joints.positions)
        ros_output.pose_array(stamp, 'odom', poses)
        pose = tracker.update(poses)
        velocity = twist.update(1e-3 * next(clock), pose)
        drift.update(pose)
        ros_output.odometry(stamp, 'odom', 'base_link', pose, velocity, drift.pose_covariance(),
                            drift.twist_covariance(velocity))
        markers[0] = ros_output.markers(stamp, 'odom', poses, model.geometry, model.state.gripping,
                                        model.state.path, markers[0])

    return 1e6 / rate(work, min_time_s)


def callback_cpu(rate_hz: float = 1000.0, count: int = 5000) -> dict[str, float]:
    """The node's joint_states callback called directly (no transport): CPU per message and solve share."""
    import rclpy
    from builtin_interfaces.msg import Time

    from snake_msgs_py import contract, messages
    from snake_kinematics.node import KinematicsNode

    samples = gait_samples(rate_hz)
    step_ns = int(1e9 / rate_hz)
    msgs = [messages.joint_state(Time(sec=10 + (k * step_ns) // 10**9, nanosec=(k * step_ns) % 10**9),
                                 contract.JOINT_NAMES, samples[k % len(samples)].tolist())
            for k in range(count)]
    rclpy.init(args=['--ros-args', '--log-level', 'warn'])
    node = KinematicsNode()
    node._process_gate.period_s = 0.0   # every message processed, as a 1 kHz+ limit would
    try:
        start = time.process_time()
        for m in msgs:
            node._keep_newest(m)
        cpu = time.process_time() - start
        solves, solve_s = node._solves, node._solve_s
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return {'us_per_msg': 1e6 * cpu / count, 'solves_per_s': solves * rate_hz / count,
            'solve_ms': 1e3 * solve_s / max(1, solves), 'solve_share': solve_s / cpu if cpu else 0.0}


def reject_us() -> dict[str, tuple[float, float]]:
    """Per hostile joint_states: the node's reject from its serialised bytes (µs), and what rclpy's deserialize_message of them costs (µs)."""
    import array

    import rclpy
    from builtin_interfaces.msg import Time
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    from snake_msgs_py import contract, messages
    from snake_kinematics.node import KinematicsNode

    stamp = Time(sec=1)
    big = array.array('d', bytes(8 * 10 ** 6))
    arrays = messages.joint_state(stamp, contract.JOINT_NAMES, [])
    arrays.position = big
    arrays.velocity = big
    hostile = {
        '10^5 duplicate names': messages.joint_state(stamp, ['joint_1'] * 10 ** 5, [0.0] * 10 ** 5),
        '10^5 unique names': messages.joint_state(stamp, [f'j{i}' for i in range(10 ** 5)], [0.0] * 10 ** 5),
        '10^6-element arrays': arrays,
        '1 MB name': messages.joint_state(stamp, ['n' * 10 ** 6, *contract.JOINT_NAMES[1:]], [0.0] * 4),
        '1 MB frame_id': messages.joint_state(stamp, contract.JOINT_NAMES, [0.0] * 4, frame_id='f' * 10 ** 6),
    }
    rclpy.init(args=['--ros-args', '--log-level', 'error'])
    node = KinematicsNode()
    out = {}
    try:
        for name, msg in hostile.items():
            data = serialize_message(msg)
            start = time.perf_counter()
            deserialize_message(data, JointState)
            deserialize = time.perf_counter() - start
            rejected = node._rejected
            start = time.perf_counter()
            node._on_joint_states([data])   # the intake's hand-over: size, CDR read, checks
            reject = time.perf_counter() - start
            assert node._rejected == rejected + 1, name
            out[name] = (1e6 * reject, 1e6 * deserialize)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return out


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process (s), from /proc."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def end_to_end(seconds: float, rate_hz: float = 1000.0, params: tuple[str, ...] = ()) -> dict[str, float]:
    """The kinematics node as a process, fed rate_hz joint_states; its CPU share and answers."""
    import rclpy
    from geometry_msgs.msg import PoseArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import MarkerArray

    from snake_msgs_py import contract, messages, qos, testing

    env = testing.isolated_env()
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    exe = shutil.which('kinematics')
    argv = ([exe] if exe else [sys.executable, '-m', 'snake_kinematics.node']) + ['--ros-args', '-r', '__ns:=/bench']
    for p in params:
        argv += ['-p', p]
    samples = gait_samples(rate_hz)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('kinematics_bench', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    answers: list[int] = []
    markers: list[int] = []
    node.create_subscription(PoseArray, f'/bench/{contract.BODY_POSES}', lambda m: answers.append(1),
                             qos.for_topic(contract.BODY_POSES))
    node.create_subscription(MarkerArray, f'/bench/{contract.MARKERS}', lambda m: markers.append(1),
                             qos.for_topic(contract.MARKERS))
    pub = node.create_publisher(JointState, f'/bench/{contract.JOINT_STATES}',
                                qos.for_topic(contract.JOINT_STATES))
    proc = testing.NodeProcess(argv, env)
    try:
        def ready():
            pub.publish(messages.joint_state(node.get_clock().now().to_msg(), contract.JOINT_NAMES,
                                             samples[0].tolist()))
            executor.spin_once(timeout_sec=0.05)
            return answers
        testing.wait_until(ready, 60.0, 'the kinematics node to answer')
        answers.clear()
        markers.clear()
        cpu0, wall0 = cpu_seconds(proc.proc.pid), time.monotonic()
        sent, period = 0, 1.0 / rate_hz
        next_t = time.monotonic()
        while time.monotonic() - wall0 < seconds:
            theta = samples[sent % len(samples)]
            pub.publish(messages.joint_state(node.get_clock().now().to_msg(), contract.JOINT_NAMES,
                                             theta.tolist()))
            sent += 1
            next_t += period
            while True:
                executor.spin_once(timeout_sec=0.0)
                if time.monotonic() >= next_t:
                    break
        wall = time.monotonic() - wall0
        cpu = cpu_seconds(proc.proc.pid) - cpu0
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and len(answers) < sent:
            executor.spin_once(timeout_sec=0.05)
    finally:
        proc.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return {'sent': sent, 'answered': len(answers), 'markers': len(markers), 'wall_s': wall,
            'rate_hz': sent / wall, 'cpu_share': cpu / wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=5.0, help='end-to-end run length')
    parser.add_argument('--no-node', action='store_true', help='skip the end-to-end node run')
    args = parser.parse_args()
    lines = ['# Kinematics benchmarks', '',
             f'Generated by `src/snake_kinematics/scripts/benchmark.py` on {platform.node()} '
             f'({os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start, '
             f'Python {platform.python_version()}, numpy {np.__version__}). The machine is shared, '
             'so absolute numbers vary; the ratios are measured in the same run.', '',
             '## Body shape: pose updates per second (one whole body per update)', '',
             '| links | plain Python loop | numpy one at a time | numpy batched (1000) '
             '| one at a time / loop | batched / loop |', '|---|---|---|---|---|---|']
    for links in (5, 50):
        r = shape_rates(links)
        lines.append(f'| {links} | {r["loop"]:.0f} | {r["numpy one at a time"]:.0f} | '
                     f'{r["numpy batched"]:.0f} | {r["numpy one at a time"] / r["loop"]:.2f} | '
                     f'{r["numpy batched"] / r["loop"]:.1f} |')
        print(lines[-1], flush=True)
    ms, steps = solve_time_ms()
    us = per_message_us()
    lines += ['', '## World motion and the node\'s per-message work', '',
              f'- World-motion step (5 links, node default 2° steps, one Table 1 cycle = {steps} steps): '
              f'{ms:.2f} ms per step.',
              f'- Building all outputs for one joint_states without transport (validate, shape, '
              f'PoseArray + Odometry + MarkerArray, i.e. with no rate limit): {us:.0f} µs.',
              ]
    cb = callback_cpu()
    lines.append(f'- The node\'s joint_states callback and process tick called directly with 1 kHz samples of the gait '
                 f'(no transport): {cb["us_per_msg"]:.0f} µs CPU per message = '
                 f'{cb["us_per_msg"] / 10:.0f}% of a core at 1 kHz; world-motion solves '
                 f'{cb["solves_per_s"]:.0f}/s at {cb["solve_ms"]:.2f} ms are '
                 f'{100 * cb["solve_share"]:.0f}% of it.')
    print('\n'.join(lines[-4:]), flush=True)
    rejects = reject_us()
    lines.append('- Hostile joint_states, refused by their sizes first thing in the callback: '
                 + '; '.join(f'{name} {r:.0f} µs (deserialize_message of it alone: {d:.0f} µs)'
                             for name, (r, d) in rejects.items()) + '.')
    print(lines[-1], flush=True)
    if not args.no_node:
        configs = [
            ('node defaults: events executor, joint_states through the intake (the newest a slot), processed at '
             '100 Hz, world_step_rad 2°, body_poses/odom ≤ 100 Hz, markers ≤ 10 Hz', ()),
            ('defaults on the Python executor', ('executor:=python',)),
            ('defaults but processed at 200 Hz, outputs ≤ 200 / 50 Hz',
             ('process_rate_hz:=200.0', 'max_output_rate_hz:=200.0', 'max_markers_rate_hz:=50.0')),
            ('light: processed at 50 Hz, outputs ≤ 50 / 10 Hz, world_step_rad 2°',
             ('process_rate_hz:=50.0', 'max_output_rate_hz:=50.0', 'max_markers_rate_hz:=10.0')),
            ('light, world_step_rad 4° (world motion 1.8% off the 2° result per cycle)',
             ('process_rate_hz:=50.0', 'max_output_rate_hz:=50.0', 'max_markers_rate_hz:=10.0',
              f'world_step_rad:={math.radians(4.0)}')),
            ('floor: receive only (no solves: world_step_rad 20°; processed at 20 Hz, outputs ≤ 10 / 5 Hz)',
             (f'world_step_rad:={math.radians(20.0)}', 'process_rate_hz:=20.0',
              'max_output_rate_hz:=10.0', 'max_markers_rate_hz:=5.0')),
        ]
        lines += ['', '## End to end: the node process fed 1 kHz joint_states', '',
                  'joint_states along the Table 1 gait at 95 °/s from a Python publisher in this '
                  'process; node CPU = utime + stime of the node process over the wall time (/proc). '
                  'The node takes the newest one at process_rate_hz (the world motion is solved in '
                  'whole world_step_rad steps, tested to agree within 0.3% of a cycle\'s travel '
                  'with processing every message); outputs are rate-limited by the two '
                  'max_*_rate_hz parameters.', '',
                  '| configuration | sent | achieved rate (Hz) | body_poses received | markers received '
                  '| node CPU (% of a core) |',
                  '|---|---|---|---|---|---|']
        shares = []
        for name, params in configs:
            e = end_to_end(args.seconds, params=params)
            shares.append(e['cpu_share'])
            lines.append(f'| {name} | {e["sent"]} | {e["rate_hz"]:.0f} | {e["answered"]} | '
                         f'{e["markers"]} | {100 * e["cpu_share"]:.1f} |')
            print(lines[-1], flush=True)
        verdict = 'met' if shares[0] < 0.10 else 'NOT met'
        lines += ['', f'Goal "keeps up with 1 kHz joint states using under 10% of a core": {verdict} '
                  f'with the defaults ({100 * shares[0]:.1f}%, on the Python executor '
                  f'{100 * shares[1]:.1f}% in this run); lightest configuration with 2° '
                  f'steps {100 * shares[3]:.1f}%, with 4° steps {100 * shares[4]:.1f}%, receive '
                  f'floor {100 * shares[5]:.1f}%. World-motion solves cost about '
                  f'{cb["solves_per_s"] * cb["solve_ms"] / 10:.0f}% of a core at 2° steps '
                  f'({cb["solves_per_s"]:.0f}/s × {cb["solve_ms"]:.2f} ms) whatever the message rate.']
    OUT.write_text('\n'.join(lines) + '\n')
    print(OUT)


if __name__ == '__main__':
    main()
