#!/usr/bin/env python3
"""The steering maps of Table 1 and the serpenoid gait, measured in the world model.

For every steering family of snake_gait.steering and a grid of the steering parameter, one
gait cycle is played in snake_kinematics' quasi-static friction model (after a warm-up
cycle) and its turn, advance and curvature measured (snake_kinematics.steering). Writes

- src/snake_gait/config/steering_khan.yaml and steering_serpenoid.yaml: the shipped maps of
  the chosen family (the planner reads these through snake_gait.steering);
- docs/steering_map.png: turn per cycle, advance per cycle and turning radius against the
  steering parameter, every family of Table 1 and the serpenoid's offset;
- docs/steering.md: the tables (the corridor section, written by corridor.py, is kept).

Run: .venv/bin/python src/snake_kinematics/scripts/steering_map.py [--step 2.5] [--quick]
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

from snake_gait.gaits import load_gait  # noqa: E402
from snake_gait.serpenoid import SerpenoidParams  # noqa: E402
from snake_gait.steering import steer_rows  # noqa: E402
from snake_gait.tables import JOINT_LIMIT_DEG, GaitTable  # noqa: E402
from snake_kinematics import body, steering  # noqa: E402
from snake_kinematics.friction import Friction  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
DOCS = ROOT / 'docs'
CONFIG = ROOT / 'src' / 'snake_gait' / 'config'
L = body.DEFAULT_HALF_LENGTH_M     # the model's link half-length (m); results also in l
GEOM = body.CrossGeometry(L)
FRICTION = Friction()
# Table 1's four-bar strokes (rows 2, 3, 5, 6): the third family biases only these.
KHAN_STROKE_ROWS = (2, 3, 5, 6)
# The family shipped for Table 1, and why (docs/steering.md says it at length).
KHAN_FAMILY = 'bias_clipped'
KHAN_LETTER = 'a'
# The corridor width (l) the steering goal names, drawn against the swept width.
CORRIDOR_WIDTH_L = 3.0
# The steering goals, in l and as a fraction.
GOAL_RADIUS_L = 5.0
GOAL_ADVANCE_L = 1.5
GOAL_SYMMETRY = 0.05
CORRIDOR_BEGIN = '<!-- corridor:begin -->'
CORRIDOR_END = '<!-- corridor:end -->'


@dataclass(frozen=True)
class Sample:
    """One measured bias: the parameter (deg) and the cycle's motion."""

    bias_deg: float
    motion: steering.CycleMotion


def measure(gait: GaitTable, family: str, biases: np.ndarray,
            stroke_rows: tuple[int, ...] = ()) -> list[Sample]:
    """One cycle of the gait steered by each bias, in the world model."""
    out = []
    for b in biases:
        rows = steer_rows(gait.poses_deg, family, float(b), JOINT_LIMIT_DEG, stroke_rows)
        out.append(Sample(float(b), steering.evaluate_cycle(rows, GEOM, FRICTION)))
    return out


def usable(samples: list[Sample]) -> list[Sample]:
    """The samples around bias 0 over which curvature rises strictly with bias (the shippable range)."""
    zero = min(range(len(samples)), key=lambda k: abs(samples[k].bias_deg))
    hi = zero
    while hi + 1 < len(samples) and samples[hi + 1].motion.curvature_per_m > samples[hi].motion.curvature_per_m:
        hi += 1
    lo = zero
    while lo > 0 and samples[lo - 1].motion.curvature_per_m < samples[lo].motion.curvature_per_m:
        lo -= 1
    # Keep the range symmetric (a bias shipped on one side is shipped on the other) and
    # stop before the first pair that is not mirror-symmetric within the goal.
    reach = min(samples[hi].bias_deg, -samples[lo].bias_deg)
    by_bias = {round(s.bias_deg, 6): s.motion for s in samples}
    for b in sorted(b for b in by_bias if 0 < b <= reach + 1e-9):
        left, right = by_bias[b], by_bias.get(round(-b, 6))
        if right is None or _asymmetry(left, right) > GOAL_SYMMETRY:
            reach = max((c for c in by_bias if 0 <= c < b), default=0.0)
            break
    return [s for s in samples[lo:hi + 1] if abs(s.bias_deg) <= reach + 1e-9]


def _asymmetry(left: steering.CycleMotion, right: steering.CycleMotion) -> float:
    """Mirror error of a ±bias pair: the larger of the curvature and the advance mismatch (fraction)."""
    k0, k1 = left.curvature_per_m, right.curvature_per_m
    a0, a1 = left.advance_m, right.advance_m
    return max(abs(k0 + k1) / max(abs(k0), abs(k1)), abs(a0 - a1) / max(a0, a1))


