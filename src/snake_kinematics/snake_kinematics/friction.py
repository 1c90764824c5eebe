"""World motion of the body: a quasi-static model with directional friction at the scale tips.

The standard model for snakes with anisotropic ground friction (Hirose; Liljebäck & Pettersen)
taken quasi-statically: the robot is light and slow, so at each small change of shape the
body's rigid motion (dx, dy, dψ) is the one at which the friction forces at the contacts
balance. With rate-independent (Coulomb) friction that motion minimises the total friction
dissipation, a convex function of (dx, dy, dψ), solved here by a damped Newton iteration on
a slightly smoothed dissipation (three unknowns, vectorised over the contacts).

Contacts: both transverse tips of every link. Tips of the links with scales (1, 3, 5, …)
have directional friction in the link's frame: μ_forward along +u (towards the head),
μ_backward against it, μ_lateral across it (elliptic in between). Tips of the plain links
(2, 4, …) have a low isotropic μ_connector. All contacts carry the same normal load, so only
ratios of the coefficients matter.

In the limit of high grip (μ_backward, μ_lateral ≫ μ_forward) the tips that would move
backwards stick and the body moves as the fixed-pivot four-bars of fourbar.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from snake_kinematics import body
from snake_kinematics.errors import GeometryError

# Smoothing of the dissipation near zero slip, relative to the step's largest deformation
# displacement: a coarse stage to get near, a fine one so a sticking tip barely slips.
SMOOTHING_STAGES = (1e-3, 1e-6)
NEWTON_ITERATIONS = 6
# Sticking candidates: the scale tips slipping least after Newton (at most this many, and
# only those slipping less than PIN_SLIP of the step) are held exactly in place in turn.
PIN_CANDIDATES = 2
PIN_SLIP = 0.05
# The search over the rotation about a pinned tip: points per grid and zooms (each zoom
# narrows the range to two grid spacings, so precision ≈ range·(2/(points−1))^zooms).
# 129 × 4 matches the precision of 33 × 6 (to 1e-8 l over a cycle) in fewer numpy calls.
GRID_POINTS = 129
GRID_ZOOMS = 4
# Up to this many contacts Newton runs in plain Python (faster than numpy's per-call
# overhead for a few links); beyond it, vectorised.
NEWTON_PY_MAX_CONTACTS = 40
# A scale tip grips when its slip in a step is below this fraction of the step's largest
# deformation displacement.
GRIP_FRACTION = 0.02
# Spacing of the recorded body path, in units of l.
PATH_SPACING = 0.2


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


@dataclass
class WorldState:
    """Where the body is: θ (rad), link poses in odom (n+1, 3), scale tips (n+1, 2, 2), which tips grip."""

    theta: np.ndarray
    poses: np.ndarray
    tips: np.ndarray
    gripping: np.ndarray
    steps: int = 0
    path: list = field(default_factory=list)


def scaled_links(link_count: int) -> np.ndarray:
    """Boolean mask of the links carrying scales: links 1, 3, 5, … (index 0, 2, 4, …)."""
    return (np.arange(link_count) % 2) == 0


class _Contacts:
    """Per-contact coefficients for a chain of ``link_count`` crosses (both tips of every link)."""

    def __init__(self, link_count: int, friction: Friction) -> None:
        scaled = np.repeat(scaled_links(link_count), 2)
        self.scaled = scaled
        self.mu_forward = np.where(scaled, friction.forward, friction.connector)
        self.mu_backward = np.where(scaled, friction.backward, friction.connector)
        self.mu_lateral = np.where(scaled, friction.lateral, friction.connector)


class _StepProblem:
    """The dissipation of one step as a function of the rigid motion q = (tx, ty, ψ).

    Contact i ends at centre + t + R(ψ)·relative_i; its slip from ``old_i`` is taken in the
    contact's own frame (u along its link towards the head, n to the left). In that frame
    R(ψ)·r = cos ψ·(F r) + sin ψ·(F J r), J the quarter turn, so the slip is a cheap affine
    function of (tx, ty, cos ψ, sin ψ).
    """

    def __init__(self, relative: np.ndarray, centre: np.ndarray, old: np.ndarray,
                 axes: np.ndarray, contacts: _Contacts) -> None:
        ux, uy = axes[:, 0], axes[:, 1]
        # Rows u and n of every contact's frame: u = (ux, uy), n = (−uy, ux).
        self.fx = np.stack([ux, -uy], axis=-1)                     # (m, 2): u·x̂, n·x̂
        self.fy = np.stack([uy, ux], axis=-1)                      # (m, 2): u·ŷ, n·ŷ
        d = centre - old
        self.base = self.fx * d[:, :1] + self.fy * d[:, 1:]
        rx, ry = relative[:, :1], relative[:, 1:]
        self.rel_f = self.fx * rx + self.fy * ry
        self.perp_f = -self.fx * ry + self.fy * rx
        self.relative = relative
        self.centre = centre
        self.old = old
        self.mu_f = contacts.mu_forward
        self.mu_b = contacts.mu_backward
        self.mu_n = contacts.mu_lateral
        self.scaled = contacts.scaled
        self._rows: tuple | None = None

    def slip(self, q: np.ndarray) -> np.ndarray:
        """Slip of every contact in its (u, n) frame (m), shape (..., m, 2), for motions q (..., 3)."""
        q = np.asarray(q, dtype=float)
        c = np.cos(q[..., 2])[..., None, None]
        s = np.sin(q[..., 2])[..., None, None]
        return (self.base + self.fx * q[..., 0, None, None] + self.fy * q[..., 1, None, None]
                + c * self.rel_f + s * self.perp_f)

    def cost(self, q: np.ndarray, eps2: float = 0.0) -> np.ndarray:
        """Total friction dissipation (per unit normal load, m) for motions q (..., 3)."""
        v = self.slip(q)
        vt, vn = v[..., 0], v[..., 1]
        zt = np.where(vt >= 0.0, self.mu_f, self.mu_b) * vt
        zn = self.mu_n * vn
        return np.sqrt(zt * zt + zn * zn + eps2).sum(axis=-1)

    def pinned(self, j: np.ndarray, psi: np.ndarray) -> np.ndarray:
        """Motions that keep contacts ``j`` (k,) exactly in place, for rotations ψ (k, g): (k, g, 3)."""
        r = self.relative[j][:, None, :]
        c, s = np.cos(psi), np.sin(psi)
        target = (self.old[j] - self.centre)[:, None, :]
        return np.stack([target[..., 0] - (c * r[..., 0] - s * r[..., 1]),
                         target[..., 1] - (s * r[..., 0] + c * r[..., 1]), psi], axis=-1)

    def best_pinned(self, j: int, psi_mid: float, half: float) -> tuple[np.ndarray, float]:
        """Contact j held in place: the best rotation about it, by zooming vectorised grids."""
        lo, hi = psi_mid - half, psi_mid + half
        idx = np.array([j])
        for _ in range(GRID_ZOOMS):
            psi = np.linspace(lo, hi, GRID_POINTS)
            costs = self.cost(self.pinned(idx, psi[None, :]))[0]
            k = int(np.argmin(costs))
            spacing = (hi - lo) / (GRID_POINTS - 1)
            if k in (0, GRID_POINTS - 1):
                # The minimum lies beyond the range: widen around the edge instead of zooming.
                width = hi - lo
                lo, hi = psi[k] - width, psi[k] + width
            else:
                lo, hi = psi[k] - spacing, psi[k] + spacing
        q = self.pinned(idx, np.array([[0.5 * (lo + hi)]]))[0, 0]
        return q, float(self.cost(q))

    def _lists(self) -> tuple:
        if self._rows is None:
            self._rows = tuple(zip(
                self.base[:, 0].tolist(), self.base[:, 1].tolist(),
                self.fx[:, 0].tolist(), self.fx[:, 1].tolist(),
                self.fy[:, 0].tolist(), self.fy[:, 1].tolist(),
                self.rel_f[:, 0].tolist(), self.rel_f[:, 1].tolist(),
                self.perp_f[:, 0].tolist(), self.perp_f[:, 1].tolist(),
                self.mu_f.tolist(), self.mu_b.tolist(), self.mu_n.tolist()))
        return self._rows

    def _cost_py(self, q0: float, q1: float, q2: float, eps2: float) -> float:
        cq, sq = math.cos(q2), math.sin(q2)
        total = 0.0
        for b0, b1, fx0, fx1, fy0, fy1, r0, r1, p0, p1, mf, mb, mn in self._lists():
            vt = b0 + fx0 * q0 + fy0 * q1 + cq * r0 + sq * p0
            vn = b1 + fx1 * q0 + fy1 * q1 + cq * r1 + sq * p1
            zt = (mf if vt >= 0.0 else mb) * vt
            zn = mn * vn
            total += math.sqrt(zt * zt + zn * zn + eps2)
        return total

    def best_pinned_each(self, js: np.ndarray, psi_mid: float,
                         half: float) -> tuple[np.ndarray, np.ndarray]:
        """best_pinned for several contacts at once (one grid per contact): motions (k, 3), costs (k,)."""
        k = len(js)
        lo = np.full(k, psi_mid - half)
        hi = np.full(k, psi_mid + half)
        unit = np.linspace(0.0, 1.0, GRID_POINTS)
        rows = np.arange(k)
        for _ in range(GRID_ZOOMS):
            psi = lo[:, None] + (hi - lo)[:, None] * unit
            idx = np.argmin(self.cost(self.pinned(js, psi)), axis=1)
            best = psi[rows, idx]
            width = hi - lo
            # At an edge the minimum lies beyond the range: widen around it instead of zooming.
            reach = np.where((idx == 0) | (idx == GRID_POINTS - 1), width, width / (GRID_POINTS - 1))
            lo, hi = best - reach, best + reach
        q = self.pinned(js, (0.5 * (lo + hi))[:, None])[:, 0]
        return q, self.cost(q)

    def newton(self, q: np.ndarray, eps2: float, iterations: int) -> np.ndarray:
        """Damped Newton on the smoothed dissipation from q (the case where every contact slips).

        Plain Python over the contacts: for a body of a few links the numpy version spends
        its time in per-call overhead (``newton_numpy`` keeps it, for larger bodies and as
        the reference; a test checks that both agree).
        """
        if len(self.mu_f) > NEWTON_PY_MAX_CONTACTS:
            return self.newton_numpy(q, eps2, iterations)
        sqrt, cos, sin = math.sqrt, math.cos, math.sin
        q0, q1, q2 = (float(v) for v in q)
        current = self._cost_py(q0, q1, q2, eps2)
        rows = self._lists()
        for _ in range(iterations):
            cq, sq = cos(q2), sin(q2)
            g0 = g1 = g2 = 0.0
            h00 = h01 = h02 = h11 = h12 = h22 = 0.0
            for b0, b1, fx0, fx1, fy0, fy1, r0, r1, p0, p1, mf, mb, mn in rows:
                vt = b0 + fx0 * q0 + fy0 * q1 + cq * r0 + sq * p0
                vn = b1 + fx1 * q0 + fy1 * q1 + cq * r1 + sq * p1
                mt = mf if vt >= 0.0 else mb
                zt, zn = mt * vt, mn * vn
                rho = sqrt(zt * zt + zn * zn + eps2)
                d0, d1 = -sq * r0 + cq * p0, -sq * r1 + cq * p1
                e0, e1 = -cq * r0 - sq * p0, -cq * r1 - sq * p1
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
            # Solve H·step = −g by Cramer's rule (H symmetric 3×3).
            m00 = h11 * h22 - h12 * h12
            m01 = h02 * h12 - h01 * h22
            m02 = h01 * h12 - h02 * h11
            det = h00 * m00 + h01 * m01 + h02 * m02
            if not math.isfinite(det) or det == 0.0:
                break
            m11 = h00 * h22 - h02 * h02
            m12 = h01 * h02 - h00 * h12
            m22 = h00 * h11 - h01 * h01
            s0 = -(m00 * g0 + m01 * g1 + m02 * g2) / det
            s1 = -(m01 * g0 + m11 * g1 + m12 * g2) / det
            s2 = -(m02 * g0 + m12 * g1 + m22 * g2) / det
            decrement = -(g0 * s0 + g1 * s1 + g2 * s2)
            if not math.isfinite(decrement) or decrement <= 1e-30:
                break
            t = 1.0
            while True:
                c0, c1, c2 = q0 + t * s0, q1 + t * s1, q2 + t * s2
                value = self._cost_py(c0, c1, c2, eps2)
                if value <= current - 1e-4 * t * decrement:
                    break
                t *= 0.25
                if t < 1e-4:
                    return np.array([q0, q1, q2])
            q0, q1, q2, current = c0, c1, c2, value
            if decrement < 1e-10 * current:
                break
        return np.array([q0, q1, q2])

    def newton_numpy(self, q: np.ndarray, eps2: float, iterations: int) -> np.ndarray:
        """The same damped Newton, vectorised over the contacts with numpy."""
        q = np.array(q, dtype=float)
        current = float(self.cost(q, eps2))
        for _ in range(iterations):
            cq, sq = math.cos(q[2]), math.sin(q[2])
            v = self.base + self.fx * q[0] + self.fy * q[1] + cq * self.rel_f + sq * self.perp_f
            mu_t = np.where(v[:, 0] >= 0.0, self.mu_f, self.mu_b)
            zt, zn = mu_t * v[:, 0], self.mu_n * v[:, 1]
            rho = np.sqrt(zt * zt + zn * zn + eps2)
            dpsi = -sq * self.rel_f + cq * self.perp_f             # dv/dψ (m, 2)
            d2psi = -cq * self.rel_f - sq * self.perp_f
            # dz/dq for the u and n rows of every contact: (2m, 3).
            jt = mu_t[:, None] * np.stack([self.fx[:, 0], self.fy[:, 0], dpsi[:, 0]], axis=-1)
            jn = self.mu_n[:, None] * np.stack([self.fx[:, 1], self.fy[:, 1], dpsi[:, 1]], axis=-1)
            at, an = zt / rho, zn / rho                              # ∂ρ/∂z
            g = at[:, None] * jt + an[:, None] * jn                  # per-contact gradient (m, 3)
            grad = g.sum(axis=0)
            w = 1.0 / rho
            hess = ((jt * w[:, None]).T @ jt + (jn * w[:, None]).T @ jn
                    - (g * w[:, None]).T @ g)
            hess[2, 2] += float(np.sum(at * mu_t * d2psi[:, 0] + an * self.mu_n * d2psi[:, 1]))
            try:
                step = -np.linalg.solve(hess, grad)
            except np.linalg.LinAlgError:
                break
            decrement = -float(grad @ step)
            if not math.isfinite(decrement) or decrement <= 1e-30:
                break
            t = 1.0
            while True:
                cand = q + t * step
                value = float(self.cost(cand, eps2))
                if value <= current - 1e-4 * t * decrement:
                    break
                t *= 0.25
                if t < 1e-4:
                    return q
            q, current = cand, value
            if decrement < 1e-10 * current:
                break
        return q


def solve_rigid_motion(relative: np.ndarray, centre: np.ndarray, old: np.ndarray,
                       axes: np.ndarray, contacts: _Contacts, scale: float, length: float,
                       guess: np.ndarray | None = None) -> np.ndarray:
    """The rigid motion q = (tx, ty, ψ) that minimises the friction dissipation of one step.

    After the step a contact is at centre + t + R(ψ)·relative_i (m); ``old`` (m, 2) are the
    contacts before it and ``axes`` (m, 2) each contact's link axis u after it. ``scale`` is
    the step's largest deformation displacement (m) and ``length`` a body dimension (m) that
    sets the range of rotations searched.

    Coulomb dissipation is convex but not smooth where a contact sticks, and the minimum often
    has a tip sticking. So: Newton on a smoothed cost (smoothing tightened in two stages)
    finds the all-slipping optimum or gets close to a sticking one; then the scale tips that
    slip least there are each held exactly in place and the rotation about them optimised (a
    one-dimensional convex search); the cheapest candidate wins. The slip is exact in ψ, so
    no small-angle error accumulates over many steps.
    """
    prob = _StepProblem(relative, centre, old, axes, contacts)
    q = np.zeros(3) if guess is None else np.asarray(guess, dtype=float)
    if float(prob.cost(np.zeros(3))) < float(prob.cost(q)):
        q = np.zeros(3)
    for rel_eps in SMOOTHING_STAGES:
        q = prob.newton(q, (rel_eps * scale) ** 2, NEWTON_ITERATIONS)
    best_q, best_cost = q, float(prob.cost(q))
    v = prob.slip(q)
    slip = np.where(prob.scaled, np.hypot(v[:, 0], v[:, 1]), np.inf)
    half = 2.0 * scale / length
    order = np.argsort(slip)[:PIN_CANDIDATES]
    js = order[slip[order] <= PIN_SLIP * scale]
    if js.size:
        cands, costs = prob.best_pinned_each(js, float(q[2]), half)
        k = int(np.argmin(costs))
        if costs[k] < best_cost:
            best_q = cands[k]
    return best_q


class WorldModel:
    """The body's pose in odom, advanced quasi-statically as θ changes."""

    def __init__(self, joint_count: int = 4, geometry: body.CrossGeometry = body.CrossGeometry(),
                 friction: Friction = Friction(), max_step_rad: float = math.radians(0.5),
                 max_steps_per_update: int = 400, path_length: int = 2000) -> None:
        if joint_count < 1:
            raise GeometryError(f'joint_count = {joint_count}; expected at least 1')
        if not (math.isfinite(max_step_rad) and max_step_rad > 0.0):
            raise GeometryError(f'max_step_rad = {max_step_rad!r}; expected a finite angle > 0 rad')
        self.joint_count = joint_count
        self.geometry = geometry
        self.friction = friction
        self.max_step_rad = max_step_rad
        self.max_steps_per_update = max_steps_per_update
        self.path_length = path_length
        self._contacts = _Contacts(joint_count + 1, friction)
        self.state: WorldState | None = None
        self._last_q: np.ndarray | None = None

    def set_friction(self, friction: Friction) -> None:
        """Change the friction coefficients from the next step on."""
        self.friction = friction
        self._contacts = _Contacts(self.joint_count + 1, friction)

    def _local_tips(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        poses = body.link_poses(theta, self.geometry.l)
        return body.scale_tips(poses, self.geometry.half_width).reshape(-1, 2), np.repeat(poses[:, 2], 2)

    def reset(self, theta: Sequence[float], pose: Sequence[float] = (0.0, 0.0, 0.0)) -> WorldState:
        """Place the body with shape θ (rad) and link 1 at ``pose`` (x m, y m, yaw rad); nothing grips yet."""
        theta = self._check(theta)
        poses = body.link_poses(theta, self.geometry.l, pose)
        self.state = WorldState(theta=theta, poses=poses,
                                tips=body.scale_tips(poses, self.geometry.half_width),
                                gripping=np.zeros((self.joint_count + 1, 2), dtype=bool))
        self.state.path.append(poses[:, :2].mean(axis=0).copy())
        self._last_q = None
        return self.state

    def preview(self, theta: Sequence[float]) -> np.ndarray:
        """Link poses (n+1, 3) for shape θ (rad) with link 1 where the last solved step left it."""
        theta = self._check(theta)
        if self.state is None:
            return body.link_poses(theta, self.geometry.l)
        return body.link_poses(theta, self.geometry.l, self.state.poses[0])

    def track(self, theta: Sequence[float]) -> np.ndarray:
        """Link poses (n+1, 3) for the measured shape θ (rad), solving world motion once θ has moved max_step_rad.

        The node's rule for a stream of joint vectors: the first places the body, later ones
        run the solve only when some joint has moved ``max_step_rad`` since the last solve
        (the change walked in steps of about that size), else the shape is drawn with link 1
        where the last solve left it. Fed every message or only the newest of a burst, the
        body ends up in nearly the same place (tested), so a caller may coalesce.
        """
        if self.state is None:
            self.reset(theta)
            return self.preview(theta)
        theta = self._check(theta)
        pending = self.pending(theta)
        if pending >= self.max_step_rad:
            # Solve whole steps of exactly max_step_rad towards θ and leave the remainder
            # pending: the solved steps then do not depend on how far apart the messages
            # are, so processing only the newest of a burst changes nothing but rounding.
            whole = math.floor(pending / self.max_step_rad) * self.max_step_rad
            st = self.state
            self.update(st.theta + (theta - st.theta) * (whole / pending))
        return self.preview(theta)

    def pending(self, theta: Sequence[float]) -> float:
        """Largest joint change (rad) between θ and the last solved shape (inf before the first)."""
        if self.state is None:
            return math.inf
        return float(np.max(np.abs(self._check(theta) - self.state.theta)))

    def _check(self, theta: Sequence[float]) -> np.ndarray:
        arr = np.asarray(theta, dtype=float)
        if arr.shape != (self.joint_count,) or not np.all(np.isfinite(arr)):
            raise GeometryError(
                f'joint vector {arr.tolist()!r}; expected {self.joint_count} finite angles in rad')
        return arr

    def update(self, theta: Sequence[float]) -> WorldState:
        """Move to shape θ (rad): split the change into steps of about max_step_rad and solve each."""
        theta = self._check(theta)
        if self.state is None:
            return self.reset(theta)
        st = self.state
        delta = theta - st.theta
        largest = float(np.max(np.abs(delta))) if delta.size else 0.0
        if largest == 0.0:
            return st
        # Steps of about max_step_rad (rounded, so at most 1.5× it): a change just over one
        # step is one solve, not two half steps.
        steps = max(1, int(round(largest / self.max_step_rad)))
        steps = min(steps, self.max_steps_per_update)
        for k in range(1, steps + 1):
            self._step(st.theta + (theta - st.theta) / (steps - k + 1))
        st.theta = theta
        return st

    def _step(self, theta_new: np.ndarray) -> None:
        st = self.state
        yaw = st.poses[0, 2]
        rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
        old_local, _ = self._local_tips(st.theta)
        new_local, headings = self._local_tips(theta_new)
        origin = st.poses[0, :2]
        old_world = old_local @ rot.T + origin
        new_world = new_local @ rot.T + origin       # link 1 held still
        centre = new_world.mean(axis=0)
        shift = new_world - old_world
        scale = float(np.max(np.linalg.norm(shift, axis=1)))
        world_headings = headings + yaw
        axes = np.stack([np.cos(world_headings), np.sin(world_headings)], axis=-1)
        if scale <= 0.0:
            st.theta = theta_new
            return
        q = solve_rigid_motion(new_world - centre, centre, old_world, axes,
                               self._contacts, scale, self.geometry.l, self._last_q)
        self._last_q = q
        c, s = math.cos(q[2]), math.sin(q[2])
        turn = np.array([[c, -s], [s, c]])
        x1 = centre + q[:2] + turn @ (origin - centre)
        pose = (x1[0], x1[1], float(body.wrap_angle(yaw + q[2])))
        poses = body.link_poses(theta_new, self.geometry.l, pose)
        tips = body.scale_tips(poses, self.geometry.half_width)
        slip = np.linalg.norm(tips.reshape(-1, 2) - old_world, axis=1)
        grip = (slip < GRIP_FRACTION * scale) & self._contacts.scaled
        st.poses, st.tips, st.theta = poses, tips, theta_new
        st.gripping = grip.reshape(-1, 2)
        st.steps += 1
        centroid = poses[:, :2].mean(axis=0)
        # The path keeps a point per PATH_SPACING·l of travel, so it covers a long run.
        if np.hypot(*(centroid - st.path[-1])) >= PATH_SPACING * self.geometry.l:
            st.path.append(centroid)
        if len(st.path) > self.path_length:
            del st.path[: len(st.path) - self.path_length]
