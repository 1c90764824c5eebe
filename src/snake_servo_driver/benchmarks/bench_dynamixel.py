#!/usr/bin/env python3
"""Dynamixel benchmarks on dxl_sim (a script, not a test): arrival spread, move time, latency.

The Table 1 gait (Table 5 speeds, as the gait planner publishes them) through the real
servo_driver process (board dynamixel) on a dxl_sim process, per bus baud rate and profile,
measured with the simulator's truth (its arrivals CSV, CLOCK_REALTIME ns):
1. Arrival spread per move: last minus first arrival of the joints that move.
2. Move time against ideal: last arrival minus the Sync Write's act time (its last byte at
   the servos), over max |Δθ| / 95 °/s.
3. Latency: joint_targets publish to the last byte of its Sync Write at the bus, against
   the wire floor (Sync Write bytes × 10 / baud), median and p99.
The next row is published once joint_states are within 0.3° of the target (so no move is
cut short, which would hide the velocity-based profile's spread).

  source scripts/env.sh && python src/snake_servo_driver/benchmarks/bench_dynamixel.py [--markdown FILE]
"""

from __future__ import annotations

import argparse
import math
import shutil
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

from snake_msgs_py.testing import NodeProcess, isolated_env, wait_until

from snake_servo_driver.dynamixel import table as T
from snake_servo_driver.dynamixel.link import SYNC_OVERHEAD_BYTES
from snake_servo_driver.sim.pty import read_arrivals

from probe import MAX_SPEED, TABLE_1, TargetProbe, speeds_for

PROFILES = ('velocity', 'time')      # the usual driver's way first: the baseline
POLL_HZ = {57_600: 30.0, 1_000_000: 100.0}
# One Sync Write of the move block for 4 servos (no byte stuffing in these values).
SYNC_WRITE_BYTES = SYNC_OVERHEAD_BYTES + 4 * (1 + T.MOVE_BLOCK_SIZE)


def goal(angle_deg: float) -> int:
    return T.position_from_rad(math.radians(angle_deg))


class Rig(TargetProbe):
    """dxl_sim + servo_driver processes and an in-process publisher on one isolated graph."""

    def __init__(self, baud: int, profile: str, workdir: Path, domain: int) -> None:
        self.baud = baud
        self.env = isolated_env(domain)
        self.arrivals = workdir / f'arrivals-{baud}-{profile}.csv'
        self.sim = NodeProcess([shutil.which('dxl_sim'), '--baud', str(baud), '--arrivals', str(self.arrivals)],
                               self.env, 'dxl_sim', workdir)
        path = wait_until(lambda: self.sim.stdout().endswith('\n') and self.sim.stdout().splitlines()[0],
                          30, 'dxl_sim path')
        self.drv = NodeProcess([shutil.which('servo_driver'), '--ros-args', '-p', f'port:={path}',
                                '-p', 'board:=dynamixel', '-p', f'dynamixel.baudrate:={baud}',
                                '-p', f'dynamixel.profile:={profile}', '-p', f'poll_rate_hz:={POLL_HZ[baud]}'],
                               self.env, 'servo_driver', workdir)
        super().__init__(domain, 'dxl_bench', time.time_ns)

    def close(self) -> None:
        super().close()
        self.drv.stop(signal.SIGINT)
        self.sim.stop(signal.SIGINT)


