#!/usr/bin/env python3
"""Top view of the four-bar of links 1–2–3 with the paper's symbols: docs/kinematics_fourbar.png.

Drawn in the paper frame (the body frame turned by π, right-side tips gripping), at Table 1
row 2 (θ1 = −3°, the paper's θ = +3°) over the start configuration (row 1, grey).
Run: .venv/bin/python src/snake_kinematics/scripts/fourbar_figure.py [output.png]
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Arc  # noqa: E402

from snake_kinematics import body, fourbar  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
L = 1.0
GEOM = body.CrossGeometry(L)
TO_PAPER = -np.eye(2)  # right grips: the paper frame is the body frame turned by π


def draw_crosses(ax, shape: body.BodyShape, color: str, alpha: float, lw: float, links=range(5)) -> None:
    ends = body.member_ends(shape.poses, L) @ TO_PAPER.T
    tips = shape.tips @ TO_PAPER.T
    for i in links:
        ax.plot(ends[i, :, 0], ends[i, :, 1], color=color, alpha=alpha, lw=lw, solid_capstyle='round')
        ax.plot(tips[i, :, 0], tips[i, :, 1], color=color, alpha=alpha, lw=lw * 0.6)
        c = shape.poses[i, :2] @ TO_PAPER.T
        if alpha > 0.5:
            ax.text(c[0] - 0.35, c[1] - 0.45, f'link {i + 1}', fontsize=8, color=color)


def angle_arc(ax, centre, start_deg, end_deg, radius, label, color='tab:red', offset=1.25) -> None:
    """Arc the short way from start to end (degrees, counter-clockwise positive), labelled."""
    delta = (end_deg - start_deg + 180.0) % 360.0 - 180.0
    lo = start_deg if delta >= 0 else start_deg + delta
    ax.add_patch(Arc(centre, 2 * radius, 2 * radius, theta1=lo, theta2=lo + abs(delta),
                     color=color, lw=1.2))
    mid = math.radians(lo + 0.5 * abs(delta))
    if label:
        ax.text(centre[0] + offset * radius * math.cos(mid),
                centre[1] + offset * radius * math.sin(mid),
                label, color=color, fontsize=11, ha='center', va='center')


def main(out: Path) -> None:
    theta_row1 = np.radians([-45, 45, -45, 45])
    chain = fourbar.ChainedFourBar(theta_row1, fourbar.RIGHT, GEOM)
    sol = chain.solve(math.radians(-3.0))
    st = sol.states[0]
    ground = chain.grounds[0]
    start = body.body_shape(theta_row1, GEOM)
    now = body.body_shape(sol.theta, GEOM, sol.poses[0])

    fig, ax = plt.subplots(figsize=(9, 6.5))
    draw_crosses(ax, start, 'grey', 0.35, 2.0)
    draw_crosses(ax, now, 'tab:blue', 0.9, 2.5)
    ab = np.array([ground.a, ground.b])
    de = np.array([ground.d, ground.e])
    hk = np.array([st.h, st.k])
    j23 = now.joints[1] @ TO_PAPER.T
    j34 = now.joints[2] @ TO_PAPER.T
    # The four-bar: crank r, coupler 2l, rocker r, diagonal c; ground between the grips.
    ax.plot(*zip(ab, hk), color='tab:orange', lw=2)
    ax.plot(*zip(hk, j23), color='tab:green', lw=3)
    ax.plot(*zip(de, j23), color='tab:orange', lw=2)
    ax.plot(*zip(de, j34), color='tab:orange', lw=1.2, ls='--')
    ax.plot(*zip(de, hk), color='k', lw=1, ls='--')
    ax.plot(*zip(ab, de), color='saddlebrown', lw=1, ls=':')
    for p, name, dx, dy in ((ab, '(a, b)', -0.55, -0.3), (de, '(d, e)', 0.1, -0.3),
                            (hk, '(h, k)', -0.2, 0.25), (j23, 'joint 2–3', 0.1, 0.15)):
        ax.plot(*p, 'o', color='k', ms=5)
        ax.text(p[0] + dx, p[1] + dy, name, fontsize=10)
    for p in (ab, de):
        ax.plot(*p, marker=(3, 0, 0), color='tab:red', ms=14, alpha=0.7)
    mid = lambda p, q: 0.5 * (p + q)  # noqa: E731
    ax.text(*(mid(ab, hk) + [-0.3, -0.05]), 'r', color='tab:orange', fontsize=12)
    ax.text(*(mid(hk, j23) + [-0.1, -0.35]), '2l', color='tab:green', fontsize=12)
    ax.text(*(mid(de, j23) + [0.1, 0.0]), 'r', color='tab:orange', fontsize=12)
    ax.text(*(mid(de, hk) + [0.0, -0.22]), 'c', fontsize=12)

    deg = math.degrees
    angle_arc(ax, ab, 0.0, deg(st.phi), 0.55, 'φ')
    ax.plot([ab[0], ab[0] + 0.8], [ab[1], ab[1]], color='tab:red', lw=0.8)
    dir_hd = deg(math.atan2(de[1] - hk[1], de[0] - hk[0]))
    dir_hj = deg(math.atan2(j23[1] - hk[1], j23[0] - hk[0]))
    angle_arc(ax, hk, dir_hj, dir_hd, 0.5, 'ρ')
    dir_jh = deg(math.atan2(hk[1] - j23[1], hk[0] - j23[0]))
    dir_jd = deg(math.atan2(de[1] - j23[1], de[0] - j23[0]))
    angle_arc(ax, j23, dir_jd, dir_jh + (360 if dir_jh < dir_jd - 180 else 0), 0.35, 'γ')
    dir_dj = deg(math.atan2(j23[1] - de[1], j23[0] - de[0]))
    angle_arc(ax, de, deg(st.psi), dir_dj, 0.7, 'λ')
    # ψ from the x axis, ξ from the y axis, both of c at (d, e).
    ax.plot([de[0], de[0]], [de[1], de[1] + 1.0], color='tab:purple', lw=0.8)
    angle_arc(ax, de, 0.0, deg(st.psi), 0.2, 'ψ', color='tab:purple', offset=1.9)
    angle_arc(ax, de, 90.0, deg(st.psi), 0.45, 'ξ', color='tab:purple', offset=1.4)
    ax.plot([de[0], de[0] + 1.0], [de[1], de[1]], color='tab:purple', lw=0.8)
    angle_arc(ax, de, 0.0, deg(st.phi2), 0.85, 'φ2', color='tab:orange', offset=1.2)
    # θ: from link 2's member to the extension of link 1's axis, at (h, k).
    ext = deg(st.phi + math.pi / 4)
    ax.plot([hk[0], hk[0] + 0.9 * math.cos(math.radians(ext))],
            [hk[1], hk[1] + 0.9 * math.sin(math.radians(ext))], color='tab:blue', lw=0.8, ls='--')
    angle_arc(ax, hk, dir_hj, ext, 1.1, 'θ', color='tab:blue', offset=1.12)

    ax.set_title('Four-bar of links 1–2–3 (paper frame, Table 1 row 2 over row 1 in grey)\n'
                 f'θ1 = −3°: φ = {deg(st.phi):.1f}°, ρ = {deg(st.rho):.1f}°, ξ = {deg(st.xi):.1f}°, '
                 f'θ = φ+ρ+ξ−225° = {deg(st.theta):.1f}°, φ2 = {deg(st.phi2):.1f}°;  '
                 f'closure θ2..θ4 = {", ".join(f"{deg(t):.1f}" for t in sol.theta[1:])}°',
                 fontsize=9)
    ax.text(0.01, 0.01, 'red triangles: gripping scale tips (fixed pivots); '
            'paper θ = −(joint angle) for right-side grips; lengths in units of l',
            transform=ax.transAxes, fontsize=8)
    ax.set_aspect('equal')
    ax.grid(alpha=0.3)
    ax.set_xlabel('x (l)')
    ax.set_ylabel('y (l)')
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    print(out)


if __name__ == '__main__':
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / 'docs' / 'kinematics_fourbar.png')
