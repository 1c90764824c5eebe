#!/usr/bin/env python3
"""Servo driver benchmarks on board_sim (a script, not a test): latency and arrival spread.

The Table 1 gait is run row by row, per baud rate and sync configuration: the next row goes
out once joint_states report every joint within --tolerance-deg of its target (0.2° by
default: the joints have arrived, so no servo is redirected before it arrives and every move
is measured; 2° steps as early as the gait planner's tolerance, where a joint still finishing
is superseded and its move left out). Measured at board_sim:
1. Latency: time from each joint_targets publish to the last byte of its frames (the first
   frame per joint) arriving at board_sim, as a ratio to the wire-time floor of the four
   frames (16 bytes x 10 / baud), median and p99.
2. Arrival spread: per move, the spread of the servos' arrival times at board_sim and the
   move time over its ideal (max |Δθ| / 95 °/s), the paper's way versus synchronised.

Run with the venv (scripts/env.sh sets PATH):
  source scripts/env.sh && python src/snake_servo_driver/benchmarks/bench_servo.py [--markdown FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

from snake_msgs_py.testing import NodeProcess, isolated_env, wait_until

from snake_servo_driver.sc16a.calibration import joint_calibration
from snake_servo_driver.sim.pty import read_events

from probe import MAX_SPEED, TABLE_1, TargetProbe, speeds_for

CAL = joint_calibration('servo')
# (sync_mode, max_filler_bytes) runs; the first is the paper's way, the baseline.
CONFIGS = ('paper 0', 'synchronised 48', 'synchronised 0')


class Rig(TargetProbe):
    """board_sim + servo_driver processes and an in-process publisher on one isolated graph."""

    def __init__(self, baud: int, mode: str, fillers: int, workdir: Path,
                 pythonpath: str | None = None, trace: bool = False) -> None:
        self.baud = baud
        # A claimed domain, not a fixed one: another engineer's run of this script on the same
        # machine and domain would send its targets to this driver too.
        self.env = isolated_env()
        domain = int(self.env['ROS_DOMAIN_ID'])
        self.events = workdir / f'events-{baud}-{mode}-{fillers}.jsonl'
        self.trace = workdir / f'trace-{baud}-{mode}-{fillers}.jsonl' if trace else None
        if pythonpath:
            # Another copy of the package (e.g. an older commit) for a before/after comparison.
            self.env['PYTHONPATH'] = os.pathsep.join(filter(None, [pythonpath, self.env.get('PYTHONPATH')]))
            sim_cmd = [sys.executable, '-m', 'snake_servo_driver.sim.sc16a_sim']
            drv_cmd = [sys.executable, '-m', 'snake_servo_driver.node']
        else:
            sim_cmd, drv_cmd = [shutil.which('board_sim')], [shutil.which('servo_driver')]
        if trace:
            drv_cmd = [sys.executable, str(Path(__file__).with_name('trace_driver.py')), str(self.trace)]
        self.sim = NodeProcess(sim_cmd + ['--baud', str(baud), '--events', str(self.events)],
                               self.env, 'board_sim', workdir)
        path = wait_until(lambda: self.sim.stdout().endswith('\n') and self.sim.stdout().splitlines()[0],
                          30, 'board_sim path')
        self.drv = NodeProcess(drv_cmd + ['--ros-args', '-p', f'port:={path}',
                                '-p', f'sc16a.baudrate:={baud}', '-p', f'sc16a.sync_mode:={mode}',
                                '-p', f'sc16a.max_filler_bytes:={fillers}'],
                               self.env, 'servo_driver', workdir)
        super().__init__(domain, 'servo_bench', time.monotonic)

    def close(self) -> None:
        super().close()
        self.drv.stop(signal.SIGINT)
        self.sim.stop(signal.SIGINT)


def bench_latency(rig: Rig, pubs: list[tuple[float, tuple]]) -> dict:
    """Latency of each published target (publish time, target deg) to the last byte of its
    first frame per joint at the board; 'last' maps publish time to that byte's time."""
    frames = [e for e in read_events(rig.events) if e['kind'] == 'frame']
    floor = 16 * 10 / rig.baud
    lat = []
    last = {}
    for i, (t_pub, target) in enumerate(pubs):
        t_next = pubs[i + 1][0] if i + 1 < len(pubs) else math.inf
        want = {ch: CAL.position_value(a) for ch, a in enumerate(target, 1)}
        first = {}
        for f in frames:
            if t_pub < f['t'] < t_next and want.get(f['channel']) == f['position'] and f['channel'] not in first:
                first[f['channel']] = f['t']
        if len(first) == 4:
            lat.append(max(first.values()) - t_pub)
            last[t_pub] = max(first.values())
    lat.sort()
    p99 = lat[min(len(lat) - 1, math.ceil(0.99 * len(lat)) - 1)]
    return {'n': len(lat), 'floor_ms': floor * 1e3, 'median_ms': statistics.median(lat) * 1e3,
            'p99_ms': p99 * 1e3, 'median_ratio': statistics.median(lat) / floor, 'p99_ratio': p99 / floor,
            'last': last}


