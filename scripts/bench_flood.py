#!/usr/bin/env python3
"""Benchmark: the robot side under a flood of one of its input topics, against the same run without it.

    scripts/bench_flood.py [--topic cmd_vel] [--window-s 20] [--floods 3] [--separate] [--out FILE.json]

Graph: board_sim and the robot side (servo_driver, kinematics, gait_planner with
control:=cmd_vel; one process on the EventsExecutor, as ``scripts/run.sh`` starts it, or one
process per node with ``--separate``), driven by a teleop-like publisher in this process
(linear.x 0.02 m/s at 10 Hz). Windows of --window-s seconds each: quiet, flood, quiet.
During the flood, --floods processes each publish one message on --topic as fast as they
can; each message is one another node might send by mistake:

- cmd_vel: the teleop's own command;
- servo_config: 60 000 nested brackets (within the size cap; the planner refuses it);
- diagnostics: a DiagnosticArray of one status of another node;
- joint_states: a JointState of other joint names (the planner and kinematics refuse it);
- joint_targets: a JointState of other joint names (the servo driver refuses it).

Per window: the moves board_sim was commanded (one per joint and row: does the gait go
on?), the gait rows the planner published (its own count, from its /diagnostics, so none
are counted while its reports do not arrive), the longest gap between the planner's /diagnostics (does it stay
responsive? under a /diagnostics flood this process's reader is flooded too, so there the
gap is an upper bound) and the robot side's CPU (utime
+ stime from /proc, a share of one core). After the flood, ``drain_s``: how long the robot
side's CPU took to fall under twice its first quiet share (an executor that queues an event
per message works off the flood after it ended). Run from the repository root with the venv.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from snake_msgs_py import contract, qos
from snake_msgs_py.testing import NodeProcess, isolated_env, wait_until
from snake_servo_driver.sim.pty import read_events

# The gait benchmarks' process helpers (one way to read a process's CPU and start a module).
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'src' / 'snake_gait' / 'benchmarks'))
from cycle_time import _python_cmd, cpu_s  # noqa: E402

TELEOP_HZ = 10.0
SPEED_M_S = 0.02
PLANNER_STATUS = 'gait planner'   # the planner's /diagnostics status name ends so

# One message per topic: (import line, construction expression).
MESSAGES = {
    'cmd_vel': ('from geometry_msgs.msg import Twist as M',
                f'M(); msg.linear.x = {SPEED_M_S}'),
    'servo_config': ('from std_msgs.msg import String as M', "M(data='[' * 60000)"),
    'diagnostics': ('from diagnostic_msgs.msg import DiagnosticArray as M, DiagnosticStatus as S',
                    "M(status=[S(name='other_node: status', message='ok')])"),
    'joint_states': ('from sensor_msgs.msg import JointState as M',
                     "M(name=['a', 'b', 'c', 'd'], position=[0.0] * 4)"),
    'joint_targets': ('from sensor_msgs.msg import JointState as M',
                      "M(name=['a', 'b', 'c', 'd'], position=[0.0] * 4)"),
}

# One flooding publisher: its message as fast as it can until SIGINT/SIGTERM, then the count
# and the seconds on stdout.
FLOODER = r'''
import signal, sys, time
import rclpy
from snake_msgs_py import contract, qos
{import_line}
stop = []
signal.signal(signal.SIGINT, lambda *a: stop.append(1))
signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
rclpy.init()
node = rclpy.create_node('flooder')
topic = getattr(contract, {constant!r})
pub = node.create_publisher(M, topic, qos.for_topic(topic))
msg = {construct}
while pub.get_subscription_count() == 0 and not stop:
    time.sleep(0.01)
n, t0 = 0, time.monotonic()
while not stop:
    pub.publish(msg)
    n += 1
print(n, time.monotonic() - t0, flush=True)
'''


class Teleop:
    """This process's rclpy side: the 10 Hz command; the planner's status times and rows published.

    The rows are the planner's own count (its status' rows_published): a subscriber of
    joint_targets would be flooded itself when that topic is.
    """

    def __init__(self, env: dict[str, str]) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(env['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('bench_teleop', context=self.context)
        self.targets = 0
        self.status_times: list[float] = []
        self._pub = self.node.create_publisher(Twist, contract.CMD_VEL, qos.for_topic(contract.CMD_VEL))
        self.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diagnostics,
                                      qos.for_topic(contract.DIAGNOSTICS))
        self.node.create_timer(1.0 / TELEOP_HZ, self._drive)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name.endswith(PLANNER_STATUS):
                self.status_times.append(time.monotonic())
                rows = next((kv.value for kv in s.values if kv.key == 'rows_published'), None)
                if rows is not None:
                    self.targets = int(rows)

    def longest_gap_s(self, start_s: float, end_s: float) -> float:
        """The longest time (s) without a planner status between start_s and end_s."""
        times = [start_s] + [t for t in self.status_times if start_s < t < end_s] + [end_s]
        return max(b - a for a, b in zip(times, times[1:]))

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


def share(pids: list[int], seconds: float) -> float:
    """The processes' CPU over the next ``seconds`` as a share of one core."""
    t0, c0 = time.monotonic(), sum(cpu_s(p) for p in pids)
    time.sleep(seconds)   # a measurement window, not synchronisation
    return (sum(cpu_s(p) for p in pids) - c0) / (time.monotonic() - t0)


