#!/usr/bin/env python3
"""Through a bending gap, in the world model: Table 1 and the serpenoid gait steered by their maps.

A corridor 3·l wide (the body is 2.06·l wide) with a straight entry, an arc bending by 45°
(and 90°, the stretch goal) and a straight exit (snake_kinematics.course). A pure-pursuit
follower on the modelled pose picks a curvature at every row boundary; the gait's shipped
steering map (snake_gait.steering) turns it into the rows to play. Every solve step, every
extremity of the body outline is checked against the walls. Writes docs/corridor.png and
the corridor section of docs/steering.md.

Run: .venv/bin/python src/snake_kinematics/scripts/corridor.py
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
import numpy as np  # noqa: E402

from snake_gait.gaits import load_gait  # noqa: E402
from snake_gait.steering import SteeringMap, steering_map_for  # noqa: E402
from snake_kinematics import body, course  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
DOCS = ROOT / 'docs'
L = body.DEFAULT_HALF_LENGTH_M
GEOM = body.CrossGeometry(L)
WIDTH_L = 3.0
ENTRY_L = 8.0
EXIT_L = 10.0
CORRIDOR_BEGIN = '<!-- corridor:begin -->'
CORRIDOR_END = '<!-- corridor:end -->'


@dataclass(frozen=True)
class Case:
    """One run: gait, bend (deg, 0 = straight), bend radius and lookahead (l)."""

    gait: str
    bend_deg: float
    radius_l: float
    lookahead_l: float


def estimator_for(smap: SteeringMap) -> course.PoseEstimator:
    """Row calibrations at every point of the map (one steady cycle each)."""
    return course.PoseEstimator([course.calibrate(smap.steered_rows(p.bias_deg), GEOM)
                                 for p in smap.points])


def run_case(case: Case, smap: SteeringMap, estimator: course.PoseEstimator) -> tuple[course.Corridor, course.CourseRun]:
    """Drive one case through its corridor."""
    corridor = course.Corridor(WIDTH_L * L, ENTRY_L * L, math.radians(case.bend_deg),
                               case.radius_l * L, EXIT_L * L)

    def rows(kappa: float):
        return smap.steered_rows(smap.for_curvature(kappa)[0].bias_deg)

    run = course.run_course(corridor, smap.base.poses_deg, rows, case.lookahead_l * L, estimator,
                            smap.curvature_range_per_m(), GEOM)
    return corridor, run


def draw(ax, corridor: course.Corridor, run: course.CourseRun, title: str) -> None:
    """Walls, the body at every row boundary, the estimated path, and where the clearance was smallest."""
    for wall in corridor.walls(0.05 * L, 6.0 * L, 2.0 * L):
        ax.plot(wall[:, 0] / L, wall[:, 1] / L, color='k', lw=1.5)
    count = len(run.snapshots)
    for k, poses in enumerate(run.snapshots):
        colour = plt.cm.viridis(k / max(1, count - 1))
        ends = body.member_ends(poses, L) / L
        tips = body.scale_tips(poses, L) / L
        for i in range(poses.shape[0]):
            ax.plot(ends[i, :, 0], ends[i, :, 1], color=colour, lw=0.9, alpha=0.7)
            ax.plot(tips[i, :, 0], tips[i, :, 1], color=colour, lw=0.6, alpha=0.7)
        outline = body.outline_points(poses, GEOM)
        bad = outline[corridor.clearance(outline) < 0.0]
        if len(bad):
            ax.plot(bad[:, 0] / L, bad[:, 1] / L, 'x', color='tab:red', ms=6)
    est = np.array(run.estimates)
    ax.plot(est[:, 0] / L, est[:, 1] / L, '.-', color='tab:orange', lw=0.8, ms=3, label='pose estimate')
    x, y = run.min_clearance_xy_m
    ax.plot(x / L, y / L, 'o', mfc='none', mec='tab:red', ms=14, label='smallest clearance (outline point)')
    ax.set_title(title, fontsize=9)
    ax.set_aspect('equal')
    ax.grid(alpha=0.3)
    ax.set_xlabel('x (l)')
    ax.set_ylabel('y (l)')


NAMES = {'khan': 'Table 1', 'serpenoid': 'serpenoid α = 30°'}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--radii', type=float, nargs='+', default=[8.0, 10.0, 12.0, 16.0],
                        help='bend radii of the 45° centreline to try for Table 1 (l)')
    parser.add_argument('--lookahead', type=float, nargs='+', default=[4.0, 6.0, 8.0],
                        help='pure-pursuit lookaheads to try (l)')
    parser.add_argument('--radius-90', type=float, default=16.0, help='bend radius of the 90° course (l)')
    args = parser.parse_args()
    started = time.perf_counter()
    maps = {g: steering_map_for(load_gait(g)) for g in ('khan', 'serpenoid')}
    estimators = {g: estimator_for(m) for g, m in maps.items()}
    print(f'calibrated ({time.perf_counter() - started:.0f} s)', flush=True)
    cases = [Case('khan', 0.0, max(args.radii), 6.0)]
    cases += [Case('khan', 45.0, r, la) for r in args.radii for la in args.lookahead]
    cases += [Case('khan', 90.0, args.radius_90, la) for la in args.lookahead]
    widest = max(args.radii)
    cases += [Case('serpenoid', 0.0, widest, la) for la in args.lookahead]
    cases += [Case('serpenoid', 45.0, widest, la) for la in args.lookahead]
    results: list[tuple[Case, course.Corridor, course.CourseRun]] = []
    for case in cases:
        corridor, run = run_case(case, maps[case.gait], estimators[case.gait])
        results.append((case, corridor, run))
        print(f'{case}: clearance {run.min_clearance_m / L:+.3f} l, reached {run.reached_end}, '
              f'{run.cycles:.1f} cycles ({time.perf_counter() - started:.0f} s)', flush=True)

    def best(gait: str, bend: float, radius: float):
        """The lookahead with the largest clearance for one course."""
        found = [r for r in results if (r[0].gait, r[0].bend_deg, r[0].radius_l) == (gait, bend, radius)]
        return max(found, key=lambda r: r[2].min_clearance_m)

    passing = [r for r in args.radii if best('khan', 45.0, r)[2].passed]
    tight = min(passing) if passing else max(args.radii)
    failing = [r for r in args.radii if r < tight]
    panels = [best('khan', 45.0, tight), best('khan', 90.0, args.radius_90),
              best('serpenoid', 45.0, widest),
              best('khan', 45.0, max(failing)) if failing else best('serpenoid', 0.0, widest)]
    fig, axes = plt.subplots(2, 2, figsize=(13, 11))
    for ax, (case, corridor, run) in zip(axes.flat, panels):
        verdict = 'passes' if run.passed else 'touches'
        draw(ax, corridor, run, f'{NAMES[case.gait]}, {case.bend_deg:g}° bend, radius {case.radius_l:g} l, '
                                f'lookahead {case.lookahead_l:g} l: {verdict}\nsmallest clearance '
                                f'{run.min_clearance_m / L:+.2f} l (red x: outline beyond a wall at a row boundary)')
    axes.flat[0].legend(fontsize=8, loc='upper left')
    fig.suptitle(f'Corridor {WIDTH_L:g} l wide in the friction model; body at every row boundary '
                 '(dark → light); pure pursuit on the modelled pose through the steering map', fontsize=10)
    fig.tight_layout()
    DOCS.mkdir(exist_ok=True)
    fig.savefig(DOCS / 'corridor.png', dpi=72)
    plt.close(fig)

    command = 'python src/snake_kinematics/scripts/corridor.py'
    lines = [
        CORRIDOR_BEGIN,
        '## Through a bending gap (corridor)',
        '',
        f'Generated by `{command}`. Corridor {WIDTH_L:g} l wide (the body is 2.06 l wide); '
        f'centreline: {ENTRY_L:g} l straight, an arc of the radius given bending left, {EXIT_L:g} l '
        'straight (`snake_kinematics.course`). The follower is pure pursuit at every row '
        'boundary on the modelled pose: the centroid and principal axis of the link centres, '
        'corrected per row and steering point by where the middle of the band the outline '
        'sweeps lies (`course.calibrate`); the gait\'s shipped steering map turns its curvature '
        'into the rows. Clearance = the smallest distance between any extremity of the body '
        'outline (member ends, scale tips) and a wall, over every solve step; negative = '
        'through the wall. The body starts centred in the entry with nothing gripping.',
        '',
        '![corridor](corridor.png)',
        '',
        '| gait | bend | bend radius (l) | lookahead (l) | smallest clearance (l) | where (centreline s, l) '
        '| passes | cycles | clamped rows |',
        '|---|---|---|---|---|---|---|---|---|',
    ]
    for case, _, run in results:
        radius = f'{case.radius_l:g}' if case.bend_deg else '— (straight)'
        lines.append(f'| {NAMES[case.gait]} | {case.bend_deg:g}° | {radius} | {case.lookahead_l:g} '
                     f'| {run.min_clearance_m / L:+.3f} | {run.min_clearance_s_m / L:.1f} '
                     f'| {"yes" if run.passed else "no"} | {run.cycles:.1f} | {run.clamped_rows} |')
    straight = best('serpenoid', 0.0, widest)[2]
    lines += [
        '',
        (f'Table 1 passes the 45° bend without touching from a bend radius of {tight:g} l on '
         f'(best lookahead: smallest clearance {best("khan", 45.0, tight)[2].min_clearance_m / L:+.3f} l)'
         if passing else 'Table 1 touches at every 45° bend radius tried')
        + (f'; at {max(failing):g} l it touches ({best("khan", 45.0, max(failing))[2].min_clearance_m / L:+.3f} l): '
           'the body turns about a centre beside it, so its rear swings outwards while it is still '
           'in the entry straight, and pure pursuit begins the turn a lookahead before the bend.'
           if failing else '.')
        + f' The 90° bend of radius {args.radius_90:g} l: '
        f'{best("khan", 90.0, args.radius_90)[2].min_clearance_m / L:+.3f} l. '
        f'The serpenoid gait cannot pass: its outline is wider than the corridor even straight '
        f'({straight.min_clearance_m / L:+.3f} l).',
    ]
    lines.append(CORRIDOR_END)
    md = DOCS / 'steering.md'
    text = md.read_text() if md.is_file() else f'{CORRIDOR_BEGIN}\n{CORRIDOR_END}\n'
    if CORRIDOR_BEGIN in text and CORRIDOR_END in text:
        text = (text[:text.index(CORRIDOR_BEGIN)] + '\n'.join(lines)
                + text[text.index(CORRIDOR_END) + len(CORRIDOR_END):])
    else:
        text += '\n' + '\n'.join(lines) + '\n'
    md.write_text(text)
    print(f'{DOCS / "corridor.png"}, {md} ({time.perf_counter() - started:.0f} s)')


if __name__ == '__main__':
    main()