def symmetry_error(samples: list[Sample]) -> float:
    """Largest mirror error (curvature or advance, fraction) over the measured ±bias pairs, b ≠ 0."""
    by_bias = {round(s.bias_deg, 6): s.motion for s in samples}
    return max((_asymmetry(m, by_bias[round(-b, 6)]) for b, m in by_bias.items()
                if b > 0 and round(-b, 6) in by_bias), default=0.0)


def best_radius(samples: list[Sample]) -> Sample | None:
    """The sample with the smallest turning radius that still advances ≥ GOAL_ADVANCE_L·l per cycle."""
    ok = [s for s in samples if s.motion.advance_m >= GOAL_ADVANCE_L * L and s.motion.turn_rad != 0.0]
    return min(ok, key=lambda s: s.motion.turning_radius_m, default=None)


def write_map(path: Path, gait: GaitTable, family: str, samples: list[Sample],
              stroke_rows: tuple[int, ...], command: str) -> None:
    """The shipped map file of one gait (see snake_gait.steering.parse_map)."""
    lines = [
        f'# Steering map of the {gait.name} gait, measured in the quasi-static world model of',
        '# snake_kinematics. Generated; do not edit: regenerate with',
        f'#   {command}',
        '# Columns: bias_deg (+ turns left), curvature_per_m (+ = left, CCW), turn_per_cycle_rad,',
        '# advance_per_cycle_m (arc of the cycle-averaged centroid, for link_half_length_m).',
        f'gait: {gait.name}',
        f'family: {family}',
        f'limit_deg: {JOINT_LIMIT_DEG:g}',
        f'link_half_length_m: {L!r}',
        f'friction: {{forward: {FRICTION.forward:g}, backward: {FRICTION.backward:g},'
        f' lateral: {FRICTION.lateral:g}, connector: {FRICTION.connector:g}}}',
    ]
    if stroke_rows:
        lines.append(f'stroke_rows: [{", ".join(str(r) for r in stroke_rows)}]')
    lines.append('rows:')
    lines += ['  - [' + ', '.join(f'{v:.12g}' for v in row) + ']' for row in gait.poses_deg]
    lines.append('columns: [bias_deg, curvature_per_m, turn_per_cycle_rad, advance_per_cycle_m]')
    lines.append('points:')
    for s in samples:
        m = s.motion
        lines.append(f'  - [{s.bias_deg:.6g}, {m.curvature_per_m:.9g}, {m.turn_rad:.9g},'
                     f' {m.advance_m:.9g}]')
    path.write_text('\n'.join(lines) + '\n')


