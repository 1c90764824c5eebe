#!/usr/bin/env python3
"""Benchmark: full gait cycle time in a running graph against the physical limit (a ratio).

Physical limit of one cycle of the paper's gait = Σ max|Δθ| / max speed (267° / 95 °/s ≈
2.81 s) plus the wire time of the frames (one 4-byte frame per joint per move, 10 bits a
byte at the line rate). The cycle time is measured as the period between successive
cycles' first rows (row 2) on joint_targets, each dated by its header stamp (the planner's
publish time; same host), not by its receipt here, which load delays.

Graphs:
  sim   board_sim (pseudo-terminal) + servo_driver + gait_planner: the simulated robot.
  echo  gait_planner + an ideal servo echo in this process (follows each target at its
        speeds, publishes joint_states at 50 Hz): no serial line at all.

Run from the repository root with the venv (source scripts/env.sh), e.g.
  python src/snake_gait/benchmarks/cycle_time.py --graph sim --stepping closed_loop
``--servo-src DIR`` puts a snake_servo_driver source tree first on the children's
PYTHONPATH (to benchmark a branch that is not installed in this venv); ``--gait-src DIR``
does the same for snake_gait (e.g. an older commit exported with ``git archive``, to
compare before and after in one session). ``--cpu-window S`` also reports the planner
process's CPU (utime + stime from /proc/<pid>/stat) over the first S seconds of the gait.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from snake_msgs_py import contract, messages, qos
from snake_msgs_py.contract import JOINT_SPEED_LIMIT_DEG_S
from snake_msgs_py.testing import NodeProcess, isolated_env, wait_until

from snake_gait.tables import KHAN_TABLE_1_DEG, khan_gait

FRAME_BYTES = 4
BITS_PER_BYTE = 10


def physical_limit_s(max_speed_deg_s: float, baud: int, joints: int = 4) -> tuple[float, float]:
    """(motion time, wire time) of one cycle of the paper's gait, in s."""
    gait = khan_gait()
    motion = gait.cycle_time_s(max_speed_deg_s)
    wire = gait.rows_per_cycle * joints * FRAME_BYTES * BITS_PER_BYTE / baud
    return motion, wire