def run_gait(rig: Rig, cycles: int) -> list[dict]:
    """Run the gait; per move the truth: spread, move time / ideal, latency."""
    rig.publish(TABLE_1[0], [MAX_SPEED] * 4)
    wait_until(lambda: rig.at(TABLE_1[0], 0.3), 60, 'row 1')
    marks = []
    for _ in range(cycles):
        for k in range(6):
            a, b = TABLE_1[k], TABLE_1[k + 1]
            marks.append((rig.publish(b, speeds_for(a, b)), k, a, b))
            wait_until(lambda: rig.at(b, 0.3), 60, f'row {k + 2}')
    # The last arrival is written when it happens; wait until the CSV holds it.
    wait_until(lambda: sum(1 for r in read_arrivals(rig.arrivals) if r['command_time_ns'] > marks[-1][0]) >= 4,
               10, 'the last arrivals')
    rows = read_arrivals(rig.arrivals)
    floor_s = SYNC_WRITE_BYTES * 10 / rig.baud
    out = []
    for i, (t_pub, k, a, b) in enumerate(marks):
        t_next = marks[i + 1][0] if i + 1 < len(marks) else math.inf
        mine = {r['id']: r for r in rows if t_pub < r['command_time_ns'] < t_next
                and r['goal_position'] == goal(b[r['id'] - 1])}
        if len(mine) < 4:
            out.append({'move': k + 1, 'missing': 4 - len(mine)})
            continue
        if any(r['superseded'] for r in mine.values()):
            out.append({'move': k + 1, 'superseded': True})
            continue
        command = {r['command_time_ns'] for r in mine.values()}
        moving = [r for r in mine.values() if r['goal_position'] != r['start_position']]
        arrivals = [r['arrival_time_ns'] for r in moving]
        ideal_s = max(abs(y - x) for x, y in zip(a, b)) / MAX_SPEED
        out.append({'move': k + 1, 'packets': len(command),
                    'spread_ms': (max(arrivals) - min(arrivals)) / 1e6,
                    'move_ratio': (max(arrivals) - min(command)) / 1e9 / ideal_s,
                    'latency_ms': (max(command) - t_pub) / 1e6, 'floor_ms': floor_s * 1e3})
    return out


def p99(values):
    v = sorted(values)
    return v[min(len(v) - 1, math.ceil(0.99 * len(v)) - 1)]


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--cycles', type=int, default=5, help='gait cycles per configuration')
    p.add_argument('--markdown', help='write the results as markdown here')
    p.add_argument('--baud', type=int, action='append', choices=tuple(POLL_HZ),
                   help='only this baud rate (repeatable; default both)')
    opts = p.parse_args(argv)
    if not shutil.which('dxl_sim') or not shutil.which('servo_driver'):
        sys.exit('dxl_sim/servo_driver not on PATH: source scripts/env.sh first')
    work = Path(tempfile.mkdtemp(prefix='bench-dxl-'))
    results = {}
    domain = 170
    for baud in tuple(opts.baud or POLL_HZ):
        for profile in PROFILES:
            domain += 1
            rig = Rig(baud, profile, work, domain)
            try:
                results[baud, profile] = run_gait(rig, opts.cycles)
            finally:
                rig.close()
            for r in results[baud, profile]:
                print(f'{baud} {profile} {r}', flush=True)
    lines = ['| baud | profile | moves | Sync Writes per move | spread median ms | spread max ms |'
             ' move time / ideal median | max | latency median ms | p99 ms | floor ms |'
             ' median / floor | p99 / floor |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    for (baud, profile), rs in results.items():
        ok = [r for r in rs if 'spread_ms' in r]
        bad = len(rs) - len(ok)
        if not ok:
            lines.append(f'| {baud} | {profile} | 0 of {len(rs)} | | | | | | | | | | |')
            continue
        spread = [r['spread_ms'] for r in ok]
        ratio = [r['move_ratio'] for r in ok]
        lat = [r['latency_ms'] for r in ok]
        floor = ok[0]['floor_ms']
        lines.append(
            f'| {baud} | {profile} | {len(ok)}{f" (+{bad} left out)" if bad else ""} |'
            f' {max(r["packets"] for r in ok)} | {statistics.median(spread):.2f} | {max(spread):.2f} |'
            f' {statistics.median(ratio):.4f} | {max(ratio, key=lambda x: abs(x - 1)):.4f} |'
            f' {statistics.median(lat):.2f} | {p99(lat):.2f} | {floor:.2f} |'
            f' {statistics.median(lat) / floor:.2f} | {p99(lat) / floor:.2f} |')
    text = '\n'.join(lines)
    print(text)
    if opts.markdown:
        Path(opts.markdown).write_text(text + '\n')


if __name__ == '__main__':
    main()