# Segments of the target path, in order (bench_trace); they add up to the latency.
TRACE_SEGMENTS = (
    ('publish -> intake take (its thread)', 'pub', 'intake'),
    ('intake take -> callback (owner executor)', 'intake', 'cb'),
    ('validation (submit_target)', 'cb', 'submitted'),
    ('service up to the plan (read replies, line check)', 'submitted', 'plan0'),
    ('plan (start angles, sync.py, encoding)', 'plan0', 'plan1'),
    ('plan -> write()', 'plan1', 'write0'),
    ('write() call', 'write0', 'write1'),
    ('write -> board_sim read (pty, board_sim wake-up)', 'write1', 'rx'),
    ('board_sim read -> last frame byte (wire model)', 'rx', 'last'),
)


def bench_trace(rig: Rig, pubs: list[tuple[float, tuple]], last: dict[float, float]) -> dict:
    """Per target, timestamps along the path (trace_driver.py's events, board_sim's rx log),
    and per segment the median, p90 and max in ms; only targets written from their callback."""
    trace = [json.loads(line) for line in rig.trace.read_text().splitlines()]
    rx = [e for e in read_events(rig.events) if e['kind'] == 'rx']
    by_kind: dict[str, list[dict]] = {}
    for ev in trace:
        by_kind.setdefault(ev['kind'], []).append(ev)

    def first(kind: str, lo: float, hi: float) -> dict | None:
        return next((e for e in by_kind.get(kind, ()) if lo <= e['t0'] and e['t1'] <= hi), None)
    rows, from_timer = [], 0
    for i, (t_pub, _) in enumerate(pubs):
        t_next = pubs[i + 1][0] if i + 1 < len(pubs) else math.inf
        if t_pub not in last:
            continue
        cb = first('callback', t_pub, t_next)
        send = first('send_move', t_pub, t_next)
        if cb is None or send is None:
            continue
        # The intake's take starts before the callback (it hands over before it returns).
        taken = next((e for e in by_kind.get('intake', ()) if t_pub <= e['t0'] <= cb['t0']), None)
        if not (cb['t0'] <= send['t0'] and send['t1'] <= cb['t1']):
            from_timer += 1   # the line was busy: the timer sent it later
            continue
        sub, plan, write, bplan = (first(k, cb['t0'], cb['t1']) for k in ('submit', 'plan', 'write', 'board_plan'))
        if sub is None or plan is None or write is None:
            continue
        seen, t_rx = '', None
        for e in rx:
            if e['t'] >= write['t0']:
                seen += e['hex']
                if write['hex'] in seen:
                    t_rx = e['t']
                    break
        if t_rx is None:
            continue
        rows.append({'pub': t_pub, 'intake': taken['t0'] if taken else t_pub, 'cb': cb['t0'], 'submitted': sub['t1'], 'plan0': plan['t0'],
                     'plan1': plan['t1'], 'write0': write['t0'], 'write1': write['t1'], 'rx': t_rx,
                     'last': last[t_pub], 'cb_end': cb['t1'],
                     'bplan0': bplan['t0'] if bplan else plan['t0'], 'bplan1': bplan['t1'] if bplan else plan['t1']})
    plans = by_kind.get('board_plan', [])
    cache = by_kind.get('plan_cache', [{}])[-1]
    out = {'n': len(rows), 'from_timer': from_timer, 'segments': [],
           'plans': f'{len(plans)} plans, {sum(1 for e in plans if e.get("moving"))} with a joint still moving,'
                    f' plan cache {cache.get("hits", "-")} hits / {cache.get("misses", "-")} misses'}
    for label, a, b in TRACE_SEGMENTS + (('(of the plan: the board\'s planner, sync.py)', 'bplan0', 'bplan1'),
                                         ('(after the write: rest of the callback)', 'write1', 'cb_end'),
                                         ('total', 'pub', 'last')):
        d = sorted((r[b] - r[a]) * 1e3 for r in rows)
        if d:
            out['segments'].append((label, statistics.median(d), d[min(len(d) - 1, math.ceil(0.9 * len(d)) - 1)],
                                    d[-1]))
    return out