def cpu_s(pid: int) -> float:
    """CPU time (s, user + system) a process has used so far, from /proc/<pid>/stat."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _python_cmd(module: str) -> list[str]:
    return [sys.executable, '-c', f'import sys; from {module} import main; sys.exit(main())']


class Probe:
    """This process's node: records joint_targets arrivals, optionally echoes an ideal servo."""

    def __init__(self, env: dict[str, str], echo: bool) -> None:
        os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(env['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('gait_benchmark_probe', context=self.context)
        self.lock = threading.Lock()
        self.arrivals: list[tuple[float, tuple[float, ...]]] = []
        self.targets_sub = self.node.create_subscription(
            JointState, contract.JOINT_TARGETS, self._on_target,
            qos.for_topic(contract.JOINT_TARGETS))
        self.spreads_ms: list[float] = []
        self.states: list[tuple[float, tuple[float, ...]]] = []
        self.states_sub = None
        if not echo:
            self.states_sub = self.node.create_subscription(
                JointState, contract.JOINT_STATES, self._on_state,
                qos.for_topic(contract.JOINT_STATES))
        self.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diag,
                                      qos.DIAGNOSTICS)
        self.echo = echo
        self.pose = [0.0] * 4
        self.goal = [0.0] * 4
        self.speed = [0.0] * 4
        self._last = time.monotonic()
        if echo:
            self._pub = self.node.create_publisher(JointState, contract.JOINT_STATES,
                                                   qos.for_topic(contract.JOINT_STATES))
            self.node.create_timer(0.02, self._on_echo)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self._executor.spin()
        except ExternalShutdownException:
            pass

    def _sent_s(self, msg: JointState) -> float:
        """When (monotonic s) msg was published: its stamp (same host), not this probe's receipt,
        which a loaded machine delays by up to tens of ms."""
        stamp = msg.header.stamp
        delivery_ns = self.node.get_clock().now().nanoseconds - (stamp.sec * 10**9 + stamp.nanosec)
        return time.monotonic() - max(0, delivery_ns) * 1e-9

    def _on_target(self, msg: JointState) -> None:
        now = self._sent_s(msg)
        with self.lock:
            self.arrivals.append((now, tuple(math.degrees(p) for p in msg.position)))
            self.goal, self.speed = list(msg.position), list(msg.velocity)

    def start_gait(self) -> None:
        """Call gait/start and wait for the reply."""
        client = self.node.create_client(Trigger, contract.GAIT_START)
        wait_until(client.service_is_ready, 60.0, 'gait/start')
        future = client.call_async(Trigger.Request())
        wait_until(future.done, 60.0, 'the gait/start reply')
        if not future.result().success:
            raise RuntimeError(f'gait/start refused: {future.result().message}')

    def _on_state(self, msg: JointState) -> None:
        now = self._sent_s(msg)
        with self.lock:
            self.states.append((now, tuple(math.degrees(p) for p in msg.position)))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if 'gait planner' in status.name:
                for kv in status.values:
                    if kv.key == 'last_spread_ms' and kv.value:
                        with self.lock:
                            self.spreads_ms.append(float(kv.value))

    def _on_echo(self) -> None:
        now = time.monotonic()
        dt, self._last = now - self._last, now
        with self.lock:
            for j, (p, g, v) in enumerate(zip(self.pose, self.goal, self.speed)):
                self.pose[j] = g if abs(g - p) <= v * dt else p + math.copysign(v * dt, g - p)
            msg = messages.joint_state(self.node.get_clock().now().to_msg(),
                                       contract.JOINT_NAMES, self.pose)
            self.states.append((now, tuple(math.degrees(p) for p in self.pose)))
        self._pub.publish(msg)

    def close(self) -> None:
        """Stop spinning."""
        self._executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()
        self._thread.join(timeout=10.0)


def cycle_periods_s(arrivals: list[tuple[float, tuple[float, ...]]]) -> list[float]:
    """Periods (s) between successive arrivals of row 2 of Table 1."""
    row2 = KHAN_TABLE_1_DEG[1]
    starts = [t for t, pos in arrivals if all(abs(a - b) < 1e-6 for a, b in zip(pos, row2))]
    return [b - a for a, b in zip(starts, starts[1:])]


def rows_reached(arrivals: list[tuple[float, tuple[float, ...]]],
                 states: list[tuple[float, tuple[float, ...]]],
                 tolerance_deg: float) -> tuple[int, int, float]:
    """(rows reached, rows judged, worst shortfall deg): was each target met before the next?

    A row counts as reached when some joint_states sample between its target and the next
    target has every joint within tolerance_deg; the shortfall of a row is the smallest
    largest-joint error seen in that window.
    """
    reached, judged, worst = 0, 0, 0.0
    for (t0, goal), (t1, _) in zip(arrivals, arrivals[1:]):
        errors = [max(abs(a - b) for a, b in zip(pos, goal)) for t, pos in states if t0 <= t < t1]
        if not errors:
            continue
        judged += 1
        best = min(errors)
        reached += best <= tolerance_deg
        worst = max(worst, best)
    return reached, judged, worst


def read_moves(path: Path) -> dict[int, list[dict]]:
    """board_sim's event log: the servo moves per channel, in command order."""
    moves: dict[int, list[dict]] = {}
    for line in path.read_text().splitlines():
        event = json.loads(line)
        if event.get('kind') == 'move':
            moves.setdefault(int(event['channel']), []).append(event)
    return moves


def physical_rows(arrivals: list[tuple[float, tuple[float, ...]]],
                  moves: dict[int, list[dict]], match_deg: float = 0.3) -> list[dict]:
    """Per published row: when each servo physically got there (board_sim's model) and if it did.

    For target i and joint j, the servo move is the last on channel j+1 commanded after the
    target arrived (and before the next one) whose target angle is the row's; it reached the
    row if it arrived before that channel's next command. Board and probe share the
    system's monotonic clock.
    """
    rows = []
    for i, (t0, goal) in enumerate(arrivals):
        t1 = arrivals[i + 1][0] if i + 1 < len(arrivals) else math.inf
        joints = []
        for j, angle in enumerate(goal):
            chan = moves.get(j + 1, [])
            # The last such move: a driver may send a follow-up frame (same target, new speed).
            k = next((k for k in range(len(chan) - 1, -1, -1)
                      if t0 <= chan[k]['t_command'] < t1
                      and abs(chan[k]['target_deg'] - angle) <= match_deg), None)
            if k is None:
                joints.append(None)
                continue
            mv = chan[k]
            nxt = chan[k + 1]['t_command'] if k + 1 < len(chan) else math.inf
            joints.append({'t_command': mv['t_command'], 't_arrival': mv['t_arrival'],
                           'reached': mv['t_arrival'] <= nxt})
        rows.append({'t_target': t0, 'goal': goal, 'joints': joints})
    return rows


def run(args: argparse.Namespace) -> dict[str, object]:
    """Start the graph, run the cycles, return the measurement."""
    env = isolated_env()
    for src in (args.servo_src, args.gait_src):
        if src:
            env['PYTHONPATH'] = os.pathsep.join(
                [str(Path(src).resolve())] + ([env['PYTHONPATH']] if env.get('PYTHONPATH') else []))
    procs: list[NodeProcess] = []
    events: Path | None = None
    probe = Probe(env, echo=args.graph == 'echo')
    try:
        if args.graph == 'sim':
            events = Path(tempfile.mkdtemp(prefix='gait-bench-')) / 'board_events.jsonl'
            board = NodeProcess(_python_cmd('snake_servo_driver.sim.sc16a_sim')
                                + ['--baud', str(args.baud), '--events', str(events)],
                                env, name='board_sim')
            procs.append(board)
            port = wait_until(lambda: board.stdout().split('\n')[0].strip()
                              if '\n' in board.stdout() else None, 30.0, 'board_sim pty path')
            procs.append(NodeProcess(
                _python_cmd('snake_servo_driver.node')
                + ['--ros-args', '-p', f'port:={port}', '-p', f'baudrate:={args.baud}'],
                env, name='servo_driver'))
        planner = NodeProcess(
            _python_cmd('snake_gait.node')
            + ['--ros-args', '-p', f'cycles:={args.cycles + 1}', '-p', 'exit_when_done:=true',
               '-p', f'stepping:={args.stepping}', '-p', f'max_speed_deg_s:={args.max_speed}',
               '-p', f'tolerance_deg:={args.tolerance}', '-p', 'diagnostics_period_s:=0.1',
               '-p', 'autostart:=false', '-p', f'timed_margin_s:={args.timed_margin}']
            + [a for param in args.param for a in ('-p', param)],
            env, name='gait_planner')
        procs.append(planner)
        # Start only once this probe hears the planner, so row 1 is not missed.
        wait_until(lambda: probe.targets_sub.get_publisher_count() > 0, 60.0,
                   'the planner on joint_targets')
        if args.graph == 'sim':
            wait_until(lambda: probe.states_sub.get_publisher_count() > 0, 60.0,
                       'servo_driver on joint_states')
        probe.start_gait()
        cpu: dict[str, float] = {}
        if args.cpu_window:
            pid = planner.proc.pid
            t0, c0 = time.monotonic(), cpu_s(pid)
            time.sleep(args.cpu_window)  # a measurement window, not synchronisation
            if planner.alive():
                cpu = {'cpu_share': (cpu_s(pid) - c0) / (time.monotonic() - t0),
                       'cpu_window_s': time.monotonic() - t0}
        limit = 60.0 + (args.cycles + 1) * 10.0
        wait_until(lambda: not planner.alive(), limit, 'gait_planner to finish its cycles')
        code = planner.stop()
        if code != 0:
            raise RuntimeError(f'gait_planner exited {code}:\n{planner.stderr()}')
        with probe.lock:
            arrivals = list(probe.arrivals)
            spreads = list(probe.spreads_ms)
            states = list(probe.states)
    finally:
        for proc in reversed(procs):
            proc.stop()
        probe.close()
    periods = cycle_periods_s(arrivals)
    first = next(i for i, (_, pos) in enumerate(arrivals)
                 if all(abs(a - b) < 1e-6 for a, b in zip(pos, KHAN_TABLE_1_DEG[1])))
    reached, judged, worst = rows_reached(arrivals[first:], states, args.tolerance)
    phys: dict[str, object] = {}
    if events is not None:
        rows = physical_rows(arrivals[first:], read_moves(events))
        complete = [r for r in rows if all(j is not None for j in r['joints'])]
        ok = [r for r in complete if all(j['reached'] for j in r['joints'])]
        phys_spreads = [1000.0 * (max(j['t_arrival'] for j in r['joints'])
                             - min(j['t_arrival'] for j in r['joints'])) for r in complete]
        closing = KHAN_TABLE_1_DEG[-1]
        per_cycle = khan_gait().rows_per_cycle
        # (index, time) of each closing row every servo physically reached; a period counts
        # only between the closing rows of consecutive cycles.
        done_at = [(i, max(j['t_arrival'] for j in r['joints'])) for i, r in enumerate(rows)
                   if r in ok and all(abs(a - b) < 1e-6 for a, b in zip(r['goal'], closing))]
        periods_phys = [tb - ta for (ia, ta), (ib, tb) in zip(done_at, done_at[1:])
                        if ib - ia == per_cycle]
        # Where a row's time goes: publish -> its first frame at the board, and the gap from
        # the end of a move (its last servo arriving) to the next row's first frame.
        latency = [1000.0 * (min(j['t_command'] for j in r['joints']) - r['t_target'])
                   for r in complete]
        gaps = [1000.0 * (min(j['t_command'] for j in b['joints'])
                          - max(j['t_arrival'] for j in a['joints']))
                for a, b in zip(rows, rows[1:]) if a in complete and b in complete]
        if args.dump:
            Path(args.dump).write_text(json.dumps(rows, indent=1))
        phys = {'phys_rows': len(rows), 'phys_complete': len(complete), 'phys_reached': len(ok),
                'latency_ms_median': statistics.median(latency) if latency else None,
                'gap_ms_median': statistics.median(gaps) if gaps else None,
                'latency_ms_min': min(latency) if latency else None,
                'gap_ms_min': min(gaps) if gaps else None,
                'phys_spread_ms_median': statistics.median(phys_spreads) if phys_spreads else None,
                'phys_spread_ms_max': max(phys_spreads) if phys_spreads else None,
                'phys_cycle_s': statistics.fmean(periods_phys) if periods_phys else None,
                'phys_cycles': len(periods_phys)}
    motion, wire = physical_limit_s(args.max_speed, args.baud)
    mean = statistics.fmean(periods)
    return {'graph': args.graph, 'stepping': args.stepping, 'cycles': len(periods),
            'mean_s': mean, 'min_s': min(periods), 'max_s': max(periods),
            'median_s': statistics.median(periods),
            'motion_s': motion, 'wire_s': wire, 'limit_s': motion + wire,
            'ratio': mean / (motion + wire), 'ratio_motion_only': mean / motion,
            'tolerance_deg': args.tolerance, 'rows_reached': reached, 'rows_judged': judged,
            'worst_shortfall_deg': worst,
            'spread_ms_median': statistics.median(spreads) if spreads else None,
            'spread_ms_max': max(spreads) if spreads else None, **phys, **cpu}


def _ms(value: float | None) -> str:
    return 'n/a' if value is None else f'{value:.1f} ms'


def main(argv: list[str] | None = None) -> int:
    """Command line: run one configuration and print the ratio."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--graph', choices=('sim', 'echo'), default='sim')
    p.add_argument('--stepping', choices=('closed_loop', 'timed'), default='closed_loop')
    p.add_argument('--cycles', type=int, default=5, help='measured cycles (one more is run)')
    p.add_argument('--baud', type=int, default=9600)
    p.add_argument('--max-speed', type=float, default=JOINT_SPEED_LIMIT_DEG_S)
    p.add_argument('--tolerance', type=float, default=2.0, help='closed-loop tolerance (deg)')
    p.add_argument('--timed-margin', type=float, default=0.0, help='timed: extra s per move')
    p.add_argument('--servo-src', help='snake_servo_driver source dir put first on PYTHONPATH')
    p.add_argument('--gait-src', help='snake_gait source dir put first on PYTHONPATH')
    p.add_argument('--cpu-window', type=float, default=0.0,
                   help='report the planner CPU over the first S s of the gait (0 = off)')
    p.add_argument('--dump', help='sim graph: write the per-row board_sim records (JSON) here')
    p.add_argument('--param', action='append', default=[],
                   help='extra gait_planner parameter NAME:=VALUE (repeatable)')
    args = p.parse_args(argv)
    r = run(args)
    print(f"{r['graph']:5s} {r['stepping']:11s} margin={args.timed_margin:g}s cycles={r['cycles']} mean={r['mean_s']:.4f} s"
          f" (min {r['min_s']:.4f}, max {r['max_s']:.4f}, median {r['median_s']:.4f}); limit {r['limit_s']:.4f} s ="
          f" {r['motion_s']:.4f} motion + {r['wire_s']:.4f} wire; ratio {r['ratio']:.4f}"
          f" (vs motion only {r['ratio_motion_only']:.4f}); tolerance {r['tolerance_deg']:g}°;"
          f" rows reached {r['rows_reached']}/{r['rows_judged']}"
          f" (worst shortfall {r['worst_shortfall_deg']:.2f}°);"
          f" arrival spread (planner, diag samples) median {_ms(r['spread_ms_median'])},"
          f" max {_ms(r['spread_ms_max'])}")
    if 'cpu_share' in r:
        print(f"      gait_planner CPU {100.0 * r['cpu_share']:.2f} % of a core over"
              f" {r['cpu_window_s']:.1f} s of the gait")
    if 'phys_rows' in r:
        cyc = r['phys_cycle_s']
        print(f"      board_sim servos: rows physically reached {r['phys_reached']}/{r['phys_rows']}"
              f" (all joints commanded in {r['phys_complete']}); arrival spread median"
              f" {_ms(r['phys_spread_ms_median'])}, max {_ms(r['phys_spread_ms_max'])};"
              + f" publish to first frame median {_ms(r['latency_ms_median'])} (min"
              f" {_ms(r['latency_ms_min'])}), end of a move to the next row's first frame median"
              f" {_ms(r['gap_ms_median'])} (min {_ms(r['gap_ms_min'])});"
              + (f" physical cycle {cyc:.4f} s over {r['phys_cycles']} = ratio"
                 f" {cyc / r['limit_s']:.4f}" if cyc else ' physical cycle n/a (closing row not reached)'))
    return 0


if __name__ == '__main__':
    sys.exit(main())
