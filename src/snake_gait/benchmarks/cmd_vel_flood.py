#!/usr/bin/env python3
"""Benchmark: the gait planner's CPU under a cmd_vel flood, as a ratio to the same graph without it.

Graph: board_sim + servo_driver + gait_planner (control:=cmd_vel), driven by a teleop-like
publisher in this process (linear.x 0.02 m/s at 10 Hz). Windows of --window-s seconds
each, in this order: quiet, flood, quiet. During the flood, --floods processes each publish
the same Twist on cmd_vel as fast as they can. The planner's CPU is its utime + stime from
/proc/<pid>/stat over each window, as a share of one core; the result is the flood window's
share over the mean of the two quiet ones, with the flood's message rate (each flooder
counts what it published) and the load average. Per window also the gait rows the planner
published (does it keep driving?), and after the flood how long its CPU took to fall back
under twice its first quiet share (``drain_s``: an executor that queues one event per message
works off the flood after it ended). Run from the repository root with the venv:

    python src/snake_gait/benchmarks/cmd_vel_flood.py [--window-s 20] [--floods 3] [--out FILE.json]
    python src/snake_gait/benchmarks/cmd_vel_flood.py --param executor:=python

``--gait-src DIR`` puts a snake_gait source tree first on the planner's PYTHONPATH (another
commit exported with ``git archive``, to compare before and after in one session).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

import rclpy
from geometry_msgs.msg import Twist
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from sensor_msgs.msg import JointState

from snake_msgs_py import contract, qos
from snake_msgs_py.testing import NodeProcess, isolated_env, wait_until

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cycle_time import _python_cmd, cpu_s  # noqa: E402  (the same benchmarks directory)

TELEOP_HZ = 10.0
SPEED_M_S = 0.02

# One flooding publisher: the same Twist as fast as it can until SIGINT/SIGTERM, then the
# count and the seconds on stdout.
FLOODER = r'''
import signal, sys, time
import rclpy
from geometry_msgs.msg import Twist
from snake_msgs_py import contract, qos
stop = []
signal.signal(signal.SIGINT, lambda *a: stop.append(1))
signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
rclpy.init()
node = rclpy.create_node('flooder')
pub = node.create_publisher(Twist, contract.CMD_VEL, qos.for_topic(contract.CMD_VEL))
msg = Twist()
msg.linear.x = float(sys.argv[1])
while pub.get_subscription_count() == 0 and not stop:
    time.sleep(0.01)
n, t0 = 0, time.monotonic()
while not stop:
    pub.publish(msg)
    n += 1
print(n, time.monotonic() - t0, flush=True)
'''


class Teleop:
    """This process's rclpy side: the 10 Hz driving command and a count of joint_targets."""

    def __init__(self, env: dict[str, str]) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(env['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('bench_teleop', context=self.context)
        self.targets = 0
        self._pub = self.node.create_publisher(Twist, contract.CMD_VEL, qos.for_topic(contract.CMD_VEL))
        self.node.create_subscription(JointState, contract.JOINT_TARGETS, self._on_target,
                                      qos.for_topic(contract.JOINT_TARGETS))
        self.node.create_timer(1.0 / TELEOP_HZ, self._drive)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_target(self, msg: JointState) -> None:
        self.targets += 1

    def _drive(self) -> None:
        msg = Twist()
        msg.linear.x = SPEED_M_S
        self._pub.publish(msg)

    def _spin(self) -> None:
        try:
            self._executor.spin()
        except ExternalShutdownException:
            pass

    def close(self) -> None:
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5.0)


def window(pid: int, seconds: float) -> float:
    """The process's CPU over the next ``seconds`` as a share of one core."""
    t0, c0 = time.monotonic(), cpu_s(pid)
    time.sleep(seconds)   # a measurement window, not synchronisation
    return (cpu_s(pid) - c0) / (time.monotonic() - t0)


def drain_s(pid: int, below: float, limit_s: float = 60.0, step_s: float = 0.5) -> float:
    """Seconds until the process's CPU over a step is under ``below`` (a share), at most limit_s."""
    start = time.monotonic()
    while time.monotonic() - start < limit_s:
        if window(pid, step_s) < below:
            break
    return time.monotonic() - start


def run(args: argparse.Namespace) -> dict[str, object]:
    env = isolated_env()
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    procs: list[NodeProcess] = []
    teleop = None
    try:
        board = NodeProcess(_python_cmd('snake_servo_driver.sim.sc16a_sim'), env, name='board_sim')
        procs.append(board)
        port = wait_until(lambda: board.stdout().split('\n')[0].strip()
                          if '\n' in board.stdout() else None, 30.0, 'the board_sim pty path')
        procs.append(NodeProcess(_python_cmd('snake_servo_driver.node') + [
            '--ros-args', '-p', f'port:={port}'], env, name='servo_driver'))
        planner_env = dict(env)
        if args.gait_src:
            planner_env['PYTHONPATH'] = os.pathsep.join(
                [str(Path(args.gait_src).resolve())] + [p for p in [env.get('PYTHONPATH', '')] if p])
        params = [a for kv in args.param for a in ('-p', kv)]
        planner = NodeProcess(_python_cmd('snake_gait.node') + [
            '--ros-args', '-p', 'control:=cmd_vel', *params], planner_env, name='gait_planner')
        procs.append(planner)
        teleop = Teleop(env)
        wait_until(lambda: teleop.targets >= 3, 120.0, 'the planner driving')
        time.sleep(args.warmup_s)   # warm-up before the first window
        load0 = os.getloadavg()[0]
        rows = [teleop.targets]
        quiet_a = window(planner.proc.pid, args.window_s)
        rows.append(teleop.targets)
        floods = [NodeProcess(_python_cmd_c(FLOODER, str(SPEED_M_S)), env, name=f'flooder_{i}')
                  for i in range(args.floods)]
        procs.extend(floods)
        time.sleep(2.0)   # the flooders discover the planner and start
        rows.append(teleop.targets)
        flood = window(planner.proc.pid, args.window_s)
        rows.append(teleop.targets)
        load_flood = os.getloadavg()[0]
        sent, seconds = 0, 0.0
        for f in floods:
            f.stop(signal.SIGINT)
            out = f.stdout().split()
            if len(out) >= 2:
                sent += int(out[0])
                seconds = max(seconds, float(out[1]))
        drained = drain_s(planner.proc.pid, 2.0 * quiet_a)
        rows.append(teleop.targets)
        quiet_b = window(planner.proc.pid, args.window_s)
        rows.append(teleop.targets)
        alive = planner.alive()
    finally:
        if teleop is not None:
            teleop.close()
        for proc in reversed(procs):
            proc.stop()
    quiet = (quiet_a + quiet_b) / 2.0
    return {
        'window_s': args.window_s, 'floods': args.floods, 'gait_src': args.gait_src or 'installed',
        'params': args.param,
        'planner_cpu_quiet_a': quiet_a, 'planner_cpu_flood': flood, 'planner_cpu_quiet_b': quiet_b,
        'drain_s': drained,
        'rows_quiet_a': rows[1] - rows[0], 'rows_flood': rows[3] - rows[2], 'rows_quiet_b': rows[5] - rows[4],
        'ratio_flood_to_quiet': flood / quiet if quiet > 0 else None,
        'flood_msgs_per_s': sent / seconds if seconds > 0 else None,
        'planner_alive': alive, 'loadavg_before': load0, 'loadavg_flood': load_flood,
        'loadavg_after': os.getloadavg()[0],
    }


def _python_cmd_c(code: str, *argv: str) -> list[str]:
    return [sys.executable, '-c', code, *argv]


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print the result (and write it with --out)."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--window-s', type=float, default=20.0, help='length of each window (s)')
    p.add_argument('--floods', type=int, default=3, help='flooding publishers')
    p.add_argument('--warmup-s', type=float, default=3.0, help='driving before the first window (s)')
    p.add_argument('--out', help='write the result as JSON here')
    p.add_argument('--gait-src', help='a snake_gait source tree to run the planner from')
    p.add_argument('--param', action='append', default=[], metavar='NAME:=VALUE',
                   help='a gait_planner parameter (repeatable), e.g. executor:=python')
    args = p.parse_args(argv)
    result = run(args)
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        Path(args.out).write_text(text + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
