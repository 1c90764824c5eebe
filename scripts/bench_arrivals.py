#!/usr/bin/env python3
"""Do the joints arrive together? Per move, the spread of the servos' true arrival times.

    scripts/bench_arrivals.py [--runs 3] [--cycles 3] [--baud 9600 --baud 115200] [--out FILE.json]

Runs the default graph (``scripts/run.sh --cycles N --arrivals FILE --baud B --no-report``)
``--runs`` times per baud rate. board_sim writes one line per servo move: its command time and
its exact arrival, or that it was superseded (a newer frame for the servo came first). A
Table 1 move is the frames of one row (their command times within MOVE_GAP_S of each other);
its spread is the latest minus the earliest arrival of its servos, and it reached its target
when none of them was superseded. Prints, per baud rate and run, the moves that reached their
targets, the worst and the median spread; the goal is every move reaching its target with a
spread of at most 1 ms.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / 'src' / 'snake_msgs_py'))
sys.path.insert(0, str(REPO / 'src' / 'snake_servo_driver'))

from snake_msgs_py.testing import isolated_env  # noqa: E402
from snake_servo_driver.sim.pty import read_arrivals  # noqa: E402

# Frames of one row go out within one burst (tens of ms even at 9600 baud with fillers); rows
# are a move time apart (hundreds of ms): a larger gap between command times starts a move.
MOVE_GAP_S = 0.1
GOAL_SPREAD_MS = 1.0


def moves(rows: list[dict[str, int | None]]) -> list[list[dict[str, int | None]]]:
    """The truth rows grouped into moves by their command times."""
    out: list[list[dict[str, int | None]]] = []
    last_ns: int | None = None
    for row in sorted(rows, key=lambda r: int(r['command_time_ns'] or 0)):
        t = int(row['command_time_ns'] or 0)
        if last_ns is None or t - last_ns > MOVE_GAP_S * 1e9:
            out.append([])
        out[-1].append(row)
        last_ns = t
    return out


def figures(rows: list[dict[str, int | None]]) -> dict[str, object]:
    """Moves reaching their targets, and their spreads (ms), from one run's truth rows."""
    spreads, superseded = [], 0
    for move in moves(rows):
        if any(r['superseded'] for r in move):
            superseded += 1
            continue
        arrivals = [int(r['arrival_time_ns'] or 0) for r in move]
        spreads.append((max(arrivals) - min(arrivals)) / 1e6)
    return {'moves': len(spreads) + superseded, 'reached': len(spreads), 'superseded': superseded,
            'worst_spread_ms': max(spreads, default=float('nan')),
            'median_spread_ms': statistics.median(spreads) if spreads else float('nan'),
            'spreads_ms': [round(s, 3) for s in spreads]}


def run_once(baud: int, cycles: int, workdir: Path, extra: list[str]) -> dict[str, object]:
    """One run.sh run at ``baud``; its figures."""
    arrivals = workdir / f'arrivals_{baud}.csv'
    arrivals.unlink(missing_ok=True)
    bag = workdir / f'bag_{baud}_{os.getpid()}_{len(list(workdir.iterdir()))}'
    done = subprocess.run(['bash', str(REPO / 'scripts' / 'run.sh'), '--cycles', str(cycles),
                           '--baud', str(baud), '--arrivals', str(arrivals), '--bag', str(bag),
                           '--no-report', *extra], env=isolated_env(), capture_output=True,
                          text=True, timeout=600)
    if done.returncode != 0:
        raise SystemExit(f'bench_arrivals: run.sh exited with {done.returncode}:\n'
                         f'{done.stdout[-2000:]}{done.stderr[-2000:]}')
    return figures(read_arrivals(arrivals))


def main(argv: list[str] | None = None) -> int:
    """Entry point: run, print a line per run and the worst over the runs, optionally write JSON."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--runs', type=int, default=3, help='runs per baud rate (default 3)')
    p.add_argument('--cycles', type=int, default=3, help='gait cycles per run (default 3)')
    p.add_argument('--baud', type=int, action='append', help='baud rates (default 9600 and 115200)')
    p.add_argument('--out', type=Path, help='write the figures as JSON here')
    p.add_argument('run_args', nargs='*', help='extra run.sh options (after --)')
    args = p.parse_args(argv)
    result: dict[str, object] = {'cycles': args.cycles, 'run_args': args.run_args,
                                 'load_average_1min': round(os.getloadavg()[0], 2), 'bauds': {}}
    with tempfile.TemporaryDirectory(prefix='bench_arrivals_') as tmp:
        for baud in args.baud or [9600, 115200]:
            runs = [run_once(baud, args.cycles, Path(tmp), args.run_args) for _ in range(args.runs)]
            result['bauds'][str(baud)] = runs   # type: ignore[index]
            for n, r in enumerate(runs, 1):
                print(f'{baud} baud, run {n}: {r["reached"]} of {r["moves"]} moves reached their'
                      f' targets; spread worst {r["worst_spread_ms"]:.2f} ms, median'
                      f' {r["median_spread_ms"]:.2f} ms')
            worst = max(float(r['worst_spread_ms']) for r in runs)
            missed = sum(int(r['superseded']) for r in runs)
            ok = worst <= GOAL_SPREAD_MS and missed == 0
            print(f'{baud} baud, worst over {len(runs)} runs: {worst:.2f} ms, {missed} moves'
                  f' superseded: goal (every move, ≤ {GOAL_SPREAD_MS:g} ms) {"met" if ok else "NOT met"}')
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