def drain_s(pids: list[int], below: float, limit_s: float = 60.0, step_s: float = 0.5) -> float:
    """Seconds until the processes' CPU over a step is under ``below`` (a share), at most limit_s."""
    start = time.monotonic()
    while time.monotonic() - start < limit_s:
        if share(pids, step_s) < below:
            break
    return time.monotonic() - start


def start_robot(env: dict[str, str], port: str, separate: bool, tmp: Path) -> list[NodeProcess]:
    """The robot side on ``port``: one container process, or one process per node."""
    if separate:
        return [
            NodeProcess(_python_cmd('snake_servo_driver.node') + ['--ros-args', '-p', f'port:={port}'],
                        env, name='servo_driver'),
            NodeProcess(_python_cmd('snake_kinematics.node'), env, name='kinematics'),
            NodeProcess(_python_cmd('snake_gait.node') + [
                '--ros-args', '-p', 'control:=cmd_vel', '-p', 'diagnostics_period_s:=0.2'],
                env, name='gait_planner')]
    params = tmp / 'params.yaml'
    params.write_text(f'servo_driver:\n  ros__parameters:\n    port: {port}\n'
                      'gait_planner:\n  ros__parameters:\n    control: cmd_vel\n'
                      '    diagnostics_period_s: 0.2\n')
    return [NodeProcess(_python_cmd('snake_msgs_py.runtime.container') + [
        'snake_servo_driver.node:ServoDriverNode', 'snake_kinematics.node:KinematicsNode',
        'snake_gait.node:GaitPlannerNode', '--ros-args', '-p', 'executor:=events',
        '--params-file', str(params)], env, name='robot')]


