#!/usr/bin/env python3
"""Do the joints arrive together? Per move, the spread of the servos' true arrival times.

    scripts/bench_arrivals.py [--runs 3] [--cycles 3] [--baud 9600 --baud 115200] [--out FILE.json] [--keep DIR]

Runs the default graph (``scripts/run.sh --cycles N --arrivals FILE --baud B --no-report``)
``--runs`` times per baud rate. board_sim writes one line per servo frame: its command time
and its exact arrival, or that it was superseded (a newer frame for the servo came first). A
row's move is each servo's last frame before the next row (figures()); its spread is the
latest minus the earliest arrival of the servos it moves, and it reached its target when
none of those frames was superseded (by the next row's). Prints, per baud rate and run, the moves that reached their
targets, the worst and the median spread; the goal is every move reaching its target with a
spread of at most 1 ms. Rows come from the run's bag (joint_targets publish times); row 0 is
the start pose, and a row's number is its place in the bag. ``--keep`` keeps each run's
arrivals CSV and bag to look into a move.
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

from snake_msgs_py.bag import BagReader  # noqa: E402
from snake_msgs_py.testing import isolated_env  # noqa: E402
from snake_servo_driver.sim.pty import read_arrivals  # noqa: E402

GOAL_SPREAD_MS = 1.0


def row_times_ns(bag: Path, namespace: str = '/snake') -> list[int]:
    """When each gait row was published (the bag's joint_targets, publish time, ns)."""
    reader = BagReader(bag)
    return [m.publish_time_ns for m in reader.messages([f'{namespace}/joint_targets'])]


def figures(rows: list[dict[str, int | None]], row_ns: list[int]) -> dict[str, object]:
    """Moves reaching their targets, and their spreads (ms), from one run's truth and rows.

    A row's move, per servo, is the last frame commanded before the next row was published
    (the sync plan may send a servo more than one frame in a move: each replaces the one
    before, with the same target). The move reached its target when that frame arrived
    (board_sim: not superseded); its spread is taken over the servos whose target changed.
    """
    by_channel: dict[int, list[dict[str, int | None]]] = {}
    for r in sorted(rows, key=lambda r: int(r['command_time_ns'] or 0)):
        by_channel.setdefault(int(r['channel'] or 0), []).append(r)
    bounds = row_ns + [2**62]
    previous: dict[int, int | None] = {}
    spreads: list[float] = []
    reached_rows: list[int] = []
    superseded_rows: list[int] = []
    for k in range(len(row_ns)):
        lo, hi = bounds[k], bounds[k + 1]
        finals = {}
        for ch, frames in by_channel.items():
            inside = [f for f in frames if lo <= int(f['command_time_ns'] or 0) < hi]
            if inside:
                finals[ch] = inside[-1]
        moved = {ch: f for ch, f in finals.items() if f['position'] != previous.get(ch)}
        previous.update({ch: f['position'] for ch, f in finals.items()})
        if not moved:
            continue
        if any(f['superseded'] for f in moved.values()):
            superseded_rows.append(k)
            continue
        arrivals = [int(f['arrival_time_ns'] or 0) for f in moved.values()]
        spreads.append((max(arrivals) - min(arrivals)) / 1e6)
        reached_rows.append(k)
    worst = max(range(len(spreads)), key=spreads.__getitem__, default=None)
    return {'moves': len(spreads) + len(superseded_rows), 'reached': len(spreads),
            'superseded': len(superseded_rows), 'superseded_rows': superseded_rows,
            'worst_spread_ms': spreads[worst] if worst is not None else float('nan'),
            'worst_row': reached_rows[worst] if worst is not None else None,
            'median_spread_ms': statistics.median(spreads) if spreads else float('nan'),
            'spreads_ms': [round(x, 3) for x in spreads]}


def run_once(baud: int, cycles: int, run: int, workdir: Path, extra: list[str]) -> dict[str, object]:
    """Run ``run`` of run.sh at ``baud``; its figures (its arrivals CSV and bag stay in workdir)."""
    arrivals = workdir / f'arrivals_{baud}_{run}.csv'
    bag = workdir / f'bag_{baud}_{run}'
    if arrivals.exists() or bag.exists():
        raise SystemExit(f'bench_arrivals: {arrivals} or {bag} exists already; expected a new --keep folder')
    done = subprocess.run(['bash', str(REPO / 'scripts' / 'run.sh'), '--cycles', str(cycles),
                           '--baud', str(baud), '--arrivals', str(arrivals), '--bag', str(bag),
                           '--no-report', *extra], env=isolated_env(), capture_output=True,
                          text=True, timeout=600)
    if done.returncode != 0:
        raise SystemExit(f'bench_arrivals: run.sh exited with {done.returncode}:\n'
                         f'{done.stdout[-2000:]}{done.stderr[-2000:]}')
    return figures(read_arrivals(arrivals), row_times_ns(bag))


def main(argv: list[str] | None = None) -> int:
    """Entry point: run, print a line per run and the worst over the runs, optionally write JSON."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--runs', type=int, default=3, help='runs per baud rate (default 3)')
    p.add_argument('--cycles', type=int, default=3, help='gait cycles per run (default 3)')
    p.add_argument('--baud', type=int, action='append', help='baud rates (default 9600 and 115200)')
    p.add_argument('--out', type=Path, help='write the figures as JSON here')
    p.add_argument('--keep', type=Path, help='keep each run\'s arrivals CSV and bag in this (new) folder')
    p.add_argument('run_args', nargs='*', help='extra run.sh options (after --)')
    args = p.parse_args(argv)
    result: dict[str, object] = {'cycles': args.cycles, 'run_args': args.run_args,
                                 'load_average_1min': round(os.getloadavg()[0], 2), 'bauds': {}}
    with tempfile.TemporaryDirectory(prefix='bench_arrivals_') as tmp:
        workdir = args.keep or Path(tmp)
        workdir.mkdir(parents=True, exist_ok=True)
        for baud in args.baud or [9600, 115200]:
            runs = [run_once(baud, args.cycles, n, workdir, args.run_args)
                    for n in range(1, args.runs + 1)]
            result['bauds'][str(baud)] = runs   # type: ignore[index]
            for n, r in enumerate(runs, 1):
                missed = f', superseded: rows {r["superseded_rows"]}' if r['superseded'] else ''
                print(f'{baud} baud, run {n}: {r["reached"]} of {r["moves"]} moves reached their'
                      f' targets; spread worst {r["worst_spread_ms"]:.2f} ms (row {r["worst_row"]}),'
                      f' median {r["median_spread_ms"]:.2f} ms{missed}')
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
