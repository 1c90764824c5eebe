#!/usr/bin/env python3
"""The floors under the driver's latency: the DDS hop alone, and the pseudo-terminal (a benchmark script).

The floor under the servo driver's latency (bench_servo.py): the same message type, QoS
and topic as joint_targets, published from this process as bench_servo.py does, received
by a bare rclpy subscriber on rclpy's EventsExecutor that does nothing else, (1) in its own
process (as servo_driver runs by default), (2) the same with an 8 ms timer like the
driver's serial service, (3) in this process (one context, the subscriber spun by another
thread, as in scripts/run.sh --one-process). And (4) the pseudo-terminal: a 16-byte write
(pyserial, as the driver writes) to a bare reader process in select(), as board_sim reads.
(5) The whole chain at once, the floor of bench_servo's latency: a forwarder process that
writes a move's 16 bytes to a pseudo-terminal for each target, straight from a subscription
or through the driver's intake and CDR read, to a bare reader, with the wire time added.
Times are CLOCK_MONOTONIC, shared by the processes. Prints median, p90 and p99 in ms.

  source scripts/env.sh && python src/snake_servo_driver/benchmarks/dds_hop.py [--n 200]
"""

from __future__ import annotations

import argparse
import math
import signal
import statistics
import sys
import threading
import time
from pathlib import Path
from typing import Any

import rclpy
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import JointState

from snake_msgs_py import contract, messages, qos
from snake_msgs_py.testing import NodeProcess, isolated_env, wait_until


# What a forwarder writes per target: four 4-byte SC16A frames, as the driver's move.
FRAMES = bytes((0x41, 0x0c, 0x2b, 0x3f)) * 4


def _subscriber(context: rclpy.Context, times: list[float], timer_s: float) -> rclpy.node.Node:
    node = rclpy.create_node('hop_sub', context=context)
    node.create_subscription(JointState, contract.JOINT_TARGETS, lambda _m: times.append(time.monotonic()),
                             qos.COMMANDS)
    if timer_s > 0:
        node.create_timer(timer_s, lambda: None)
    return node


def _forwarder(context: rclpy.Context, times: list[float], port_path: str, through_intake: bool) -> Any:
    """A node that writes FRAMES to the port for each target: straight from a subscription
    (rclpy's deserialisation), or as the driver takes them (its intake, size check and CDR read)."""
    import serial

    from snake_msgs_py.intake import Intake
    port = serial.Serial(port_path, 115200, timeout=0, write_timeout=0)
    node = rclpy.create_node('hop_sub', context=context)

    def forward() -> None:
        port.write(FRAMES)
        times.append(time.monotonic())

    def on_batch(batch: list[bytes]) -> None:
        for raw in batch:
            messages.read_serialised_joint_state(raw, 'joint_targets')
        forward()
    if through_intake:
        intake = Intake(node)
        intake.subscribe(JointState, contract.JOINT_TARGETS, 0.005, on_batch, keep=10)
        node.intake = intake   # kept alive with the node
    else:
        node.create_subscription(JointState, contract.JOINT_TARGETS, lambda _m: forward(), qos.COMMANDS)
    node.create_timer(0.008, lambda: None)
    return node


def sub_main(out: str, timer_s: float, forward: str | None, through_intake: bool) -> None:
    """Child: subscribe (and forward to the port ``forward``) until SIGINT, then write the callback times to ``out``."""
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    context = rclpy.Context()
    rclpy.init(context=context)
    times: list[float] = []
    if forward:
        node = _forwarder(context, times, forward, through_intake)
    else:
        node = _subscriber(context, times, timer_s)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    print('ready', flush=True)
    while not stop.is_set():
        executor.spin_once(0.1)
    if hasattr(node, 'intake'):
        node.intake.close()
    Path(out).write_text('\n'.join(repr(t) for t in times))


def pty_reader_main(fd: int) -> None:
    """Child: timestamp every chunk read from the pseudo-terminal master ``fd`` until b'Q'."""
    import os
    import select
    out = []
    while True:
        ready, _, _ = select.select([fd], [], [], 0.05)
        if ready:
            data = os.read(fd, 4096)
            t = time.monotonic()
            if data.endswith(b'Q'):
                break
            out.append(t)
    print(' '.join(repr(x) for x in out), flush=True)


def pty_case(n: int, period_s: float) -> str:
    """Write end -> a bare reader's timestamp over a raw pseudo-terminal, as _stats()."""
    import os
    import subprocess
    import tty
    import serial
    master, slave = os.openpty()
    tty.setraw(slave)
    child = subprocess.Popen([sys.executable, __file__, '--pty-reader', str(master)], pass_fds=[master],
                             stdout=subprocess.PIPE, text=True)
    time.sleep(0.5)
    port = serial.Serial(os.ttyname(slave), 115200, timeout=0, write_timeout=0)
    sent = []
    for _ in range(n):
        port.write(bytes((0x41, 0x0c, 0x2b, 0x3f)) * 4)
        sent.append(time.monotonic())
        time.sleep(period_s)
    port.write(b'Q')
    got = [float(x) for x in child.communicate(timeout=10)[0].split()]
    port.close()
    os.close(slave)
    os.close(master)
    return _stats(_pair(sent, got))


