#!/usr/bin/env python3
"""The paper's claim, measured in the world-motion model: Table 1 gait vs the serpenoid gait.

For each gait and friction setting: displacement per cycle (in l and in body lengths), the
net turn per cycle, and the lateral envelope swept across the direction of travel (by the
link centres and by the whole body outline), plus the body speed at the servos' 95 °/s limit.
Writes docs/kinematics_gait_results.md, docs/kinematics_gait_rows.png (like the paper's
Fig. 4: the body at each row of Table 1, gripping tips marked) and
docs/kinematics_envelope.png (the swept area of both gaits).

Run: .venv/bin/python src/snake_kinematics/scripts/gait_claim.py [--cycles 3] [--quick]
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

from snake_kinematics import body, friction, world  # noqa: E402
from snake_gait.tables import KHAN_TABLE_1_DEG  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
DOCS = ROOT / 'docs'

# Table 1 of Khan et al. (section 2.3), degrees, row 7 repeating row 1: snake_gait's own
# table (a script may import several packages; the packages themselves do not).
TABLE1_DEG = np.array(KHAN_TABLE_1_DEG, dtype=float)

L = 1.0                      # results in units of l
GEOM = body.CrossGeometry(L)
BODY_LENGTH = 10.0 * L       # five centre members of 2l: the straight chain's length
MAX_SPEED_DEG_S = 95.0       # the servos' fastest controlled speed (Table 3)
STEP_RAD = math.radians(0.5)

# Serpenoid: θ_i = α·sin(ωt − (i−1)·β) + γ, the wave running from head to tail (the sign
# that drives the body head first with these scales); α at the joint limit of eq. 12.
SERP_ALPHA_DEG = 45.0
SERP_BETA = 2.0 * math.pi / 4.0   # one full wave over the four joints
SERP_GAMMA = 0.0
SERP_SAMPLES = 360


@dataclass
class GaitRun:
    """Samples of one run: link poses (k, 5, 3), body outline points (k, p, 2), grips, row marks."""

    poses: np.ndarray
    outline: np.ndarray
    grips: np.ndarray
    cycle_marks: list[int]
    row_marks: list[int]
    joint_travel_deg: float
    cycle_time_s: float


def outline_points(poses: np.ndarray) -> np.ndarray:
    """Every extremity of every cross (member ends and transverse tips), shape (..., 4·links, 2)."""
    return body.outline_points(poses, GEOM)


def run_table1(fr: friction.Friction, cycles: int) -> GaitRun:
    """Table 1 rows in turn, each move a straight line in joint space (synchronised arrival)."""
    rows = np.radians(TABLE1_DEG)
    model = world.WorldModel(4, GEOM, fr, max_step_rad=STEP_RAD)
    model.reset(rows[0])
    poses, grips, cycle_marks, row_marks = [model.state.poses.copy()], [model.state.gripping.copy()], [0], [0]
    for _ in range(cycles):
        for target in rows[1:]:
            start = model.state.theta.copy()
            n = int(math.ceil(np.max(np.abs(target - start)) / STEP_RAD))
            for k in range(1, n + 1):
                model.update(start + (target - start) * k / n)
                poses.append(model.state.poses.copy())
                grips.append(model.state.gripping.copy())
            row_marks.append(len(poses) - 1)
        cycle_marks.append(len(poses) - 1)
    diffs = np.abs(np.diff(TABLE1_DEG, axis=0))
    travel = float(diffs.sum())
    cycle_time = float(diffs.max(axis=1).sum()) / MAX_SPEED_DEG_S
    arr = np.array(poses)
    return GaitRun(arr, outline_points(arr), np.array(grips), cycle_marks, row_marks, travel, cycle_time)


def serpenoid(phase: np.ndarray, beta: float = SERP_BETA, alpha_deg: float = SERP_ALPHA_DEG) -> np.ndarray:
    """Joint angles (rad) of the serpenoid gait at phases ωt (rad), shape (..., 4)."""
    i = np.arange(4)
    return (math.radians(alpha_deg) * np.sin(phase[..., None] - i * beta)
            + math.radians(SERP_GAMMA))


def run_serpenoid(fr: friction.Friction, cycles: int, beta: float = SERP_BETA,
                  alpha_deg: float = SERP_ALPHA_DEG) -> GaitRun:
    """The serpenoid gait sampled at SERP_SAMPLES phases per cycle."""
    model = world.WorldModel(4, GEOM, fr, max_step_rad=STEP_RAD)
    phases = np.linspace(0.0, 2 * math.pi * cycles, SERP_SAMPLES * cycles + 1)
    thetas = serpenoid(phases, beta, alpha_deg)
    model.reset(thetas[0])
    poses, grips, cycle_marks = [model.state.poses.copy()], [model.state.gripping.copy()], [0]
    for k, theta in enumerate(thetas[1:], start=1):
        model.update(theta)
        poses.append(model.state.poses.copy())
        grips.append(model.state.gripping.copy())
        if k % SERP_SAMPLES == 0:
            cycle_marks.append(k)
    one = serpenoid(np.linspace(0.0, 2 * math.pi, 3601), beta, alpha_deg)
    travel = float(np.degrees(np.abs(np.diff(one, axis=0))).sum())
    # Fastest cycle with no joint above 95 °/s: α·ω ≤ 95 °/s.
    omega = math.radians(MAX_SPEED_DEG_S) / math.radians(alpha_deg)
    arr = np.array(poses)
    return GaitRun(arr, outline_points(arr), np.array(grips), cycle_marks, [], travel, 2 * math.pi / omega)


@dataclass
class Metrics:
    """Per-cycle numbers of one run (units of l unless named)."""

    displacement_l: float
    turn_deg: float
    centre_envelope_l: float
    body_envelope_l: float
    body_width_l: float
    speed_l_s: float
    per_joint_travel_l_per_100deg: float
    direction_deg: float


def measure(run: GaitRun, skip_first: bool = True) -> Metrics:
    """Displacement per cycle and lateral envelopes across the direction of travel."""
    marks = run.cycle_marks
    first = 1 if skip_first and len(marks) > 2 else 0
    a, b = marks[first], marks[-1]
    cycles = len(marks) - 1 - first
    centroid = run.poses[:, :, :2].mean(axis=1)
    shift = centroid[b] - centroid[a]
    disp = float(np.linalg.norm(shift)) / cycles
    turn = math.degrees(float(body.wrap_angle(run.poses[b, 0, 2] - run.poses[a, 0, 2]))) / cycles
    direction = shift / np.linalg.norm(shift) if np.linalg.norm(shift) > 0 else np.array([1.0, 0.0])
    lateral = np.array([-direction[1], direction[0]])
    centres = run.poses[a:b + 1, :, :2] @ lateral
    outline = run.outline[a:b + 1] @ lateral
    width_now = outline.max(axis=1) - outline.min(axis=1)
    return Metrics(
        displacement_l=disp / L, turn_deg=turn,
        centre_envelope_l=float(centres.max() - centres.min()) / L,
        body_envelope_l=float(outline.max() - outline.min()) / L,
        body_width_l=float(width_now.mean()) / L,
        speed_l_s=disp / L / run.cycle_time_s,
        per_joint_travel_l_per_100deg=100.0 * disp / L / run.joint_travel_deg,
        direction_deg=math.degrees(math.atan2(direction[1], direction[0])))


def fig_rows(run: GaitRun, out: Path) -> None:
    """Like the paper's Fig. 4: the body at each row of Table 1, gripping tips marked."""
    marks = run.row_marks[:7]
    fig, axes = plt.subplots(len(marks), 1, figsize=(9, 2.0 * len(marks)), sharex=True)
    lo = run.outline[marks].reshape(-1, 2).min(axis=0) - 0.5
    hi = run.outline[marks].reshape(-1, 2).max(axis=0) + 0.5
    for k, (ax, idx) in enumerate(zip(axes, marks)):
        poses = run.poses[idx]
        ends = body.member_ends(poses, L)
        tips = body.scale_tips(poses, L)
        for i in range(poses.shape[0]):
            colour = 'tab:blue' if i % 2 == 0 else 'tab:grey'
            ax.plot(ends[i, :, 0], ends[i, :, 1], color=colour, lw=2.5)
            ax.plot(tips[i, :, 0], tips[i, :, 1], color=colour, lw=1.5)
        if k > 0:
            # Tips that gripped for most of the move into this row.
            prev = marks[k - 1]
            share = run.grips[prev + 1: idx + 1].mean(axis=0)
            for i, side in zip(*np.nonzero(share > 0.5)):
                ax.plot(*tips[i, side], marker='v', color='tab:red', ms=9)
        start = run.poses[0, :, :2].mean(axis=0)
        ax.axvline(start[0], color='k', lw=0.6, ls=':')
        centroid = poses[:, :2].mean(axis=0)
        ax.plot(*centroid, 'x', color='k')
        theta = np.degrees(np.diff(poses[:, 2]))
        ax.set_title(f'row {k + 1}: θ = ({", ".join(f"{t:.0f}" for t in theta)})°, '
                     f'centroid moved {np.linalg.norm(centroid - start):.2f} l', fontsize=9)
        ax.set_aspect('equal')
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel('x (l)')
    fig.suptitle('Table 1 gait in the friction model (top view; red: tips gripping during the move '
                 'into the row; x: centroid)', fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def fig_envelope(runs: dict[str, GaitRun], out: Path) -> None:
    """Swept area of each gait, drawn in its own travel frame (x along travel, y across)."""
    fig, axes = plt.subplots(len(runs), 1, figsize=(10, 3.2 * len(runs)))
    for ax, (name, run) in zip(np.atleast_1d(axes), runs.items()):
        m = measure(run)
        a = run.cycle_marks[1 if len(run.cycle_marks) > 2 else 0]
        d = math.radians(m.direction_deg)
        rot = np.array([[math.cos(d), math.sin(d)], [-math.sin(d), math.cos(d)]])
        origin = run.poses[a, :, :2].mean(axis=0)
        every = max(1, (len(run.poses) - a) // 60)
        for idx in range(a, len(run.poses), every):
            ends = (body.member_ends(run.poses[idx], L) - origin) @ rot.T
            tips = (body.scale_tips(run.poses[idx], L) - origin) @ rot.T
            for i in range(ends.shape[0]):
                ax.plot(ends[i, :, 0], ends[i, :, 1], color='tab:blue', lw=0.5, alpha=0.15)
                ax.plot(tips[i, :, 0], tips[i, :, 1], color='tab:blue', lw=0.5, alpha=0.15)
        centres = (run.poses[a:, :, :2] - origin) @ rot.T
        for i in range(centres.shape[1]):
            ax.plot(centres[:, i, 0], centres[:, i, 1], lw=1.0)
        outline = (run.outline[a:] - origin) @ rot.T
        for y in (outline[..., 1].min(), outline[..., 1].max()):
            ax.axhline(y, color='tab:red', lw=0.8, ls='--')
        ax.set_title(f'{name}: {m.displacement_l:.2f} l per cycle, envelope across travel '
                     f'{m.body_envelope_l:.2f} l (body), {m.centre_envelope_l:.2f} l (link centres)',
                     fontsize=9)
        ax.set_aspect('equal')
        ax.grid(alpha=0.3)
        ax.set_xlabel('along travel (l)')
        ax.set_ylabel('across (l)')
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--cycles', type=int, default=3)
    parser.add_argument('--quick', action='store_true', help='only the default friction setting')
    args = parser.parse_args()
    settings = [('default: fwd 0.1, back/lat 1.0, links 2/4 0.1', friction.Friction(0.1, 1.0, 1.0, 0.1))]
    if not args.quick:
        settings += [
            ('fwd 0.05, back/lat 1.0, links 2/4 0.05', friction.Friction(0.05, 1.0, 1.0, 0.05)),
            ('fwd 0.2, back/lat 1.0, links 2/4 0.2', friction.Friction(0.2, 1.0, 1.0, 0.2)),
            ('fwd 0.1, back 1.0, lat 0.5, links 2/4 0.1', friction.Friction(0.1, 1.0, 0.5, 0.1)),
            ('fwd 0.1, back/lat 1.0, links 2/4 0.01', friction.Friction(0.1, 1.0, 1.0, 0.01)),
            ('isotropic 1.0 everywhere', friction.Friction(1.0, 1.0, 1.0, 1.0)),
        ]
    lines = [
        '# Table 1 gait vs serpenoid gait in the quasi-static friction model',
        '',
        f'Generated by `src/snake_kinematics/scripts/gait_claim.py --cycles {args.cycles}`. '
        f'Units of l (link half-length); body length = {BODY_LENGTH / L:.0f} l (five centre '
        'members). Per-cycle numbers are averaged over the cycles after the first. '
        'Envelope = extent across the net direction of travel swept during the cycles '
        '(link centres, and the whole outline: member ends and scale tips); '
        '"width" = mean instantaneous extent of the outline across that direction. Speed at '
        'the servos\' 95 °/s limit: Table 1 cycle = Σ max|Δθ| / 95 = 2.81 s; serpenoid '
        f'α = {SERP_ALPHA_DEG:.0f}° unless named, β = 2π/4 (wave head→tail), γ = {SERP_GAMMA:.0f}°, '
        f'period 2π·α/(95 °/s) = {2 * math.pi * SERP_ALPHA_DEG / MAX_SPEED_DEG_S:.2f} s at 45°.',
        '',
        '| friction | gait | disp./cycle (l) | (body lengths) | direction (°) | turn/cycle (°) '
        '| centre envelope (l) | body envelope (l) | body width (l) | speed at 95°/s (l/s) '
        '| l per 100° joint travel |',
        '|---|---|---|---|---|---|---|---|---|---|---|',
    ]
    spec_runs: dict[str, GaitRun] = {}
    gaits = [('Table 1', run_table1), ('serpenoid', run_serpenoid)]
    extra = [] if args.quick else [
        (f'serpenoid α = {a:.0f}°', lambda fr, c, a=a: run_serpenoid(fr, c, alpha_deg=a))
        for a in (15.0, 30.0)]
    for label, fr in settings:
        for gait, runner in gaits + (extra if label.startswith('default') else []):
            started = time.perf_counter()
            run = runner(fr, args.cycles)
            m = measure(run)
            elapsed = time.perf_counter() - started
            if label.startswith('default'):
                spec_runs[gait] = run
            lines.append(
                f'| {label} | {gait} | {m.displacement_l:.3f} | {m.displacement_l * L / BODY_LENGTH:.3f} '
                f'| {m.direction_deg:.1f} | {m.turn_deg:.2f} | {m.centre_envelope_l:.3f} '
                f'| {m.body_envelope_l:.3f} | {m.body_width_l:.3f} | {m.speed_l_s:.3f} '
                f'| {m.per_joint_travel_l_per_100deg:.3f} |')
            print(lines[-1], f'({elapsed:.1f} s)', flush=True)
    DOCS.mkdir(exist_ok=True)
    (DOCS / 'kinematics_gait_results.md').write_text('\n'.join(lines) + '\n')
    fig_rows(spec_runs['Table 1'], DOCS / 'kinematics_gait_rows.png')
    fig_envelope(spec_runs, DOCS / 'kinematics_envelope.png')
    print(DOCS / 'kinematics_gait_results.md')


if __name__ == '__main__':
    main()
