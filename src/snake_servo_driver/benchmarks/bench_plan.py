#!/usr/bin/env python3
"""Cost of one arrival plan (sync.plan_synchronised) in this process (a benchmark script).

Cases, each planned ``--repeat`` times in turn (so a plan cache sees each input again):
the six Table 1 moves from rest; the same moves started while every joint is still 1.5°
short of the previous row and moving at its commanded speed (the closed loop at 2°: the
planner plans twice, from where each joint is when its frame lands); 300 random moves from
rest. Prints the median µs per plan with the plan cache off and on, its hit rate, and
whether every cached plan equals the uncached one (burst, follow-ups, frames).

  source scripts/env.sh && python src/snake_servo_driver/benchmarks/bench_plan.py
"""

from __future__ import annotations

import argparse
import itertools
import random
import statistics
import time

from snake_servo_driver.sc16a import arrival as sync
from snake_servo_driver.sc16a import motion
from snake_servo_driver.sc16a.calibration import joint_calibration

from probe import TABLE_1
CAL = joint_calibration('servo')


def goals(start, target, moving_from=None, max_speed=95.0):
    """Table 5 speeds; with ``moving_from`` each joint still runs toward ``start`` from there."""
    d = [abs(b - a) for a, b in zip(start, target)]
    out = []
    for k in range(4):
        at = None
        s = float(start[k])
        if moving_from is not None and moving_from[k] != start[k]:
            s0, v = moving_from[k], max_speed
            s = motion.toward(s0, start[k], 0.0)
            at = (lambda t, s0=s0, e=start[k], v=v: motion.toward(s0, e, v * t))
        out.append(sync.JointGoal(f'joint_{k + 1}', k + 1, CAL, float(target[k]), s,
                                  max_speed * d[k] / max(d) if max(d) else None, at))
    return out


def cases(seed: int = 1) -> dict[str, list[list[sync.JointGoal]]]:
    """The benchmark's moves by case name."""
    rng = random.Random(seed)
    rows = list(zip(TABLE_1, TABLE_1[1:]))
    short = [tuple(e - 1.5 if e > s else e + 1.5 if e < s else e for s, e in zip(prev, a))
             for (prev, a), _ in zip(zip([TABLE_1[-2]] + TABLE_1, TABLE_1), rows)]
    rand = [([rng.uniform(-45, 45) for _ in range(4)], [rng.uniform(-45, 45) for _ in range(4)]) for _ in range(300)]
    return {'Table 1 from rest': [goals(a, b) for a, b in rows],
            'Table 1 while moving (1.5° short)': [goals(a, b, s) for (a, b), s in zip(rows, short)],
            '300 random from rest': [goals(a, b) for a, b in rand]}


def same(p: sync.MovePlan, q: sync.MovePlan) -> bool:
    """Byte-identical output and identical predicted frames."""
    return p.burst == q.burst and p.followups == q.followups and p.frames == q.frames and p == q


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--repeat', type=int, default=20)
    ap.add_argument('--baud', type=int, default=115200)
    opts = ap.parse_args(argv)
    chans = itertools.cycle((1, 2, 3, 4))
    cache = getattr(sync, 'PLAN_CACHE', None)
    for name, moves in cases().items():
        row = [name]
        results = {}
        for use in (False, True):
            if cache is None and use:
                break
            if cache is not None:
                cache.clear()
                cache.enabled = use
            ts, plans = [], []
            for _ in range(opts.repeat):
                for g in moves:
                    t = time.perf_counter()
                    plans.append(sync.plan_synchronised(g, opts.baud, chans))
                    ts.append(time.perf_counter() - t)
            results[use] = plans
            row.append(f'cache {"on" if use else "off"} {statistics.median(ts) * 1e6:.0f} µs')
            if use:
                row.append(f'hits {cache.hits}/{cache.hits + cache.misses}')
        if True in results:
            row.append('identical' if all(same(p, q) for p, q in zip(results[False], results[True]))
                       else 'DIFFERENT')
        print(', '.join(row))
    if cache is not None:
        cache.enabled = True


if __name__ == '__main__':
    main()
