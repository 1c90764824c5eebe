#!/usr/bin/env python3
"""board_sim memory over a long run (a script, not a test): resident set size at start and end.

Starts a board_sim process (by default with --events and --arrivals, so the streamed logs
are part of what is measured) and drives it for --minutes with driver-like traffic: the
servo driver's own core (SC16ACore, no ROS graph) polls every joint at its default
rate and sends the paper's Table 1 gait closed-loop (the next row once every joint is
within 2° of its target). Every --sample-s it reads board_sim's VmRSS from /proc and prints
it; at the end it reports RSS at start (after --warmup-s of traffic), at the end, the
growth, and the traffic the board saw. Goal: flat within 1 MB over 10 minutes.

Run with the venv (scripts/env.sh sets PATH):
  source scripts/env.sh && python src/snake_servo_driver/benchmarks/board_sim_memory.py [--minutes 10]
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path

from snake_msgs_py import contract
from snake_msgs_py.testing import NodeProcess, wait_until

from snake_servo_driver.sc16a.calibration import default_calibration
from snake_servo_driver.sc16a.config import SC16AConfig
from snake_servo_driver.sc16a.core import SC16ACore
from snake_servo_driver.sim.pty import read_arrivals

TABLE_1 = [(-45, 45, -45, 45), (-3, 19, -30, 38), (35, -25, 13, 3), (45, -45, 45, -45),
           (1, -17, 28, -37), (-36, 27, -16, 0), (-45, 45, -45, 45)]
MAX_SPEED_DEG_S = contract.JOINT_SPEED_LIMIT_DEG_S
ROW_TIMEOUT_S = 5.0   # next row anyway after this long (a lost reply must not stall the run)


def rss_kib(pid: int) -> int:
    """Resident set size of process ``pid`` in KiB (VmRSS of /proc/PID/status)."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1])
    raise RuntimeError(f'no VmRSS in /proc/{pid}/status')


def speeds_for(start: tuple, target: tuple) -> list[float]:
    """Table 5 velocities (deg/s): the largest |Δθ| at 95 °/s, the others proportional."""
    d = [abs(b - a) for a, b in zip(start, target)]
    return [MAX_SPEED_DEG_S * x / max(d) for x in d]


def main() -> None:
    """Run the benchmark and print the RSS samples and the summary."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--minutes', type=float, default=10.0, help='length of the measured run (min)')
    ap.add_argument('--baud', type=int, default=9600)
    ap.add_argument('--warmup-s', type=float, default=10.0, help='traffic before the start sample (s)')
    ap.add_argument('--sample-s', type=float, default=60.0, help='seconds between RSS samples')
    ap.add_argument('--no-logs', action='store_true', help='run board_sim without --events/--arrivals')
    ap.add_argument('--pythonpath', help='run board_sim from the snake_servo_driver package in this '
                                         'folder instead (e.g. an older commit, as a baseline)')
    opts = ap.parse_args()

    names = list(contract.JOINT_NAMES)
    with tempfile.TemporaryDirectory(prefix='board_sim_memory_') as tmp:
        work = Path(tmp)
        env = dict(os.environ)
        if opts.pythonpath:
            env['PYTHONPATH'] = os.pathsep.join(filter(None, [opts.pythonpath, env.get('PYTHONPATH')]))
            argv = [sys.executable, '-m', 'snake_servo_driver.sim.sc16a_sim', '--baud', str(opts.baud)]
        else:
            argv = [shutil.which('board_sim'), '--baud', str(opts.baud)]
        arrivals_file = None if opts.no_logs or opts.pythonpath else work / 'arrivals.csv'
        if not opts.no_logs:
            argv += ['--events', str(work / 'events.jsonl')]
        if arrivals_file is not None:   # (a baseline from before --arrivals has only --events)
            argv += ['--arrivals', str(arrivals_file)]
        sim = NodeProcess(argv, env, 'board_sim', work)
        path = wait_until(lambda: sim.stdout().endswith('\n') and sim.stdout().splitlines()[0], 30,
                          'board_sim path')
        core = SC16ACore(SC16AConfig(port=path, baudrate=opts.baud, joint_names=names,
                                            channels=(1, 2, 3, 4), calibration=default_calibration(names)),
                               time.monotonic)
        rows = moves = 0
        row = 0
        row_t = float('-inf')
        samples: list[tuple[float, int]] = []
        t0 = time.monotonic()
        t_start = t0 + opts.warmup_s
        t_end = t_start + opts.minutes * 60.0
        next_sample = t_start
        try:
            while True:
                now = time.monotonic()
                core.service(now)
                core.take_written()   # servo_commands in the node; dropped here
                pos = core.positions_rad(now)
                target = TABLE_1[row % len(TABLE_1)]
                arrived = pos is not None and all(abs(math.degrees(p) - a) <= 2.0 for p, a in zip(pos, target))
                if pos is not None and (arrived or now - row_t > ROW_TIMEOUT_S):
                    start = TABLE_1[row % len(TABLE_1)]
                    row += 1
                    nxt = TABLE_1[row % len(TABLE_1)]
                    if nxt == start:   # row 7 repeats row 1: skip the empty move
                        row += 1
                        nxt = TABLE_1[row % len(TABLE_1)]
                    speeds = [math.radians(v) for v in speeds_for(start, nxt)]
                    if core.submit_target(names, [math.radians(a) for a in nxt], speeds, now) == '':
                        moves += 1
                    rows += 1
                    row_t = now
                if now >= next_sample:
                    samples.append((now - t_start, rss_kib(sim.proc.pid)))
                    print(f'  t = {samples[-1][0] / 60:5.1f} min  board_sim RSS {samples[-1][1] / 1024:7.2f} MiB',
                          flush=True)
                    if now >= t_end:
                        break
                    next_sample = min(next_sample + opts.sample_s, t_end)
                time.sleep(0.002)   # a pacing loop like the node's timer, not a synchronisation
        finally:
            core.close()
            rc = sim.stop(signal.SIGINT)
        c = core.counters
        arrivals = None if arrivals_file is None else len(read_arrivals(arrivals_file))
        log_mib = 0.0 if opts.no_logs else sum(f.stat().st_size for f in work.iterdir()) / 2**20
        first, last = samples[0][1], samples[-1][1]
        print(f'\nboard_sim{" from " + opts.pythonpath if opts.pythonpath else ""} at {opts.baud} baud, {opts.minutes:g} min of driver traffic '
              f'({"no logs" if opts.no_logs else "--events" if arrivals is None else "--events and --arrivals"}'
              f' streamed), exit code {rc}')
        print(f'  traffic: {c.bytes_sent} bytes to the board, {c.frames_sent} frames, {moves} moves, '
              f'{c.replies} replies' + ('' if arrivals is None else f', {arrivals} arrival rows')
              + ('' if opts.no_logs else f', {log_mib:.1f} MiB of logs'))
        print(f'  RSS start {first / 1024:.2f} MiB, end {last / 1024:.2f} MiB, '
              f'growth {(last - first) / 1024:+.3f} MiB; max - min over the run '
              f'{(max(s for _, s in samples) - min(s for _, s in samples)) / 1024:.3f} MiB; goal: within 1 MB')


if __name__ == '__main__':
    main()