def run(args: argparse.Namespace) -> dict[str, object]:
    env = isolated_env()
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    procs: list[NodeProcess] = []
    teleop = None
    import_line, construct = MESSAGES[args.topic]
    flooder = FLOODER.format(import_line=import_line, constant=args.topic.upper(), construct=construct)
    with tempfile.TemporaryDirectory() as tmp:
        try:
            events = Path(tmp) / 'board_events.jsonl'
            board = NodeProcess(_python_cmd('snake_servo_driver.sim.sc16a_sim') + ['--events', str(events)],
                                env, name='board_sim')
            procs.append(board)
            port = wait_until(lambda: board.stdout().split('\n')[0].strip()
                              if '\n' in board.stdout() else None, 30.0, 'the board_sim pty path')
            robot = start_robot(env, port, args.separate, Path(tmp))
            procs.extend(robot)
            pids = [p.proc.pid for p in robot]
            teleop = Teleop(env)
            wait_until(lambda: teleop.targets >= 3, 120.0, 'the planner driving')
            time.sleep(args.warmup_s)   # warm-up before the first window
            load0 = os.getloadavg()[0]
            rows, marks = [], []

            def measured() -> float:
                rows.append(teleop.targets)
                marks.append(time.monotonic())
                value = share(pids, args.window_s)
                rows.append(teleop.targets)
                marks.append(time.monotonic())
                return value

            quiet_a = measured()
            floods = [NodeProcess([sys.executable, '-c', flooder], env, name=f'flooder_{i}')
                      for i in range(args.floods)]
            procs.extend(floods)
            time.sleep(2.0)   # the flooders discover the robot side and start
            flood = measured()
            load_flood = os.getloadavg()[0]
            sent, seconds = 0, 0.0
            for f in floods:
                f.stop(signal.SIGINT)
                out = f.stdout().split()
                if len(out) >= 2:
                    sent += int(out[0])
                    seconds = max(seconds, float(out[1]))
            t_end = time.monotonic()
            drained = drain_s(pids, 2.0 * quiet_a)
            quiet_b = measured()
            alive = all(p.alive() for p in robot)
            gaps = [teleop.longest_gap_s(marks[i], marks[i + 1]) for i in (0, 2, 4)]
            gap_after = teleop.longest_gap_s(t_end, marks[5])
        finally:
            if teleop is not None:
                teleop.close()
            for proc in reversed(procs):
                proc.stop()
                if args.logs:
                    Path(args.logs).mkdir(parents=True, exist_ok=True)
                    (Path(args.logs) / f'{proc.name}.log').write_text(proc.stderr())
        # The moves the board was commanded (one per joint and row), on the same steady clock.
        moves = [e['t_command'] for e in read_events(events) if e.get('kind') == 'move']
        board_moves = [sum(1 for t in moves if marks[i] <= t < marks[i + 1]) for i in (0, 2, 4)]
    quiet = (quiet_a + quiet_b) / 2.0
    return {
        'topic': args.topic, 'window_s': args.window_s, 'floods': args.floods,
        'processes': 'separate' if args.separate else 'one',
        'robot_cpu_quiet_a': quiet_a, 'robot_cpu_flood': flood, 'robot_cpu_quiet_b': quiet_b,
        'drain_s': drained,
        'rows_quiet_a': rows[1] - rows[0], 'rows_flood': rows[3] - rows[2], 'rows_quiet_b': rows[5] - rows[4],
        'board_moves_quiet_a': board_moves[0], 'board_moves_flood': board_moves[1],
        'board_moves_quiet_b': board_moves[2],
        'status_gap_s_quiet_a': gaps[0], 'status_gap_s_flood': gaps[1], 'status_gap_s_quiet_b': gaps[2],
        'status_gap_s_after_flood': gap_after,
        'ratio_flood_to_quiet': flood / quiet if quiet > 0 else None,
        'flood_msgs_per_s': sent / seconds if seconds > 0 else None,
        'robot_alive': alive, 'loadavg_before': load0, 'loadavg_flood': load_flood,
        'loadavg_after': os.getloadavg()[0],
    }


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print the result (and write it with --out)."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--topic', choices=sorted(MESSAGES), default='cmd_vel', help='the topic flooded')
    p.add_argument('--window-s', type=float, default=20.0, help='length of each window (s)')
    p.add_argument('--floods', type=int, default=3, help='flooding publishers')
    p.add_argument('--warmup-s', type=float, default=3.0, help='driving before the first window (s)')
    p.add_argument('--separate', action='store_true', help='one process per robot-side node')
    p.add_argument('--out', help='write the result as JSON here')
    p.add_argument('--logs', metavar='DIR', help="write each process's stderr to DIR/NAME.log")
    args = p.parse_args(argv)
    result = run(args)
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        Path(args.out).write_text(text + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