def figure(curves: dict[str, list[Sample]], shipped: dict[str, list[Sample]], out: Path) -> None:
    """Turn, advance and turning radius per cycle against the steering parameter, one line per family."""
    fig, axes = plt.subplots(4, 1, figsize=(8.5, 13.0), sharex=True)
    for label, samples in curves.items():
        b = np.array([s.bias_deg for s in samples])
        turn = np.degrees([s.motion.turn_rad for s in samples])
        adv = np.array([s.motion.advance_m for s in samples]) / L
        radius = np.array([s.motion.turning_radius_m for s in samples]) / L
        radius[np.abs(b) < 1e-9] = np.nan
        style = '--' if label.startswith('serpenoid') else '-'
        axes[0].plot(b, turn, style, marker='.', label=label)
        axes[1].plot(b, adv, style, marker='.', label=label)
        axes[2].plot(b, radius, style, marker='.', label=label)
        axes[3].plot(b, [s.motion.swept_width_m / L for s in samples], style, marker='.', label=label)
        lo, hi = shipped[label][0].bias_deg, shipped[label][-1].bias_deg
        if label.startswith('Table 1') and label.endswith(f'({KHAN_LETTER})'):
            for ax in axes:
                ax.axvspan(lo, hi, color='tab:blue', alpha=0.05, lw=0)
    axes[0].set_ylabel('turn per cycle (°, + = left)')
    axes[1].set_ylabel('advance per cycle (l)')
    axes[1].axhline(GOAL_ADVANCE_L, color='k', lw=0.8, ls=':')
    axes[1].annotate(f'goal ≥ {GOAL_ADVANCE_L:g} l', (0.01, GOAL_ADVANCE_L), xycoords=('axes fraction', 'data'),
                     va='bottom', fontsize=8)
    axes[2].set_ylabel('turning radius (l)')
    axes[2].set_yscale('log')
    axes[2].axhline(GOAL_RADIUS_L, color='k', lw=0.8, ls=':')
    axes[2].annotate(f'goal ≤ {GOAL_RADIUS_L:g} l', (0.01, GOAL_RADIUS_L), xycoords=('axes fraction', 'data'),
                     va='bottom', fontsize=8)
    axes[2].yaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    axes[2].yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    axes[2].set_yticks([1, 2, 3, 5, 10, 20, 50])
    axes[3].set_ylabel('outline sweeps (l)')
    axes[3].axhline(CORRIDOR_WIDTH_L, color='k', lw=0.8, ls=':')
    axes[3].annotate(f'corridor {CORRIDOR_WIDTH_L:g} l', (0.01, CORRIDOR_WIDTH_L),
                     xycoords=('axes fraction', 'data'), va='bottom', fontsize=8)
    axes[3].set_xlabel('steering parameter bias (°): joint offset −bias; serpenoid offset γ = −bias'
                       ' (shaded: shipped range of (a))')
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle('Steering in the quasi-static friction model (fwd 0.1, back/lat 1.0; l = link half-length)',
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def table(samples: list[Sample]) -> list[str]:
    """Markdown rows of one curve."""
    lines = ['| bias (°) | turn per cycle (°) | advance per cycle (l) | turning radius (l) | curvature (1/m) '
             '| outline sweeps (l) |',
             '|---|---|---|---|---|---|']
    for s in samples:
        m = s.motion
        radius = '∞' if abs(s.bias_deg) < 1e-9 else f'{m.turning_radius_m / L:.2f}'
        lines.append(f'| {s.bias_deg:+.1f} | {math.degrees(m.turn_rad):+.2f} | {m.advance_m / L:.2f} '
                     f'| {radius} | {m.curvature_per_m:+.3f} | {m.swept_width_m / L:.2f} |')
    return lines


def summary(name: str, samples: list[Sample], shipped: list[Sample]) -> str:
    """One line: the smallest radius with enough advance, monotone, symmetry."""
    best = best_radius(shipped)
    mono = all(b.motion.curvature_per_m > a.motion.curvature_per_m for a, b in zip(shipped, shipped[1:]))
    sym = symmetry_error(shipped)
    lo, hi = shipped[0].bias_deg, shipped[-1].bias_deg
    tight = min(shipped, key=lambda s: s.motion.turning_radius_m if s.motion.turn_rad else math.inf)
    text = (f'| {name} | {lo:+.1f}..{hi:+.1f} | ')
    if best is None:
        text += '— (no bias advances ≥ 1.5 l) | — '
    else:
        text += (f'{best.motion.turning_radius_m / L:.2f} l at {best.bias_deg:+.1f}° | '
                 f'{best.motion.advance_m / L:.2f} l, sweeps {best.motion.swept_width_m / L:.2f} l ')
    text += (f'| {tight.motion.turning_radius_m / L:.2f} l at {tight.bias_deg:+.1f}° '
             f'({tight.motion.advance_m / L:.2f} l) | {"yes" if mono else "no"} | {100 * sym:.2f} % |')
    return text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--step', type=float, default=2.5, help='grid of the bias (deg)')
    parser.add_argument('--quick', action='store_true', help='only the shipped families')
    args = parser.parse_args()
    command = 'python src/snake_kinematics/scripts/steering_map.py' + (
        f' --step {args.step:g}' if args.step != 2.5 else '')
    khan = load_gait('khan')
    serp = load_gait('serpenoid')
    params = SerpenoidParams()
    serp_reach = JOINT_LIMIT_DEG - params.amplitude_deg
    grid = np.round(np.arange(-JOINT_LIMIT_DEG, JOINT_LIMIT_DEG + 1e-9, args.step), 6)
    families = [('Table 1, bias clipped (a)', 'bias_clipped', grid, ())]
    if not args.quick:
        families += [
            ('Table 1, rows scaled (b)', 'bias_scaled', grid[np.abs(grid) < JOINT_LIMIT_DEG - 1e-9], ()),
            ('Table 1, strokes only (c)', 'bias_stroke_rows', grid, KHAN_STROKE_ROWS),
        ]
    curves: dict[str, list[Sample]] = {}
    started = time.perf_counter()
    for label, family, biases, strokes in families:
        curves[label] = measure(khan, family, biases, strokes)
        print(f'{label}: {len(biases)} points, {time.perf_counter() - started:.0f} s', flush=True)
    serp_grid = np.round(np.arange(-serp_reach, serp_reach + 1e-9, args.step / 2.0), 6)
    serp_label = f'serpenoid α={params.amplitude_deg:g}°, offset'
    curves[serp_label] = measure(serp, 'bias_clipped', serp_grid)
    print(f'{serp_label}: {time.perf_counter() - started:.0f} s', flush=True)

    shipped = {label: usable(samples) for label, samples in curves.items()}
    khan_ship = shipped[next(label for label, family, *_ in families if family == KHAN_FAMILY)]
    serp_ship = shipped[serp_label]
    write_map(CONFIG / 'steering_khan.yaml', khan, KHAN_FAMILY, khan_ship, (), command)
    write_map(CONFIG / 'steering_serpenoid.yaml', serp, 'bias_clipped', serp_ship, (), command)
    DOCS.mkdir(exist_ok=True)
    figure(curves, shipped, DOCS / 'steering_map.png')

    md = DOCS / 'steering.md'
    corridor = f'{CORRIDOR_BEGIN}\n{CORRIDOR_END}'
    if md.is_file():
        old = md.read_text()
        if CORRIDOR_BEGIN in old and CORRIDOR_END in old:
            corridor = old[old.index(CORRIDOR_BEGIN):old.index(CORRIDOR_END) + len(CORRIDOR_END)]
    lines = [
        '# Steering the gaits',
        '',
        f'Generated by `{command}` (the corridor section by `corridor.py`). Quasi-static friction '
        f'model of `snake_kinematics.friction` (forward {FRICTION.forward:g}, backward '
        f'{FRICTION.backward:g}, lateral {FRICTION.lateral:g}, links 2/4 {FRICTION.connector:g}), '
        f'joint steps of {math.degrees(steering.STEP_RAD):g}°, one warm-up cycle, then one cycle '
        f'measured (`snake_kinematics.steering.evaluate_cycle`). Lengths in l, the link '
        f'half-length (the shipped tables hold metres for l = {L:g} m). The steering parameter '
        '`bias` is a joint offset of −bias (positive turns left, counter-clockwise, REP 103). '
        'Advance = arc length per cycle of the cycle-averaged centroid of the link centres; '
        'curvature = turn / advance; turning radius = 1 / |curvature|.',
        '',
        'Families (`snake_gait.steering.steer_rows`):',
        '',
        '- (a) `bias_clipped`: the offset on every joint of every row, clipped to ±45°.',
        '- (b) `bias_scaled`: the offset on every joint, the rows scaled about it to fit ±45°.',
        f'- (c) `bias_stroke_rows`: the offset only on the four-bar strokes (rows '
        f'{", ".join(map(str, KHAN_STROKE_ROWS))}), clipped; rows 1 and 4 stay at ±45°.',
        f'- serpenoid: its own offset γ = −bias (amplitude {params.amplitude_deg:g}°, so '
        f'|γ| ≤ {serp_reach:g}° keeps every joint within ±45° without clipping).',
        '',
        '![steering map](steering_map.png)',
        '',
        '## Summary',
        '',
        f'Goal: smallest turning radius ≤ {GOAL_RADIUS_L:g} l while advancing ≥ {GOAL_ADVANCE_L:g} l '
        f'per cycle; curvature monotone in bias; left/right symmetric within {100 * GOAL_SYMMETRY:g} %. '
        'Range (shipped) = the biases about 0 over which curvature rises strictly and each ±bias pair is '
        'mirror-symmetric within the goal; the tables below list every bias measured.',
        '',
        '| curve | range (°) | smallest radius advancing ≥ 1.5 l | its advance, outline sweep | tightest turn (advance) '
        '| monotone | symmetry error (curvature or advance) |',
        '|---|---|---|---|---|---|---|',
    ]
    for label, samples in curves.items():
        lines.append(summary(label, samples, shipped[label]))
    lines += ['', '## Choice', '', '<!-- choice:begin -->', '<!-- choice:end -->', '']
    for label, samples in curves.items():
        lines += [f'## {label}', ''] + table(samples) + ['']
    lines += [corridor, '']
    text = '\n'.join(lines)
    if md.is_file():
        old = md.read_text()
        b0, b1 = '<!-- choice:begin -->', '<!-- choice:end -->'
        if b0 in old and b1 in old:
            text = text.replace(f'{b0}\n{b1}', old[old.index(b0):old.index(b1) + len(b1)])
    md.write_text(text)
    print(f'{md}, {DOCS / "steering_map.png"}, {CONFIG}/steering_*.yaml '
          f'({time.perf_counter() - started:.0f} s)')


if __name__ == '__main__':
    main()
