#!/usr/bin/env python3
"""CPU and memory of the default simulated graph, next to floor processes.

    scripts/bench_graph.py [--cycles N] [--out FILE.json] [-- RUN_SH_ARGS...]

Runs ``scripts/run.sh --cycles N --no-report`` (board_sim, servo_driver, gait_planner,
kinematics, recorder under one namespace; by default the first three in one process) in an
isolated ROS domain, and in the same run the *listener*: one bare rclpy node on the default
executor (SingleThreadedExecutor) subscribed to every contract topic, whose callbacks do
nothing, the floor of the goal "the whole robot side no dearer than one passive listener";
and one floor process per robot-side node: a bare rclpy node with the same subscriptions
(topics, types, QoS from the contract), timers (the nodes' default periods) and executor; and
the *twin* (scripts/traffic_twin.py): the robot process's traffic at the graph's rates with
none of its work, in a namespace of its own, with a recorder's floor on its topics, the floor
of what any rclpy implementation of the contract costs (as the graph runs: one process, or
one each with --separate; same executor; --no-twin leaves it out). Each process's CPU is its utime+stime from /proc/<pid>/stat over
the steady part (from --warmup-s after the planner's first target to the planner's exit),
as a fraction of one core; its peak RSS is VmHWM. Prints a markdown table; --out writes the
figures as JSON. The floors' subscriptions are one more reader per topic for the graph's
publishers, as a second subscriber on the robot would be.

The machine's load average is part of the table: figures from a shared machine are upper
bounds of what the nodes cost.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / 'src' / 'snake_msgs_py'))

from snake_msgs_py import contract  # noqa: E402
from snake_msgs_py.testing import isolated_env  # noqa: E402

ROBOT_NODES = ('servo_driver', 'gait_planner', 'kinematics', 'recorder')
SAMPLE_PERIOD_S = 0.25
CLK_TCK = os.sysconf('SC_CLK_TCK')
PAGE_KIB = os.sysconf('SC_PAGE_SIZE') // 1024

# What each robot-side node subscribes to and which periodic timers it runs, at the defaults
# of scripts/run.sh: every node's diagnostics_period_s; the recorder's discovery and disk
# looks. The rest is event-driven (one-shot wakes, the servo port's reader thread).
# Names and QoS come from the contract, so the floor follows a renamed topic.
_STATE = ('sensor_msgs/msg/JointState', contract.JOINT_STATES)
# Every contract topic of one type (cmd_vel, of more than one possible type, only once it has
# a publisher: none here).
_EVERY_TOPIC = [(t, n) for n, t in contract.TOPIC_TYPES.items()
                if n not in contract.TOPIC_TYPE_ALTERNATIVES]
LISTENER = 'listener'
# The twin's /diagnostics (traffic_twin.py: in its namespace, so the graph's planner ignores it).
TWIN_DIAGNOSTICS = 'diagnostics'
TWIN_NODES = ('servo_driver', 'kinematics', 'gait_planner')
FLOORS: dict[str, dict[str, object]] = {
    LISTENER: {'subscriptions': _EVERY_TOPIC, 'timers_s': [], 'executor': 'python', 'raw': False},
    'servo_driver': {'subscriptions': [('sensor_msgs/msg/JointState', contract.JOINT_TARGETS)],
                     'timers_s': [1.0], 'executor': 'events', 'raw': False},
    'gait_planner': {'subscriptions': [_STATE], 'timers_s': [1.0],
                     'executor': 'events', 'raw': False},
    'kinematics': {'subscriptions': [_STATE], 'timers_s': [1.0],
                   'executor': 'events', 'raw': False},
    'recorder': {'subscriptions': _EVERY_TOPIC, 'timers_s': [0.5, 1.0, 1.0], 'executor': 'events',
                 'raw': True},
}

FLOOR_NODE = r'''
import importlib, json, sys
import rclpy
from snake_msgs_py import qos
from snake_msgs_py.recorder.subscription import InfoSubscription
from snake_msgs_py.runtime import spin

spec = json.loads(sys.argv[1])


def make():
    node = rclpy.create_node('floor_' + spec['name'], namespace=spec['namespace'])
    for type_name, topic, *contract_name in spec['subscriptions']:   # the QoS of contract_name
        package, _, name = type_name.split('/')
        cls = getattr(importlib.import_module(package + '.msg'), name)
        profile = qos.for_topic(contract_name[0] if contract_name else topic)
        if spec['raw']:   # the recorder's kind: the bytes with their message info
            InfoSubscription(node, cls, topic, profile, lambda *taken: None)
        else:
            node.create_subscription(cls, topic, lambda msg: None, profile)
    for period in spec['timers_s']:
        node.create_timer(period, lambda: None)
    return node


sys.exit(spin.run(make, executor_kind=lambda node: spec['executor']))
'''


@dataclass
class Proc:
    """One measured process: CPU ticks and times of the steady window, peak RSS."""

    name: str
    pid: int
    kind: str   # 'node' or 'floor'
    first: tuple[float, int] | None = None   # (monotonic s, ticks) at the window's start
    last: tuple[float, int] | None = None
    hwm_kib: int = 0
    samples: list[tuple[float, int]] = field(default_factory=list, repr=False)

    @property
    def cpu(self) -> float | None:
        """Fraction of one core over the steady window."""
        if self.first is None or self.last is None or self.last[0] <= self.first[0]:
            return None
        return (self.last[1] - self.first[1]) / CLK_TCK / (self.last[0] - self.first[0])


def ticks(pid: int) -> int | None:
    """utime + stime of a process (clock ticks), None once it is gone."""
    try:
        text = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return None
    fields = text[text.rindex(')') + 2:].split()
    return int(fields[11]) + int(fields[12])   # utime, stime (fields 14, 15 of stat)


def vm_hwm_kib(pid: int) -> int:
    """Peak resident set size (KiB), 0 if unknown."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmHWM:'):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def children(pid: int) -> list[int]:
    """Direct children of pid."""
    out = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / 'stat').read_text()
        except OSError:
            continue
        if int(stat[stat.rindex(')') + 2:].split()[1]) == pid:
            out.append(int(entry.name))
    return out