def bench_spread(rig: Rig, cycles: int, settle_s: float,
                 tolerance_deg: float) -> tuple[list[dict], list[tuple[float, tuple]]]:
    """Run the gait row by row (next row once joint_states are within tolerance_deg of the
    target, then settle_s); per move the measured arrival spread and move time at the board,
    and the publishes."""
    tau = 10 / rig.baud
    rig.publish(TABLE_1[0], [MAX_SPEED] * 4)
    wait_until(lambda: rig.at(TABLE_1[0], 0.2), 60, 'row 1')
    time.sleep(0.2)
    marks = []
    for _ in range(cycles):
        for k in range(6):
            a, b = TABLE_1[k], TABLE_1[k + 1]
            t = rig.publish(b, speeds_for(a, b))
            marks.append((t, k, a, b))
            wait_until(lambda: rig.at(b, tolerance_deg), 60, f'row {k + 2}')
            time.sleep(settle_s)
    time.sleep(0.6)
    moves = [e for e in read_events(rig.events) if e['kind'] == 'move']
    out = []
    for i, (t, k, a, b) in enumerate(marks):
        t_next = marks[i + 1][0] if i + 1 < len(marks) else math.inf
        last = {}
        for m in moves:
            if t < m['t_command'] < t_next:
                last[m['channel']] = m
        first_cmd = min(m['t_command'] for m in moves if t < m['t_command'] < t_next)
        # A servo whose next frame came before it arrived never "arrived": leave that move out.
        if any(m['channel'] == f['channel'] and f['t_command'] < m['t_command'] < f['t_arrival']
               for f in last.values() for m in moves):
            out.append({'move': k + 1, 'superseded': True})
            continue
        arrivals = [last[ch]['t_arrival'] for ch in range(1, 5) if a[ch - 1] != b[ch - 1]]
        ideal = max(abs(y - x) for x, y in zip(a, b)) / MAX_SPEED
        start = first_cmd - 4 * tau   # the move's first frame began 4 bytes before it acted
        out.append({'move': k + 1, 'superseded': False, 'spread_ms': (max(arrivals) - min(arrivals)) * 1e3,
                    'move_ratio': (max(arrivals) - start) / ideal})
    return out, [(t, b) for t, _, _, b in marks]


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--cycles', type=int, default=10, help='gait cycles per configuration')
    p.add_argument('--tolerance-deg', type=float, default=0.2,
                   help='next row once every joint is within this of its target (default 0.2: '
                        'arrived, every move measured; 2 = the gait planner\'s tolerance)')
    p.add_argument('--settle-s', type=float, default=0.0,
                   help='wait after that before the next row (default 0)')
    p.add_argument('--markdown', help='write the results as markdown here')
    p.add_argument('--baud', type=int, action='append', choices=(9600, 115200),
                   help='only this baud rate (repeatable; default both)')
    p.add_argument('--config', action='append', choices=CONFIGS,
                   help='only this configuration (repeatable; default all; spreads need paper 0)')
    p.add_argument('--pythonpath', help='run board_sim and servo_driver from the snake_servo_driver '
                                        'package in this folder (e.g. an older commit, as a baseline)')
    p.add_argument('--trace', action='store_true',
                   help='run servo_driver under trace_driver.py and print where the latency goes')
    opts = p.parse_args(argv)
    if not 0.05 <= opts.tolerance_deg <= 10:
        p.error(f'--tolerance-deg {opts.tolerance_deg} is outside [0.05, 10] degrees')
    if not shutil.which('board_sim') or not shutil.which('servo_driver'):
        sys.exit('board_sim/servo_driver not on PATH: source scripts/env.sh first')
    work = Path(tempfile.mkdtemp(prefix='bench-servo-'))
    lat, spread = {}, {}
    bauds = tuple(opts.baud or (9600, 115200))
    configs = tuple(c for c in CONFIGS if not opts.config or c in opts.config)
    traces = {}
    for baud in bauds:
        for mode in configs:
            rig = Rig(baud, mode.split()[0], int(mode.split()[1]), work, opts.pythonpath, opts.trace)
            try:
                spread[baud, mode], pubs = bench_spread(rig, opts.cycles, opts.settle_s, opts.tolerance_deg)
                lat[baud, mode] = bench_latency(rig, pubs)
            finally:
                rig.close()
            if opts.trace:
                traces[baud, mode] = bench_trace(rig, pubs, lat[baud, mode]['last'])
            print(f'{baud} {mode}: latency', {k: v for k, v in lat[baud, mode].items() if k != 'last'}, flush=True)
            for r in spread[baud, mode]:
                if r['superseded']:
                    print(f'   move {r["move"]}: superseded before arrival (left out)')
                else:
                    print(f'   move {r["move"]}: spread {r["spread_ms"]:.2f} ms, move time/ideal {r["move_ratio"]:.4f}')
    lines = ['## Latency: joint_targets publish -> last byte of its frames at board_sim', '',
             '| baud | sync mode, max filler bytes | targets | floor (16 B) ms | median ms | p99 ms | median / floor | p99 / floor |',
             '|---|---|---|---|---|---|---|---|']
    for (baud, mode), r in lat.items():
        lines.append(f'| {baud} | {mode} | {r["n"]} | {r["floor_ms"]:.2f} | {r["median_ms"]:.2f} | {r["p99_ms"]:.2f}'
                     f' | {r["median_ratio"]:.2f} | {r["p99_ratio"]:.2f} |')
    for (baud, mode), tr in traces.items():
        lines += ['', f'## Where the latency goes, {baud} baud, {mode} ({tr["n"]} targets written from their'
                  f' callback, {tr["from_timer"]} from the timer)', '',
                  tr['plans'] + '.', '', '| segment | median ms | p90 ms | max ms |', '|---|---|---|---|']
        lines += [f'| {label} | {m:.3f} | {p:.3f} | {x:.3f} |' for label, m, p, x in tr['segments']]
    for baud in bauds:
        for ours in configs[1:] if configs[0] == CONFIGS[0] else ():
            lines += ['', f'## Arrival spread at board_sim, Table 1 gait, {baud} baud, ours = {ours}'
                      f' ({opts.cycles} cycles, worst per move)', '',
                      '| move | paper spread ms | ours spread ms | ours / paper | paper move time / ideal'
                      ' | ours move time / ideal | moves measured (paper, ours) |',
                      '|---|---|---|---|---|---|---|']
            for k in range(1, 7):
                pp = [r for r in spread[baud, CONFIGS[0]] if r['move'] == k and not r['superseded']]
                oo = [r for r in spread[baud, ours] if r['move'] == k and not r['superseded']]
                if not pp or not oo:
                    lines.append(f'| {k} | | | | | | {len(pp)}, {len(oo)} |')
                    continue
                ps, os_ = max(r['spread_ms'] for r in pp), max(r['spread_ms'] for r in oo)
                pm, om = max(r['move_ratio'] for r in pp), max(r['move_ratio'] for r in oo)
                lines.append(f'| {k} | {ps:.2f} | {os_:.2f} | {os_ / ps:.3f} | {pm:.4f} | {om:.4f} | {len(pp)}, {len(oo)} |')
    text = '\n'.join(lines) + '\n'
    print(text)
    if opts.markdown:
        Path(opts.markdown).write_text(text)


if __name__ == '__main__':
    main()