def forward_case(node: rclpy.node.Node, pub: Any, work: Path, env: dict[str, str], n: int,
                 period_s: float, through_intake: bool) -> str:
    """Publish -> a forwarder process writes FRAMES -> a bare reader's timestamp; with the
    wire time added, as a ratio to it at 115200 and 9600 baud (bench_servo's latency floor)."""
    import os
    import subprocess
    import tty
    master, slave = os.openpty()
    tty.setraw(slave)
    reader = subprocess.Popen([sys.executable, __file__, '--pty-reader', str(master)], pass_fds=[master],
                              stdout=subprocess.PIPE, text=True)
    out = work / f'forward-{through_intake}.txt'
    command = [sys.executable, __file__, '--sub', str(out), '0', '--forward', os.ttyname(slave)]
    child = NodeProcess(command + (['--intake'] if through_intake else []), env, 'hop_sub', work)
    wait_until(lambda: 'ready' in child.stdout(), 30, 'forwarder')
    wait_until(lambda: pub.get_subscription_count() > 0, 30, 'subscription')
    time.sleep(0.5)
    sent = _publish_all(node, pub, n, period_s)
    time.sleep(0.3)
    child.stop(signal.SIGINT)
    os.write(slave, b'Q')
    got = [float(x) for x in reader.communicate(timeout=10)[0].split()]
    os.close(slave)
    os.close(master)
    lat = _pair(sent, got)
    median_s = statistics.median(lat)
    ratios = ', '.join(f'{(median_s + len(FRAMES) * 10 / baud) / (len(FRAMES) * 10 / baud):.2f} × at {baud}'
                       for baud in (115200, 9600))
    return f'{_stats(lat)}; median + wire / wire: {ratios}'


def _stats(lat: list[float]) -> str:
    lat = sorted(x * 1e3 for x in lat)
    q = lambda p: lat[min(len(lat) - 1, math.ceil(p * len(lat)) - 1)]   # noqa: E731
    return f'n {len(lat)}, median {statistics.median(lat):.3f} ms, p90 {q(0.9):.3f}, p99 {q(0.99):.3f}'


def _publish_all(node: rclpy.node.Node, pub, n: int, period_s: float) -> list[float]:
    sent = []
    for k in range(n):
        msg = messages.joint_state(node.get_clock().now().to_msg(), contract.JOINT_NAMES,
                                   [0.1 * (k % 7)] * 4, [1.0] * 4)
        t = time.monotonic()
        pub.publish(msg)
        sent.append(t)
        time.sleep(period_s)
    return sent


def _pair(sent: list[float], got: list[float]) -> list[float]:
    # Each callback time belongs to the latest publish before it (messages are 50 ms apart).
    out = []
    for t in got:
        before = [s for s in sent if s <= t]
        if before:
            out.append(t - before[-1])
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--n', type=int, default=200, help='messages per case')
    p.add_argument('--period-s', type=float, default=0.05, help='between messages')
    p.add_argument('--sub', nargs=2, metavar=('OUT', 'TIMER_S'), help=argparse.SUPPRESS)
    p.add_argument('--pty-reader', type=int, help=argparse.SUPPRESS)
    p.add_argument('--forward', help=argparse.SUPPRESS)
    p.add_argument('--intake', action='store_true', help=argparse.SUPPRESS)
    opts = p.parse_args(argv)
    if opts.pty_reader is not None:
        pty_reader_main(opts.pty_reader)
        return
    if opts.sub:
        sub_main(opts.sub[0], float(opts.sub[1]), opts.forward, opts.intake)
        return
    import tempfile
    work = Path(tempfile.mkdtemp(prefix='dds-hop-'))
    env = isolated_env()   # a claimed domain: no cross-talk with other runs on this machine
    domain = int(env['ROS_DOMAIN_ID'])
    import os
    os.environ.update(env)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('hop_pub', context=context)
    pub = node.create_publisher(JointState, contract.JOINT_TARGETS, qos.COMMANDS)
    for label, timer_s in (('own process, bare', 0.0), ('own process, 8 ms timer', 0.008)):
        out = work / f'times-{timer_s}.txt'
        child = NodeProcess([sys.executable, __file__, '--sub', str(out), str(timer_s)], env, 'hop_sub', work)
        wait_until(lambda: 'ready' in child.stdout(), 30, 'subscriber')
        wait_until(lambda: pub.get_subscription_count() > 0, 30, 'subscription')
        time.sleep(0.5)
        sent = _publish_all(node, pub, opts.n, opts.period_s)
        time.sleep(0.3)
        child.stop(signal.SIGINT)
        got = [float(x) for x in out.read_text().split()]
        print(f'{label}: {_stats(_pair(sent, got))}', flush=True)
    for label, through_intake in (('a bare forwarder', False), ('a forwarder through the intake', True)):
        print(f'{label}: {forward_case(node, pub, work, env, opts.n, opts.period_s, through_intake)}',
              flush=True)
    times: list[float] = []
    sub = _subscriber(context, times, 0.008)
    executor = EventsExecutor(context=context)
    executor.add_node(sub)
    stop = threading.Event()
    thread = threading.Thread(target=lambda: [executor.spin_once(0.1) for _ in iter(stop.is_set, True)],
                              daemon=True)
    thread.start()
    wait_until(lambda: pub.get_subscription_count() > 1 or times or True, 5, 'local subscription')
    time.sleep(0.5)
    sent = _publish_all(node, pub, opts.n, opts.period_s)
    time.sleep(0.3)
    stop.set()
    thread.join(2)
    print(f'one process (8 ms timer): {_stats(_pair(sent, times))}', flush=True)
    context.try_shutdown()
    print(f'pseudo-terminal, write -> reader: {pty_case(opts.n, opts.period_s / 5)}', flush=True)


if __name__ == '__main__':
    main()