def process_name(pid: int) -> str | None:
    """The console script a node process runs (argv[1] of 'python <script>'), or argv[0]."""
    try:
        argv = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
    except OSError:
        return None
    words = [Path(a.decode()).name for a in argv if a]
    if not words:
        return None
    if words[0].startswith('python') and len(words) > 1:
        return words[2] if words[1] == '-m' and len(words) > 2 else words[1]
    return words[0]


def _log(workdir: Path, name: str) -> Any:
    """A file for a floor's or twin's stderr (a pipe nobody reads could fill and stop it)."""
    return open(workdir / f'{name}.log', 'w')   # noqa: SIM115 (closed with the process's end)


def measure(cycles: int, warmup_s: float, run_args: list[str], workdir: Path, with_twin: bool = True) -> dict:
    env = isolated_env()
    ns = '/bench'
    floors = {}
    # run.sh --executor KIND sets every node's executor: the floors then use it too.
    chosen = (run_args[run_args.index('--executor') + 1]
              if '--executor' in run_args[:-1] else None)
    for name, spec in FLOORS.items():
        if name != LISTENER:   # the listener stays on the default executor
            spec = {**spec, 'executor': chosen or spec['executor']}
        payload = json.dumps({'name': name, 'namespace': ns, **spec})
        floors[name] = subprocess.Popen([sys.executable, '-c', FLOOR_NODE, payload], env=env,
                                        stdout=subprocess.DEVNULL, stderr=_log(workdir, name))
    # The twin: the robot process's traffic without its work, and a recorder's floor on it.
    twin_ns = ns + '_twin'
    twin_recorder = {**FLOORS['recorder'], 'name': 'twin_recorder', 'namespace': twin_ns,
                     'executor': chosen or FLOORS['recorder']['executor'],
                     'subscriptions': [(t, TWIN_DIAGNOSTICS, n) if n == contract.DIAGNOSTICS else (t, n)
                                       for t, n in _EVERY_TOPIC]}
    # As the graph runs: the three nodes in one process, or (--separate) one process each.
    groups = ([[name] for name in TWIN_NODES] if '--separate' in run_args else [list(TWIN_NODES)])
    twins: dict[str, subprocess.Popen] = {}
    for group in groups if with_twin else []:
        command = [sys.executable, str(REPO / 'scripts' / 'traffic_twin.py'),
                   '--executor', chosen or 'events', *(f'--node={name}' for name in group),
                   '--ros-args', '-r', f'__ns:={twin_ns}']
        label = 'twin robot process' if len(group) > 1 else f'twin {group[0]}'
        twins[label] = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL,
                                        stderr=_log(workdir, label))
    if with_twin:
        twins['twin recorder floor'] = subprocess.Popen(
            [sys.executable, '-c', FLOOR_NODE, json.dumps(twin_recorder)], env=env,
            stdout=subprocess.DEVNULL, stderr=_log(workdir, 'twin recorder floor'))
    load_before = os.getloadavg()
    run = subprocess.Popen(['bash', str(REPO / 'scripts' / 'run.sh'), '--cycles', str(cycles),
                            '--bag', str(workdir / 'bag'), '--ns', ns, '--no-report',
                            *run_args], env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True)
    procs: dict[int, Proc] = {p.pid: Proc(f'floor {name}', p.pid, 'floor') for name, p in floors.items()}
    procs.update({p.pid: Proc(name, p.pid, 'twin') for name, p in twins.items()})
    planner: int | None = None
    started_s: float | None = None
    try:
        while run.poll() is None:
            now = time.monotonic()
            for pid in children(run.pid):
                if pid not in procs:
                    name = process_name(pid)
                    # A child forked but not yet exec'd still shows its parent's command
                    # line (bash, snake_bringup): look again at the next sample.
                    if name and name not in ('bash', 'sleep', 'snake_bag', 'snake_bringup'):
                        procs[pid] = Proc(name, pid, 'node')
                        if name in ('gait_planner', 'snake_container'):   # the planner's process
                            planner = pid
            if planner is not None and started_s is None:
                started_s = now
            for proc in procs.values():
                t = ticks(proc.pid)
                if t is None:
                    continue
                proc.hwm_kib = max(proc.hwm_kib, vm_hwm_kib(proc.pid))
                if started_s is not None and now >= started_s + warmup_s:
                    planner_alive = planner is not None and ticks(planner) is not None
                    if planner_alive:
                        if proc.first is None:
                            proc.first = (now, t)
                        proc.last = (now, t)
            time.sleep(SAMPLE_PERIOD_S)
        output = run.stdout.read() if run.stdout else ''
        # A floor or twin that ended early would leave its row empty: say why instead.
        for name, p in (*floors.items(), *twins.items()):
            if p.poll() is not None:
                err = (workdir / f'{name}.log').read_text(errors='replace')
                raise SystemExit(f'bench_graph: {name} exited with {p.returncode}:\n{err[-2000:]}')
    finally:
        if run.poll() is None:
            run.send_signal(signal.SIGINT)
            run.wait(timeout=30)
        for p in (*floors.values(), *twins.values()):
            p.send_signal(signal.SIGTERM)
        for p in (*floors.values(), *twins.values()):
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
    load_after = os.getloadavg()
    if run.returncode != 0:
        raise SystemExit(f'bench_graph: run.sh exited with {run.returncode}:\n{output[-3000:]}')
    rows = []
    for proc in procs.values():
        window = (proc.last[0] - proc.first[0]) if proc.first and proc.last else 0.0
        rows.append({'process': proc.name, 'kind': proc.kind, 'cpu_core': proc.cpu,
                     'window_s': round(window, 2), 'peak_rss_mib': round(proc.hwm_kib / 1024, 1)})
    return {'cycles': cycles, 'warmup_s': warmup_s, 'run_args': run_args,
            'load_average_1min': [round(load_before[0], 2), round(load_after[0], 2)],
            'cpus': os.cpu_count(), 'processes': rows,
            'run_output_tail': output.strip().splitlines()[-3:]}


