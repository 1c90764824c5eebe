"""Two runs side by side: their numbers in one table and one figure (paths and joint traces)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from snake_msgs_py.review.plots import save_figure
from snake_msgs_py.review.report import numbers
from snake_msgs_py.review.results import RunSummary

# (label, key in report.numbers, unit, scale, digits)
ROWS: list[tuple[str, str, str, float, int]] = [
    ('duration', 'duration_s', 's', 1.0, 2),
    ('cycles complete', 'cycles_complete', '', 1.0, 0),
    ('cycle time', 'cycle_time_s', 's', 1.0, 3),
    ('displacement per cycle', 'displacement_per_cycle_m', 'm', 1.0, 4),
    ('body speed per cycle', 'speed_per_cycle_m_s', 'm/s', 1.0, 4),
    ('turn per cycle', 'turn_per_cycle_deg', '°', 1.0, 1),
    ('path heading', 'path_heading_deg', '°', 1.0, 1),
    ('arrival spread', 'arrival_spread_ms', 'ms', 1.0, 1),
    ('arrival spread 1σ', 'arrival_spread_sigma_ms', 'ms', 1.0, 1),
    ('target to board', 'target_to_board_ms', 'ms', 1.0, 1),
    ('moves where a joint never arrived', 'moves_not_arrived', '', 1.0, 0),
    ('tracking error after arrival', 'tracking_error_deg', '°', 1.0, 2),
    ('joint_states lost', 'joint_states_lost', '', 1.0, 0),
    ('joint_states late', 'joint_states_late', '', 1.0, 0),
    ('servo driver: latest timed frame', 'driver_late_max_ms', 'ms', 1.0, 1),
    ('total displacement', 'total_displacement_m', 'm', 1.0, 4),
    ('lateral envelope', 'lateral_envelope_m', 'm', 1.0, 4),
]


def _value(n: dict[str, Any], key: str) -> float | None:
    """The number to compare: the mean of a (mean, min, max) entry, else the value."""
    value = n.get(key)
    if isinstance(value, dict):
        value = value.get('mean')
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return None
    return float(value)


def _cell(value: float | None, digits: int) -> str:
    return 'n/a' if value is None else f'{value:.{digits}f}'


def table(a: RunSummary, b: RunSummary) -> list[tuple[str, str, str, str]]:
    """(quantity, A, B, B - A) rows, units in the quantity."""
    na, nb = numbers(a), numbers(b)
    rows = []
    for label, key, unit, scale, digits in ROWS:
        va, vb = _value(na, key), _value(nb, key)
        va = None if va is None else va * scale
        vb = None if vb is None else vb * scale
        diff = None if va is None or vb is None else vb - va
        rows.append((f'{label}{f" ({unit})" if unit else ""}', _cell(va, digits),
                     _cell(vb, digits), 'n/a' if diff is None else f'{diff:+.{digits}f}'))
    return rows


def format_table(a: RunSummary, b: RunSummary) -> str:
    """The table as aligned text, the bags named above it."""
    rows = [('quantity', 'A', 'B', 'B - A')] + table(a, b)
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = [f'A: {a.bag}', f'B: {b.bag}']
    for k, row in enumerate(rows):
        lines.append('  '.join(cell.ljust(widths[0]) if i == 0 else cell.rjust(widths[i])
                               for i, cell in enumerate(row)))
        if k == 0:
            lines.append('  '.join('-' * w for w in widths))
    return '\n'.join(lines)


def plot_compare(a: RunSummary, b: RunSummary, path: Path) -> Path:
    """One figure: both centroid paths (from their starts) and both runs' joint traces."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    names = list(dict.fromkeys(a.joint_names + b.joint_names))
    fig = plt.figure(figsize=(12, max(5.0, 1.6 * len(names) + 1.0)))
    grid = fig.add_gridspec(max(1, len(names)), 2, width_ratios=[1.0, 1.4])
    ax = fig.add_subplot(grid[:, 0])
    same = Path(a.bag).name == Path(b.bag).name

    def short(bag: str) -> str:
        p = Path(bag)
        return f'{p.parent.name}/{p.name}' if same else p.name

    for summary, label, color in ((a, 'A', 'tab:blue'), (b, 'B', 'tab:orange')):
        if summary.path is not None and len(summary.path.t):
            c = summary.path.centroid
            c = c[~np.isnan(c).any(axis=1)]
            if len(c):
                ax.plot(c[:, 0] - c[0, 0], c[:, 1] - c[0, 1], color=color, lw=1.5,
                        label=f'{label}: {short(summary.bag)}')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('x from start (m)')
    ax.set_ylabel('y from start (m)')
    ax.set_title('Body centroid paths', fontsize='medium')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize='small')
    for j, name in enumerate(names):
        jx = fig.add_subplot(grid[j, 1])
        for summary, label, color in ((a, 'A', 'tab:blue'), (b, 'B', 'tab:orange')):
            # Time from each run's first target, so the gaits line up.
            start = float(summary.targets.t[0]) if summary.targets is not None and \
                summary.targets.count else 0.0
            if summary.states is not None and name in summary.states.names:
                column = summary.states.names.index(name)
                jx.plot(summary.states.t - start, np.degrees(summary.states.position[:, column]),
                        color=color, lw=1.0, label=label)
        jx.set_ylabel(f'{name} (°)')
        jx.grid(True, alpha=0.3)
        if j == 0:
            jx.set_title('Measured joint angles (time from the first target)',
                         fontsize='medium')
            jx.legend(loc='upper right', fontsize='small')
        if j == len(names) - 1:
            jx.set_xlabel('time (s)')
    return save_figure(fig, path)


def write_compare(a: RunSummary, b: RunSummary, out_dir: Path) -> dict[str, Path]:
    """compare.md (table), compare.json (both runs' numbers) and compare.png into out_dir."""
    out_dir.mkdir(parents=True, exist_ok=True)
    figure = plot_compare(a, b, out_dir / 'compare.png')
    rows = table(a, b)
    lines = [f'# Compare: A = {a.bag}, B = {b.bag}', '', '| quantity | A | B | B - A |',
             '|---|---:|---:|---:|'] + [f'| {q} | {x} | {y} | {d} |' for q, x, y, d in rows]
    lines += ['', f'![paths and joints]({figure.name})', '']
    page = out_dir / 'compare.md'
    page.write_text('\n'.join(lines), encoding='utf-8')
    data = out_dir / 'compare.json'
    data.write_text(json.dumps({'A': numbers(a), 'B': numbers(b)}, indent=2) + '\n',
                    encoding='utf-8')
    return {'page': page, 'figure': figure, 'numbers': data}
