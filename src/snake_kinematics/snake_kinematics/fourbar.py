"""The chained four-bars of the body (links 1–2–3, 3–4–5, …) on fixed grips, solved from θ1.

Links 1, 3, 5, … grip the ground each with one scale tip, all on the same side (docs/design.md#figure-reconstruction).
Link 1 turns about its tip, link 2 is the coupler, link 3 turns about its tip and is at the
same time the crank of the next four-bar (3–4–5), and so on: one degree of freedom, driven
by θ1. This module maps the body frame (body.py) to the paper frame of paper_equations.py,
solves θ1 → φ numerically, then walks the chain with eqs. 10 and 11.

Paper frame per grip side (found by reading eqs. 8–11 against the start configuration):
- right tips gripping (Table 1 rows 1→3): the body frame turned by π; θ_paper = −θ;
- left tips gripping (rows 4→6, the mirror image): the body frame mirrored in x; θ_paper = θ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from snake_kinematics import body, paper_equations as pe
from snake_kinematics.errors import GeometryError

RIGHT = body.RIGHT
LEFT = body.LEFT

# Per side: the 2x2 map body → paper frame, and the sign from the paper's θ to the joint angle.
_FRAMES = {
    RIGHT: (np.array([[-1.0, 0.0], [0.0, -1.0]]), -1.0),
    LEFT: (np.array([[-1.0, 0.0], [0.0, 1.0]]), 1.0),
}


def _heading_to_body(angle_paper: float, side: int) -> float:
    return angle_paper - math.pi if side == RIGHT else math.pi - angle_paper


@dataclass(frozen=True)
class ChainSolution:
    """The closed chain for one θ1: every joint angle (rad), link poses in the body frame, φ per four-bar."""

    theta: np.ndarray
    poses: np.ndarray
    phis: tuple[float, ...]
    states: tuple[pe.FourBarState, ...]


class ChainedFourBar:
    """The body on fixed grips (one side, links 1, 3, 5, …), driven by θ1."""

    def __init__(self, theta_start: Sequence[float], side: int = RIGHT,
                 geometry: body.CrossGeometry = body.CrossGeometry(),
                 origin: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        angles = np.asarray(theta_start, dtype=float)
        if angles.ndim != 1 or angles.size < 2 or angles.size % 2:
            raise GeometryError(
                f'{angles.size} joint angles; the chained four-bar needs an even number '
                '(an odd number of links, every other one gripping)')
        if side not in _FRAMES:
            raise GeometryError(f'grip side {side!r}; expected body.LEFT or body.RIGHT')
        if not math.isclose(geometry.half_width, geometry.l, rel_tol=1e-12):
            raise GeometryError(
                f'w = {geometry.half_width} m differs from l = {geometry.l} m: eqs. 10 and 11 '
                'assume the symmetric cross (r at 45° to the link axis)')
        self.geometry = geometry
        self.side = side
        self._map, self._sign = _FRAMES[side]
        start = body.body_shape(angles, geometry, origin)
        self.start = start
        self.grips = start.tips[0::2, side].copy()          # body frame, links 1, 3, 5, …
        paper = self.grips @ self._map.T
        self.grounds = tuple(pe.Ground(float(p[0]), float(p[1]), float(q[0]), float(q[1]))
                             for p, q in zip(paper[:-1], paper[1:]))
        crank = (start.joints[0] @ self._map.T) - paper[0]
        self.phi_start = math.atan2(crank[1], crank[0])
        self.l = geometry.l
        self.r = geometry.r

    def paper_theta(self, theta1: float) -> float:
        """θ1 (rad, Table 1 sense) as the paper's θ of the first four-bar."""
        return self._sign * theta1

    def solve(self, theta1: float) -> ChainSolution:
        """Close the chain for joint 1 at θ1 (rad): all joint angles and link poses (body frame)."""
        phi = pe.phi_of_theta(self.paper_theta(theta1), self.l, self.r, self.grounds[0],
                              self.phi_start)
        return self.solve_crank(phi)

    def solve_crank(self, phi: float) -> ChainSolution:
        """Close the chain for link 1's crank angle φ (rad, paper frame): the paper's own direction, eqs. 10–11.

        Eqs. 1–12 give every joint angle from φ; Table 1 looks computed this way, θ1 included
        (row 3 is φ = −88° to within rounding, see RESULTS.md). Raises OutOfRangeError where
        a four-bar does not close.
        """
        thetas: list[float] = []
        states: list[pe.FourBarState] = []
        phis: list[float] = []
        for ground in self.grounds:
            st = pe.solve(phi, self.l, self.r, ground)
            states.append(st)
            phis.append(phi)
            thetas += [self._sign * st.theta, self._sign * st.theta_next]
            phi = st.phi2
        theta = np.array(thetas)
        # Link 1: its crank r at φ from the grip, its axis at φ + π/4 + π (paper frame).
        phi1 = phis[0]
        grip = self.grips[0]
        crank_paper = self.r * np.array([math.cos(phi1), math.sin(phi1)])
        joint1 = grip + self._map.T @ crank_paper
        yaw1 = _heading_to_body(phi1 + 1.25 * math.pi, self.side)
        centre = joint1 + self.l * np.array([math.cos(yaw1), math.sin(yaw1)])
        poses = body.link_poses(theta, self.l, (centre[0], centre[1], float(body.wrap_angle(yaw1))))
        return ChainSolution(theta=theta, poses=poses, phis=tuple(phis), states=tuple(states))

    def sweep(self, theta1_values: Sequence[float]) -> list[ChainSolution]:
        """Solve for several θ1 values (rad); each solution is independent (the chain is a closure)."""
        return [self.solve(t) for t in theta1_values]