def table(result: dict) -> str:
    """The figures as a markdown table: node, CPU, its floor's CPU, ratio, peak RSS."""
    by_name = {r['process']: r for r in result['processes']}

    def pct(value: float | None) -> str:
        return '–' if value is None else f'{100 * value:.1f} %'

    lines = ['| process | CPU (of a core) | floor CPU | ratio | peak RSS | floor RSS |',
             '| --- | --- | --- | --- | --- | --- |']
    total = 0.0
    robot = [n for n in by_name if by_name[n]['kind'] == 'node']
    # Per-node processes, or one process holding the robot-side nodes (--one-process).
    for name in sorted(robot, key=lambda n: (n not in ROBOT_NODES, n)):
        if name == LISTENER:
            continue
        row = by_name[name]
        floor = by_name.get(f'floor {name}')
        cpu = row['cpu_core']
        fcpu = floor['cpu_core'] if floor else None
        if name != 'board_sim' and cpu is not None:
            total += cpu
        ratio = f'{cpu / fcpu:.2f}×' if cpu is not None and fcpu else '–'
        lines.append(f'| {name} | {pct(cpu)} | {pct(fcpu)} | {ratio} |'
                     f' {row["peak_rss_mib"]} MiB |'
                     f' {str(floor["peak_rss_mib"]) + " MiB" if floor else "–"} |')
    # The floors of all four robot-side nodes (also when they share one process).
    floor_total = sum(by_name[f'floor {n}']['cpu_core'] or 0.0 for n in ROBOT_NODES
                      if f'floor {n}' in by_name)
    ratio = f'{total / floor_total:.2f}×' if floor_total else '–'
    lines.append(f'| **robot side (all but board_sim)** | **{pct(total)}** |'
                 f' **{pct(floor_total)}** | **{ratio}** | | |')
    listener = by_name.get(f'floor {LISTENER}', {}).get('cpu_core')
    ratio = f'{total / listener:.2f}×' if listener else '–'
    lines.append(f'| **robot side vs the listener** (one bare subscriber of every topic) |'
                 f' **{pct(total)}** | **{pct(listener)}** | **{ratio}** | | |')
    twins = [by_name[n]['cpu_core'] for n in by_name if by_name[n]['kind'] == 'twin']
    if twins and None not in twins:
        twin = sum(twins)
        ratio = f'{total / twin:.2f}×' if twin else '–'
        lines.append(f'| **robot side vs its traffic alone** (traffic_twin.py and a recorder floor'
                     f' on its topics: {" + ".join(pct(t) for t in twins)}) | **{pct(total)}** |'
                     f' **{pct(twin)}** | **{ratio}** | | |')
        if listener:
            lines.append(f'| **the traffic alone vs the listener** | **{pct(twin)}** | **{pct(listener)}** |'
                         f' **{twin / listener:.2f}×** | | |')
    load = result['load_average_1min']
    lines.append('')
    lines.append(f'{result["cycles"]} cycles, steady window from {result["warmup_s"]:g} s after'
                 f' the planner started; load average (1 min) {load[0]} before, {load[1]}'
                 f' after, on {result["cpus"]} cores'
                 + (f'; run.sh {" ".join(result["run_args"])}' if result['run_args'] else ''))
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point: run, print the table, optionally write JSON."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--cycles', type=int, default=10, help='gait cycles (default 10)')
    parser.add_argument('--warmup-s', type=float, default=5.0,
                        help='seconds after the planner starts before measuring (default 5)')
    parser.add_argument('--out', type=Path, help='write the figures as JSON here')
    parser.add_argument('--no-twin', action='store_true',
                        help='leave out traffic_twin.py and its recorder floor (they take a share of the cores)')
    parser.add_argument('run_args', nargs='*', help='extra run.sh options (after --)')
    args = parser.parse_args(argv)
    if args.cycles < 1:
        parser.error('--cycles must be at least 1')
    with tempfile.TemporaryDirectory(prefix='bench_graph_') as tmp:
        result = measure(args.cycles, args.warmup_s, args.run_args, Path(tmp), not args.no_twin)
    text = table(result)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({**result, 'table': text}, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
