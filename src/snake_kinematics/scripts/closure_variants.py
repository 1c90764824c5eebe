#!/usr/bin/env python3
"""Table 1 rows 2–3 and 5–6 from θ1 for cross geometries other than the model's (RESULTS.md).

A generic closure independent of fourbar.py: link i has half-length L[i] and transverse
half-width W[i]; links 1, 3, 5 grip with one tip each (offset o along the link axis); given
θ1, Newton on link 1's pose and θ2..θ4 keeps the three grips where row 1 (or row 4) put them.
Prints one markdown row per variant, degrees; lengths in units of l. With --grid, searches
a grid of geometries instead (about 4 min) and prints the ten best.
"""

from __future__ import annotations

import math
import sys

import numpy as np

TABLE1 = np.array([(-45, 45, -45, 45), (-3, 19, -30, 38), (35, -25, 13, 3),
                   (45, -45, 45, -45), (1, -17, 28, -37), (-36, 27, -16, 0)], float)
RIGHT, LEFT = -1.0, 1.0


def poses(x: float, y: float, yaw: float, theta, lengths) -> list[tuple[float, float, float]]:
    """Link centre poses for joint angles θ (rad) with per-link half-lengths."""
    out = [(x, y, yaw)]
    for i, t in enumerate(theta):
        x -= lengths[i] * math.cos(yaw)
        y -= lengths[i] * math.sin(yaw)
        yaw += t
        x -= lengths[i + 1] * math.cos(yaw)
        y -= lengths[i + 1] * math.sin(yaw)
        out.append((x, y, yaw))
    return out


def grips(ps, widths, sides, offset: float) -> np.ndarray:
    """The gripping tips of links 1, 3, 5 (flattened xy)."""
    out = []
    for k, link in enumerate((0, 2, 4)):
        x, y, yaw = ps[link]
        s = sides[k]
        out += [x - s * widths[link] * math.sin(yaw) + offset * math.cos(yaw),
                y + s * widths[link] * math.cos(yaw) + offset * math.sin(yaw)]
    return np.array(out)


def drive(start_deg, targets_deg, lengths, widths, sides, offset=0.0, steps=200) -> np.ndarray:
    """θ (deg) at each target θ1, by continuation from the start row on fixed grips."""
    start = np.radians(start_deg)
    q = np.array([0.0, 0.0, 0.0, *start[1:]])
    ground = grips(poses(0, 0, 0, start, lengths), widths, sides, offset)
    result, t1 = [], start[0]
    for target in np.radians(targets_deg):
        for t in np.linspace(t1, target, steps)[1:]:
            def f(v):
                return grips(poses(v[0], v[1], v[2], [t, *v[3:]], lengths), widths, sides,
                             offset) - ground
            for _ in range(30):
                res = f(q)
                if np.abs(res).max() < 1e-13:
                    break
                jac = np.empty((6, 6))
                for j in range(6):
                    dq = q.copy()
                    dq[j] += 1e-7
                    jac[:, j] = (f(dq) - res) / 1e-7
                q = q - np.linalg.solve(jac, res)
        t1 = target
        result.append(np.degrees([target, *q[3:]]))
    return np.array(result)


def row(name: str, lengths, widths, offset: float = 0.0) -> str:
    """One markdown row: closure of rows 2/3 (right tips) and 5/6 (left tips), max errors."""
    a = drive(TABLE1[0], TABLE1[1:3, 0], lengths, widths, (RIGHT,) * 3, offset)
    b = drive(TABLE1[3], TABLE1[4:6, 0], lengths, widths, (LEFT,) * 3, offset)
    cells = ' / '.join('(' + ', '.join(f'{v:.2f}' for v in r) + ')' for r in np.vstack([a, b])[:, 1:])
    return (f'| {name} | {cells} | {np.abs(a - TABLE1[1:3]).max():.2f} '
            f'| {np.abs(b - TABLE1[4:6]).max():.2f} |')


def grid_search(points: int = 9, offsets: int = 5) -> list[tuple[float, float, float, float, float]]:
    """Worst error over rows 2, 3, 5, 6 (deg) for every geometry of a grid, best first.

    Cross half-width w and half-length a of the scaled links 1, 3, 5, half-length k of the
    connectors 2, 4 (0.85–1.15 l, w 0.9–1.1 l) and the tips' offset along the axis (±0.1 l).
    Rows: (worst error, w, k, a, offset); a chain that does not close scores inf.
    """
    out = []
    for w in np.linspace(0.9, 1.1, points):
        for k in np.linspace(0.85, 1.15, points):
            for a in np.linspace(0.85, 1.15, points):
                for o in np.linspace(-0.1, 0.1, offsets):
                    lengths, widths = [a, k, a, k, a], [w] * 5
                    with np.errstate(all='ignore'):
                        try:
                            first = drive(TABLE1[0], TABLE1[1:3, 0], lengths, widths, (RIGHT,) * 3, o, 40)
                            second = drive(TABLE1[3], TABLE1[4:6, 0], lengths, widths, (LEFT,) * 3, o, 40)
                            err = max(np.abs(first - TABLE1[1:3]).max(), np.abs(second - TABLE1[4:6]).max())
                        except np.linalg.LinAlgError:
                            err = math.inf
                    out.append((float(err) if np.isfinite(err) else math.inf, w, k, a, o))
    return sorted(out)


def main() -> None:
    """Print the variants of RESULTS.md's table (with --grid: the best of the geometry grid)."""
    if '--grid' in sys.argv[1:]:
        for err, w, k, a, o in grid_search()[:10]:
            print(f'worst {err:.3f}°: w = {w:.3f} l, connector {k:.3f} l, scaled links {a:.3f} l, '
                  f'tip offset {o:+.3f} l')
        return
    print(row('model: w = l, connector = l', [1] * 5, [1] * 5))
    for k in (0.95, 1.05, 1.1):
        print(row(f'connector {k} l', [1, k, 1, k, 1], [1] * 5))
    for w in (0.97, 0.98, 1.02):
        print(row(f'w = {w} l', [1] * 5, [w] * 5))
    for o in (-0.1, -0.05, 0.05, 0.1):
        print(row(f'tips offset {o} l along the axis', [1] * 5, [1] * 5, o))


if __name__ == '__main__':
    main()
