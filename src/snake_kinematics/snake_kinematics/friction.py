"""Directional friction at the scale tips and the friction dissipation of one step (no rclpy).

The standard model for snakes with anisotropic ground friction (Hirose; Liljebäck & Pettersen)
taken quasi-statically: the robot is light and slow, so at each small change of shape the
body's rigid motion (dx, dy, dψ) is the one at which the friction forces at the contacts
balance. With rate-independent (Coulomb) friction that motion minimises the total friction
dissipation, a convex function of (dx, dy, dψ): :meth:`StepProblem.evaluate` is that
function (and its derivatives), step_solver.py minimises it, world.py steps the body.

Contacts: both transverse tips of every link. Tips of the links with scales (1, 3, 5, …)
have directional friction in the link's frame: μ_forward along +u (towards the head),
μ_backward against it, μ_lateral across it (elliptic in between). Tips of the plain links
(2, 4, …) have a low isotropic μ_connector. All contacts carry the same normal load, so only
ratios of the coefficients matter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from snake_kinematics.errors import GeometryError

# One contact's terms of the slip (see StepProblem) and its coefficients, as plain floats:
# base (t, n), ∂/∂tx (t, n), ∂/∂ty (t, n), cos ψ term (t, n), sin ψ term (t, n), μf, μb, μn.
Row = tuple[float, float, float, float, float, float, float, float, float, float, float, float, float]
# Gradient (3) and the upper triangle of the Hessian (00, 01, 02, 11, 12, 22) in q = (tx, ty, ψ).
Gradient = tuple[float, float, float]
Hessian = tuple[float, float, float, float, float, float]
# Points (m, 2) in m: an array or a sequence of (x, y).
Points = np.ndarray | Sequence[Sequence[float]]


def _pairs(points: Points) -> list[tuple[float, float]]:
    """Points (m, 2) as a list of float pairs."""
    values = points.tolist() if isinstance(points, np.ndarray) else points
    return [(float(x), float(y)) for x, y in values]


@dataclass(frozen=True)
class Friction:
    """Friction coefficients (dimensionless, equal normal load at every contact)."""

    forward: float = 0.1
    backward: float = 1.0
    lateral: float = 1.0
    connector: float = 0.1

    def __post_init__(self) -> None:
        for name in ('forward', 'backward', 'lateral', 'connector'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise GeometryError(f'friction coefficient {name} = {value!r}; expected a finite value > 0')


def scaled_links(link_count: int) -> np.ndarray:
    """Boolean mask of the links carrying scales: links 1, 3, 5, … (index 0, 2, 4, …)."""
    mask: np.ndarray = (np.arange(link_count) % 2) == 0
    return mask


class Contacts:
    """Per-contact coefficients for a chain of ``link_count`` crosses (both tips of every link)."""

    def __init__(self, link_count: int, friction: Friction) -> None:
        scaled = np.repeat(scaled_links(link_count), 2)
        self.scaled = scaled
        self.scaled_list: list[bool] = scaled.tolist()
        self.mu_forward = np.where(scaled, friction.forward, friction.connector)
        self.mu_backward = np.where(scaled, friction.backward, friction.connector)
        self.mu_lateral = np.where(scaled, friction.lateral, friction.connector)
        self.mu_forward_list: list[float] = self.mu_forward.tolist()
        self.mu_backward_list: list[float] = self.mu_backward.tolist()
        self.mu_lateral_list: list[float] = self.mu_lateral.tolist()


class StepProblem:
    """The dissipation of one step as a function of the rigid motion q = (tx, ty, ψ).

    Contact i ends at centre + t + R(ψ)·relative_i; its slip from ``old_i`` is taken in the
    contact's own frame (u along its link towards the head, n to the left). In that frame
    R(ψ)·r = cos ψ·(F r) + sin ψ·(F J r), J the quarter turn, so the slip is a cheap affine
    function of (tx, ty, cos ψ, sin ψ). Plain Python over the contacts: for a body of a few
    links numpy's per-call overhead costs more than the arithmetic.
    """

    def __init__(self, relative: Points, centre: Sequence[float], old: Points, axes: Points,
                 contacts: Contacts) -> None:
        # Plain floats (arrays converted once): rows of every contact's frame u = (ux, uy),
        # n = (−uy, ux).
        self.relative = _pairs(relative)
        self.centre = (float(centre[0]), float(centre[1]))
        self.old = _pairs(old)
        self.scaled: list[bool] = contacts.scaled_list
        cx, cy = self.centre
        rows = []
        for (rx, ry), (ox, oy), (ux, uy), mf, mb, mn in zip(
                self.relative, self.old, _pairs(axes), contacts.mu_forward_list,
                contacts.mu_backward_list, contacts.mu_lateral_list):
            dx, dy = cx - ox, cy - oy
            rows.append((ux * dx + uy * dy, -uy * dx + ux * dy, ux, -uy, uy, ux,
                         ux * rx + uy * ry, -uy * rx + ux * ry,
                         -ux * ry + uy * rx, uy * ry + ux * rx, mf, mb, mn))
        self.rows: list[Row] = rows

    def cost(self, q: np.ndarray | tuple[float, float, float], eps2: float = 0.0, skip: int = -1) -> float:
        """Total friction dissipation (per unit normal load, m) of motion q, smoothed by eps2 (m²); contact ``skip`` left out."""
        return self.evaluate(float(q[0]), float(q[1]), float(q[2]), eps2, skip)[0]

    def evaluate(self, q0: float, q1: float, q2: float, eps2: float, skip: int = -1,
                 derivatives: bool = False) -> tuple[float, Gradient, Hessian]:
        """The friction dissipation Σ √(|μ·v|² + eps2) at q = (q0 m, q1 m, q2 rad), with its gradient and Hessian if asked.

        The one place the friction cost is computed: Newton's iterations, its line searches,
        the rotation about a pinned tip (``skip`` = that tip) and the exact comparisons all
        call it. Without ``derivatives`` the gradient and Hessian are zeros.
        """
        cq, sq = math.cos(q2), math.sin(q2)
        sqrt = math.sqrt
        value = g0 = g1 = g2 = 0.0
        h00 = h01 = h02 = h11 = h12 = h22 = 0.0
        rows = self.rows if skip < 0 else self.rows[:skip] + self.rows[skip + 1:]
        if not derivatives:
            # The line searches' and comparisons' case (most calls): the value alone.
            for b0, b1, fx0, fx1, fy0, fy1, r0, r1, p0, p1, mf, mb, mn in rows:
                vt = b0 + fx0 * q0 + fy0 * q1 + cq * r0 + sq * p0
                vn = b1 + fx1 * q0 + fy1 * q1 + cq * r1 + sq * p1
                zt, zn = (mf if vt >= 0.0 else mb) * vt, mn * vn
                value += sqrt(zt * zt + zn * zn + eps2)
            return value, (g0, g1, g2), (h00, h01, h02, h11, h12, h22)
        for b0, b1, fx0, fx1, fy0, fy1, r0, r1, p0, p1, mf, mb, mn in rows:
            vt = b0 + fx0 * q0 + fy0 * q1 + cq * r0 + sq * p0
            vn = b1 + fx1 * q0 + fy1 * q1 + cq * r1 + sq * p1
            mt = mf if vt >= 0.0 else mb
            zt, zn = mt * vt, mn * vn
            rho = sqrt(zt * zt + zn * zn + eps2)
            value += rho
            d0, d1 = -sq * r0 + cq * p0, -sq * r1 + cq * p1          # ∂v/∂ψ
            e0, e1 = -cq * r0 - sq * p0, -cq * r1 - sq * p1          # ∂²v/∂ψ²
            jt0, jt1, jt2 = mt * fx0, mt * fy0, mt * d0
            jn0, jn1, jn2 = mn * fx1, mn * fy1, mn * d1
            at, an = zt / rho, zn / rho
            c0, c1, c2 = at * jt0 + an * jn0, at * jt1 + an * jn1, at * jt2 + an * jn2
            g0 += c0
            g1 += c1
            g2 += c2
            w = 1.0 / rho
            h00 += w * (jt0 * jt0 + jn0 * jn0 - c0 * c0)
            h01 += w * (jt0 * jt1 + jn0 * jn1 - c0 * c1)
            h02 += w * (jt0 * jt2 + jn0 * jn2 - c0 * c2)
            h11 += w * (jt1 * jt1 + jn1 * jn1 - c1 * c1)
            h12 += w * (jt1 * jt2 + jn1 * jn2 - c1 * c2)
            h22 += w * (jt2 * jt2 + jn2 * jn2 - c2 * c2) + at * mt * e0 + an * mn * e1
        return value, (g0, g1, g2), (h00, h01, h02, h11, h12, h22)

    def tip_slips(self, q: np.ndarray) -> list[float]:
        """Slip (m) of every contact for motion q; inf for the plain links' contacts."""
        cq, sq = math.cos(q[2]), math.sin(q[2])
        q0, q1 = float(q[0]), float(q[1])
        return [math.hypot(b0 + fx0 * q0 + fy0 * q1 + cq * r0 + sq * p0,
                           b1 + fx1 * q0 + fy1 * q1 + cq * r1 + sq * p1) if scaled else math.inf
                for (b0, b1, fx0, fx1, fy0, fy1, r0, r1, p0, p1, *_), scaled
                in zip(self.rows, self.scaled)]

    def load(self, j: int, pull: tuple[float, float]) -> float:
        """How loaded contact j is when it must balance the others' pull (x, y): 1 = the edge of its friction set."""
        _, _, fx0, fx1, fy0, fy1, _, _, _, _, mf, mb, mn = self.rows[j]
        # The force j must take to balance the others, in j's (u, n) frame.
        force_t = -(fx0 * pull[0] + fy0 * pull[1])
        force_n = -(fx1 * pull[0] + fy1 * pull[1])
        return math.hypot(force_t / (mf if force_t >= 0.0 else mb), force_n / mn)
