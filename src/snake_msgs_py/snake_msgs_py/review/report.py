"""One page (Markdown or HTML) with a run's figures and numbers, plus summary.json beside it."""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any, Iterable

from snake_msgs_py.review.results import Cycle, RunSummary, stats
from snake_msgs_py.review.plots import plot_all


def _finite(value: float, scale: float = 1.0) -> float | None:
    return value * scale if value is not None and math.isfinite(value) else None


def _cycle(c: Cycle) -> dict[str, Any]:
    return {'index': c.index + 1, 'complete': c.complete, 'rows': c.rows,
            'start_s': c.start_s, 'end_s': c.end_s, 'duration_s': c.duration_s,
            'displacement_m': _finite(c.displacement_m), 'speed_m_s': _finite(c.speed_m_s),
            'turn_deg': _finite(c.turn_rad, 180 / math.pi),
            'heading_deg': _finite(c.heading_rad, 180 / math.pi),
            'body_covered': c.body_covered}


def numbers(summary: RunSummary) -> dict[str, Any]:
    """The run's numbers as plain values (SI units, suffix names the unit)."""
    def triple(values: Iterable[float], scale: float = 1.0) -> dict[str, float] | None:
        s = stats(values)
        return None if s is None else {k: v * scale for k, v in zip(('mean', 'min', 'max'), s)}

    partial = summary.partial_cycle
    spreads = [m for m in summary.moves if m.moving and m.arrived]
    degrees = 180 / math.pi
    return {
        'bag': summary.bag,
        'truncated': summary.truncated,
        'duration_s': summary.duration_s,
        'topics': summary.topic_counts,
        'joints': summary.joint_names,
        'moves': len(summary.moves),
        'cycles_started': summary.cycles,
        'cycles_complete': summary.complete_cycles,
        'rows_per_cycle': summary.rows_per_cycle,
        'cycle_time_s': triple(summary.cycle_times_s),
        'arrival_method': summary.arrival_method,
        'arrival_spread_ms': triple(summary.spreads_s, 1e3),
        'arrival_spread_sigma_ms': triple(summary.spread_sigmas_s, 1e3),
        'arrival_spread_per_move': [
            {'move': m.index, 't_s': m.t, 'spread_ms': m.spread_s * 1e3,
             'sigma_ms': _finite(m.spread_sigma_s, 1e3),
             'method': m.method, 'flagged': list(m.flagged),
             'methods': sorted({a.method for a in m.arrivals})} for m in spreads],
        'board': summary.board or None,
        'arrival_moves_per_method': summary.method_counts,
        'target_to_board_ms': triple(summary.board_latencies_s, 1e3),
        'arrival_sample_times_from': summary.sample_times_from,
        'driver_late_max_ms': _finite(summary.driver_late_max_s, 1e3),
        'moves_not_arrived': summary.missed_moves,
        'tracking_error_deg': triple(summary.tracking_errors_rad, degrees),
        'displacement_per_cycle_m': triple(summary.displacement_per_cycle_m),
        'speed_per_cycle_m_s': triple(summary.speed_per_cycle_m_s),
        'turn_per_cycle_deg': triple(summary.turn_per_cycle_rad, degrees),
        'cycles': [_cycle(c) for c in summary.cycle_list],
        'partial_cycle': _cycle(partial) if partial is not None else None,
        'total_displacement_m': summary.total_displacement_m,
        'total_turn_deg': _finite(summary.total_turn_rad, degrees),
        'path_heading_deg': _finite(summary.heading_rad, degrees),
        'lateral_envelope_m': summary.envelope.width_m if summary.envelope else None,
        'joint_states_lost': summary.state_stats.lost,
        'joint_states_late': summary.state_stats.late,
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


def _partial(n: dict[str, Any]) -> str:
    c = n['partial_cycle']
    if c is None:
        return 'none'
    return (f'cycle {c["index"]}: {c["rows"]} rows in {c["duration_s"]:.2f} s, '
            f'{_fmt(c["displacement_m"], "m", 4)}, turn {_fmt(c["turn_deg"], "°", 1)}'
            ' (not in the per-cycle figures)')


def _rows(n: dict[str, Any]) -> list[tuple[str, str]]:
    sigma = n['arrival_spread_sigma_ms']
    return [
        ('duration', _fmt(n['duration_s'], 's') + (' (TRUNCATED bag)' if n['truncated'] else '')),
        ('joints', ', '.join(n['joints']) or 'n/a'),
        ('moves (joint_targets)', _fmt(n['moves'])),
        ('cycles complete', _fmt(n['cycles_complete'])),
        ('partial cycle', _partial(n)),
        ('rows per cycle', _fmt(n['rows_per_cycle'])),
        ('cycle time', _fmt(n['cycle_time_s'], 's')),
        ('arrival spread (estimated arrivals)', _fmt(n['arrival_spread_ms'], 'ms', 1)),
        ('arrival spread uncertainty (1σ per move)', _fmt(sigma, 'ms', 1)),
        ('arrival method', n['arrival_method']),
        ('moves timed per method', ', '.join(f'{k}: {v}' for k, v in
                                             sorted(n['arrival_moves_per_method'].items()))
         or 'n/a'),
        ('board (servo_config)', n['board'] or 'n/a'),
        ('target to board (first frame acting)', _fmt(n['target_to_board_ms'], 'ms', 1)),
        ('sample times from', n['arrival_sample_times_from']),
        ('servo driver: latest timed frame', _fmt(n['driver_late_max_ms'], 'ms late', 1)),
        ('moves where a joint never arrived', _fmt(n['moves_not_arrived'])),
        ('tracking error after arrival', _fmt(n['tracking_error_deg'], '°', 2)),
        ('displacement per cycle', _fmt(n['displacement_per_cycle_m'], 'm', 4)),
        ('body speed per cycle', _fmt(n['speed_per_cycle_m_s'], 'm/s', 4)),
        ('turn per cycle', _fmt(n['turn_per_cycle_deg'], '°', 1)),
        ('path heading', _fmt(n['path_heading_deg'], '°', 1)),
        ('total displacement', _fmt(n['total_displacement_m'], 'm', 4)),
        ('total turn (over the complete cycles)', _fmt(n['total_turn_deg'], '°', 1)),
        ('lateral envelope', _fmt(n['lateral_envelope_m'], 'm', 4)),
        ('joint_states lost / late', f'{n["joint_states_lost"]} / {n["joint_states_late"]}'),
    ]


def _cycle_table(n: dict[str, Any]) -> list[tuple[str, ...]]:
    rows: list[tuple[str, ...]] = []
    for c in n['cycles']:
        complete = 'yes' if c['complete'] else 'PARTIAL'
        if not c.get('body_covered', True):
            complete += ' (no body poses over all of it)'
        rows.append((str(c['index']), complete, str(c['rows']),
                     f'{c["duration_s"]:.3f}', _fmt(c['displacement_m'], '', 4),
                     _fmt(c['speed_m_s'], '', 4), _fmt(c['turn_deg'], '', 1),
                     _fmt(c['heading_deg'], '', 1)))
    return rows


CYCLE_COLUMNS = ('cycle', 'complete', 'rows', 'time (s)', 'displacement (m)', 'speed (m/s)',
                 'turn (°)', 'heading (°)')


def _markdown(n: dict[str, Any], figures: dict[str, Path], duration: float) -> str:
    lines = [f'# Run report: {n["bag"]}', '', '## Numbers', '', '| quantity | value |',
             '|---|---|']
    lines += [f'| {k} | {v} |' for k, v in _rows(n)]
    if n['cycles']:
        lines += ['', '## Cycles', '', '| ' + ' | '.join(CYCLE_COLUMNS) + ' |',
                  '|' + '---|' * len(CYCLE_COLUMNS)]
        lines += ['| ' + ' | '.join(r) + ' |' for r in _cycle_table(n)]
    lines += ['', '## Topics', '', '| topic | messages | rate (Hz) |', '|---|---:|---:|']
    for topic, count in sorted(n['topics'].items()):
        rate = count / duration if duration > 0 else 0.0
        lines.append(f'| `{topic}` | {count} | {rate:.2f} |')
    titles = {'joints': 'Joint targets against measured angles',
              'arrival_spread': 'Arrival spread per move (estimated arrivals, 1σ bars)',
              'cycles': 'Displacement, speed and turn per cycle',
              'body_path': 'Body path from above with the swept envelope'}
    for name, path in figures.items():
        lines += ['', f'## {titles.get(name, name)}', '', f'![{name}]({path.name})']
    return '\n'.join(lines) + '\n'


def _html(n: dict[str, Any], figures: dict[str, Path], duration: float) -> str:
    esc = html.escape
    rows = ''.join(f'<tr><td>{esc(k)}</td><td>{esc(v)}</td></tr>' for k, v in _rows(n))
    cycles = ''
    if n['cycles']:
        cycles = ('<h2>Cycles</h2><table><tr>' + ''.join(f'<th>{esc(c)}</th>'
                                                        for c in CYCLE_COLUMNS) + '</tr>'
                  + ''.join('<tr>' + ''.join(f'<td>{esc(v)}</td>' for v in r) + '</tr>'
                            for r in _cycle_table(n)) + '</table>')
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
            f'<h1>Run report: {esc(n["bag"])}</h1><h2>Numbers</h2><table>{rows}</table>{cycles}'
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
