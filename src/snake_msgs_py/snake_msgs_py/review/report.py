"""One page (Markdown or HTML) with a run's figures and numbers, plus summary.json beside it."""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any

from snake_msgs_py.review.analysis import ARRIVAL_TOLERANCE_DEG, RunSummary, stats
from snake_msgs_py.review.plots import plot_all


def numbers(summary: RunSummary) -> dict[str, Any]:
    """The run's numbers as plain values (SI units, suffix names the unit)."""
    def triple(values, scale=1.0):
        s = stats(values)
        return None if s is None else {k: v * scale for k, v in zip(('mean', 'min', 'max'), s)}

    return {
        'bag': summary.bag,
        'duration_s': summary.duration_s,
        'topics': summary.topic_counts,
        'joints': summary.joint_names,
        'moves': len(summary.moves),
        'cycles_started': summary.cycles,
        'cycles_complete': summary.complete_cycles,
        'rows_per_cycle': summary.rows_per_cycle,
        'cycle_time_s': triple(summary.cycle_times_s),
        'arrival_spread_ms': triple(summary.spreads_s, 1e3),
        'arrival_tolerance_deg': ARRIVAL_TOLERANCE_DEG,
        'moves_not_arrived': summary.missed_moves,
        'displacement_per_cycle_m': triple(summary.displacement_per_cycle_m),
        'total_displacement_m': summary.total_displacement_m,
        'lateral_envelope_m': summary.envelope.width_m if summary.envelope else None,
    }


def _fmt(value: Any, unit: str = '', digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return 'n/a'
    if isinstance(value, dict):
        return (f'{value["mean"]:.{digits}f} {unit} (min {value["min"]:.{digits}f},'
                f' max {value["max"]:.{digits}f})').strip()
    if isinstance(value, float):
        return f'{value:.{digits}f} {unit}'.strip()
    return f'{value} {unit}'.strip()


def _rows(n: dict[str, Any]) -> list[tuple[str, str]]:
    return [
        ('duration', _fmt(n['duration_s'], 's')),
        ('joints', ', '.join(n['joints']) or 'n/a'),
        ('moves (joint_targets)', _fmt(n['moves'])),
        ('cycles started / complete', f'{n["cycles_started"]} / {n["cycles_complete"]}'),
        ('rows per cycle', _fmt(n['rows_per_cycle'])),
        ('cycle time', _fmt(n['cycle_time_s'], 's')),
        (f'arrival spread (moving joints within {n["arrival_tolerance_deg"]:g}°)',
         _fmt(n['arrival_spread_ms'], 'ms', 1)),
        ('moves where a joint never arrived', _fmt(n['moves_not_arrived'])),
        ('displacement per cycle', _fmt(n['displacement_per_cycle_m'], 'm', 4)),
        ('total displacement', _fmt(n['total_displacement_m'], 'm', 4)),
        ('lateral envelope', _fmt(n['lateral_envelope_m'], 'm', 4)),
    ]


def _markdown(n: dict[str, Any], figures: dict[str, Path], duration: float) -> str:
    lines = [f'# Run report: {n["bag"]}', '', '## Numbers', '', '| quantity | value |',
             '|---|---|']
    lines += [f'| {k} | {v} |' for k, v in _rows(n)]
    lines += ['', '## Topics', '', '| topic | messages | rate (Hz) |', '|---|---:|---:|']
    for topic, count in sorted(n['topics'].items()):
        rate = count / duration if duration > 0 else 0.0
        lines.append(f'| `{topic}` | {count} | {rate:.2f} |')
    titles = {'joints': 'Joint targets against measured angles',
              'arrival_spread': 'Arrival spread per move',
              'body_path': 'Body path from above with the swept envelope'}
    for name, path in figures.items():
        lines += ['', f'## {titles.get(name, name)}', '', f'![{name}]({path.name})']
    return '\n'.join(lines) + '\n'


def _html(n: dict[str, Any], figures: dict[str, Path], duration: float) -> str:
    esc = html.escape
    rows = ''.join(f'<tr><td>{esc(k)}</td><td>{esc(v)}</td></tr>' for k, v in _rows(n))
    topics = ''.join(
        f'<tr><td><code>{esc(t)}</code></td><td>{c}</td>'
        f'<td>{(c / duration if duration > 0 else 0.0):.2f}</td></tr>'
        for t, c in sorted(n['topics'].items()))
    images = ''.join(f'<h2>{esc(name)}</h2><img src="{esc(p.name)}" alt="{esc(name)}">'
                     for name, p in figures.items())
    return ('<!DOCTYPE html><html><head><meta charset="utf-8">'
            f'<title>Run report {esc(n["bag"])}</title><style>body{{font-family:sans-serif;'
            'max-width:1100px;margin:auto}table{border-collapse:collapse}td,th{border:1px solid'
            ' #ccc;padding:3px 8px}img{max-width:100%}</style></head><body>'
            f'<h1>Run report: {esc(n["bag"])}</h1><h2>Numbers</h2><table>{rows}</table>'
            '<h2>Topics</h2><table><tr><th>topic</th><th>messages</th><th>rate (Hz)</th></tr>'
            f'{topics}</table>{images}</body></html>\n')


def write_report(summary: RunSummary, out_dir: Path, fmt: str = 'md') -> Path:
    """Write figures, summary.json and report.md (or report.html) into out_dir; its path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    figures = plot_all(summary, out_dir)
    n = numbers(summary)
    (out_dir / 'summary.json').write_text(json.dumps(n, indent=2) + '\n', encoding='utf-8')
    if fmt == 'html':
        path = out_dir / 'report.html'
        path.write_text(_html(n, figures, summary.duration_s), encoding='utf-8')
    else:
        path = out_dir / 'report.md'
        path.write_text(_markdown(n, figures, summary.duration_s), encoding='utf-8')
    return path
