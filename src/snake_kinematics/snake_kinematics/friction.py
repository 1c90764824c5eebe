"""World motion of the body: a quasi-static model with directional friction at the scale tips.

The standard model for snakes with anisotropic ground friction (Hirose; Liljebäck & Pettersen)
taken quasi-statically: the robot is light and slow, so at each small change of shape the
body's rigid motion (dx, dy, dψ) is the one at which the friction forces at the contacts
balance. With rate-independent (Coulomb) friction that motion minimises the total friction
dissipation, a convex function of (dx, dy, dψ). Most steps keep one scale tip stuck: that
case is solved as a one-dimensional rotation about the tip and proved optimal by the force
the tip must hold (solve_rigid_motion); the others by a damped Newton iteration on a
slightly smoothed dissipation (three unknowns).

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
from typing import NamedTuple, Sequence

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
# Newton in the rotation about a pinned tip: at most this many iterations, done when the
# update is below the tolerance (rad). A step's rotation is ~1e-2 rad; 4–6 iterations.
PIN_ITERATIONS = 30
PIN_TOLERANCE_RAD = 1e-13
# A pinned tip whose friction load is at most this (1 = the edge of its friction set) is the
# step's optimum; the slack only absorbs rounding.
PIN_LOAD_MAX = 1.0 + 1e-9
# Smoothing of the other contacts' dissipation about a pinned tip, relative to the step
# (only keeps a second tip that also sticks from dividing by zero).
PIN_SMOOTHING = 1e-9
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
    """Where the body is: θ (rad), link poses in odom (n+1, 3), scale tips (n+1, 2, 2), which tips grip.

    ``path`` (k, 2) holds the centroid (x, y) in m every PATH_SPACING·l of travel, oldest
    first, at most path_length points.
    """

    theta: np.ndarray
    poses: np.ndarray
    tips: np.ndarray
    gripping: np.ndarray
    steps: int = 0
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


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

    def pin(self, j: int, psi: float, eps2: float) -> tuple[np.ndarray, float]:
        """Contact j held in place: the best rotation ψ (rad) about it, and how loaded that leaves j.

        Newton in ψ on the others' (smoothed) dissipation, from ``psi``. Returns the motion q
        and the load on j's friction: the force j must take to balance the others at q, as a
        fraction of the most its friction can give in that direction. A load ≤ 1 proves q is
        the step's optimum (the dissipation is convex and j's share of it is the support
        function of its friction set), so no further search is needed.
        """
        rx, ry = (float(v) for v in self.relative[j])
        tx, ty = (float(v) for v in self.old[j] - self.centre)
        # Rotating about the pinned point, each other contact's slip is A + cos ψ·B + sin ψ·C
        # (per component t, n). Plain Python: for a few links numpy's per-call cost dominates.
        rows = []
        for i, (b0, b1, fx0, fx1, fy0, fy1, r0, r1, p0, p1, mf, mb, mn) in enumerate(self._lists()):
            if i != j:
                rows.append((b0 + fx0 * tx + fy0 * ty, b1 + fx1 * tx + fy1 * ty,
                             r0 - fx0 * rx - fy0 * ry, r1 - fx1 * rx - fy1 * ry,
                             p0 + fx0 * ry - fy0 * rx, p1 + fx1 * ry - fy1 * rx,
                             fx0, fx1, fy0, fy1, mf, mb, mn))
        sqrt = math.sqrt

        def evaluate(angle: float) -> tuple[float, float, float, float, float]:
            """Cost, its first and second derivative in ψ, and the others' pull (x, y)."""
            cq, sq = math.cos(angle), math.sin(angle)
            value = first = second = g0 = g1 = 0.0
            for a0, a1, b0, b1, c0, c1, fx0, fx1, fy0, fy1, mf, mb, mn in rows:
                vt = a0 + cq * b0 + sq * c0
                vn = a1 + cq * b1 + sq * c1
                mt = mf if vt >= 0.0 else mb
                zt, zn = mt * vt, mn * vn
                rho = sqrt(zt * zt + zn * zn + eps2)
                dzt = mt * (cq * c0 - sq * b0)
                dzn = mn * (cq * c1 - sq * b1)
                dot = zt * dzt + zn * dzn
                # v'' = −(v − A), so z·z'' = −μ·z·(v − A) per component.
                zz = -(zt * mt * (vt - a0) + zn * mn * (vn - a1))
                value += rho
                first += dot / rho
                second += (dzt * dzt + dzn * dzn + zz - dot * dot / (rho * rho)) / rho
                at, an = zt / rho, zn / rho
                g0 += at * mt * fx0 + an * mn * fx1
                g1 += at * mt * fy0 + an * mn * fy1
            return value, first, second, g0, g1

        current = evaluate(psi)
        step = 0.0
        for _ in range(PIN_ITERATIONS):
            value, first, second = current[:3]
            step = -first / second if second > 0.0 else -math.copysign(1e-3, first)
            while True:
                trial = evaluate(psi + step)
                if trial[0] <= value or abs(step) < PIN_TOLERANCE_RAD:
                    break
                step *= 0.25
            if trial[0] > value:
                break
            psi += step
            current = trial
            if abs(step) < PIN_TOLERANCE_RAD:
                break
        g0, g1 = current[3], current[4]
        # The force j must take to balance the others, in j's (u, n) frame.
        force_t = -(self.fx[j, 0] * g0 + self.fy[j, 0] * g1)
        force_n = -(self.fx[j, 1] * g0 + self.fy[j, 1] * g1)
        limit_t = self.mu_f[j] if force_t >= 0.0 else self.mu_b[j]
        load = math.hypot(force_t / limit_t, force_n / self.mu_n[j])
        cq, sq = math.cos(psi), math.sin(psi)
        q = np.array([tx - (cq * rx - sq * ry), ty - (sq * rx + cq * ry), psi])
        return q, float(load)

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

    def exact_cost(self, q: np.ndarray) -> float:
        """Total friction dissipation of one motion q (m per unit normal load), unsmoothed."""
        if len(self.mu_f) > NEWTON_PY_MAX_CONTACTS:
            return float(self.cost(q))
        return self._cost_py(float(q[0]), float(q[1]), float(q[2]), 0.0)

    def tip_slips(self, q: np.ndarray) -> list[float]:
        """Slip (m) of every contact for motion q; inf for the plain links' contacts."""
        cq, sq = math.cos(q[2]), math.sin(q[2])
        q0, q1 = float(q[0]), float(q[1])
        return [math.hypot(b0 + fx0 * q0 + fy0 * q1 + cq * r0 + sq * p0,
                           b1 + fx1 * q0 + fy1 * q1 + cq * r1 + sq * p1) if scaled else math.inf
                for (b0, b1, fx0, fx1, fy0, fy1, r0, r1, p0, p1, *_), scaled
                in zip(self._lists(), self.scaled.tolist())]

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


class RigidMotion(NamedTuple):
    """One step's solution: the motion q = (tx m, ty m, ψ rad) and the scale tip held in place, if any."""

    q: np.ndarray
    pinned: int | None


def solve_rigid_motion(relative: np.ndarray, centre: np.ndarray, old: np.ndarray,
                       axes: np.ndarray, contacts: _Contacts, scale: float,
                       guess: RigidMotion | None = None) -> RigidMotion:
    """The rigid motion q = (tx, ty, ψ) that minimises the friction dissipation of one step.

    After the step a contact is at centre + t + R(ψ)·relative_i (m); ``old`` (m, 2) are the
    contacts before it and ``axes`` (m, 2) each contact's link axis u after it. ``scale`` is
    the step's largest deformation displacement (m); ``guess`` the previous step's solution.

    Coulomb dissipation is convex but not smooth where a contact sticks, and the minimum often
    has a tip sticking. So: when the previous step pinned a tip, that tip is tried first
    (Newton in the rotation about it) and kept if its friction can hold it, which proves the
    optimum. Otherwise Newton on a smoothed cost (smoothing tightened in two stages) finds the
    all-slipping optimum or gets close to a sticking one; then the scale tips that slip least
    there are each tried pinned the same way, and failing a proof the cheapest candidate wins.
    The slip is exact in ψ, so no small-angle error accumulates over many steps.
    """
    prob = _StepProblem(relative, centre, old, axes, contacts)
    pin_eps2 = (PIN_SMOOTHING * scale) ** 2
    zero = np.zeros(3)
    starts = [(prob.exact_cost(zero), zero)]
    best, best_cost, tried = None, math.inf, -1
    if guess is not None:
        if guess.pinned is not None:
            tried = guess.pinned
            pinned_q, load = prob.pin(tried, float(guess.q[2]), pin_eps2)
            if load <= PIN_LOAD_MAX:
                return RigidMotion(pinned_q, tried)
            best, best_cost = RigidMotion(pinned_q, tried), prob.exact_cost(pinned_q)
        starts.append((prob.exact_cost(guess.q), np.asarray(guess.q, dtype=float)))
    _, q = min(starts, key=lambda item: item[0])
    for rel_eps in SMOOTHING_STAGES:
        q = prob.newton(q, (rel_eps * scale) ** 2, NEWTON_ITERATIONS)
    cost = prob.exact_cost(q)
    if cost < best_cost:
        best, best_cost = RigidMotion(q, None), cost
    slip = prob.tip_slips(q)
    for j in sorted((i for i in range(len(slip)) if i != tried and slip[i] <= PIN_SLIP * scale),
                    key=slip.__getitem__)[:PIN_CANDIDATES]:
        pinned_q, load = prob.pin(j, float(q[2]), pin_eps2)
        if load <= PIN_LOAD_MAX:
            return RigidMotion(pinned_q, j)
        cost = prob.exact_cost(pinned_q)
        if cost < best_cost:
            best, best_cost = RigidMotion(pinned_q, j), cost
    return best


class WorldModel:
    """The body's pose in odom, advanced quasi-statically as θ changes."""

    def __init__(self, joint_count: int = 4, geometry: body.CrossGeometry = body.CrossGeometry(),
                 friction: Friction = Friction(), max_step_rad: float = math.radians(0.5),
                 max_steps_per_update: int = 400, path_length: int = 2000) -> None:
        if joint_count < 1:
            raise GeometryError(f'joint_count = {joint_count}; expected at least 1')
        if path_length < 2:
            raise GeometryError(f'path_length = {path_length}; expected at least 2 points')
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
        self._last: RigidMotion | None = None
        # The solved shape with link 1 at the origin (θ, contacts), reused by the next step.
        self._local_cache: tuple[np.ndarray, np.ndarray] | None = None

    def set_friction(self, friction: Friction) -> None:
        """Change the friction coefficients from the next step on."""
        self.friction = friction
        self._contacts = _Contacts(self.joint_count + 1, friction)

    def _local(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Link poses, contacts (m, 2) and contact headings for θ with link 1 at the origin."""
        poses = body.link_poses(theta, self.geometry.l)
        tips = body.scale_tips(poses, self.geometry.half_width).reshape(-1, 2)
        return poses, tips, np.repeat(poses[:, 2], 2)

    def reset(self, theta: Sequence[float], pose: Sequence[float] = (0.0, 0.0, 0.0)) -> WorldState:
        """Place the body with shape θ (rad) and link 1 at ``pose`` (x m, y m, yaw rad); nothing grips yet."""
        theta = self._check(theta)
        poses = body.link_poses(theta, self.geometry.l, pose)
        self.state = WorldState(theta=theta, poses=poses,
                                tips=body.scale_tips(poses, self.geometry.half_width),
                                gripping=np.zeros((self.joint_count + 1, 2), dtype=bool))
        self.state.path = poses[:, :2].mean(axis=0)[None, :]
        self._last = None
        self._local_cache = None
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
        x0, y0, yaw = (float(v) for v in st.poses[0])
        rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
        cache = self._local_cache
        if cache is not None and np.array_equal(cache[0], st.theta):
            old_local = cache[1]
        else:
            old_local = self._local(st.theta)[1]
        local_poses, new_local, headings = self._local(theta_new)
        self._local_cache = (theta_new.copy(), new_local)
        origin = np.array([x0, y0])
        old_world = old_local @ rot.T + origin
        new_world = new_local @ rot.T + origin       # link 1 held still
        centre = new_world.mean(axis=0)
        shift = new_world - old_world
        scale = float(np.max(np.linalg.norm(shift, axis=1)))
        if scale <= 0.0:
            st.theta = theta_new
            return
        world_headings = headings + yaw
        axes = np.stack([np.cos(world_headings), np.sin(world_headings)], axis=-1)
        motion = solve_rigid_motion(new_world - centre, centre, old_world, axes,
                                    self._contacts, scale, self._last)
        self._last = motion
        q = motion.q
        # The whole shape moves rigidly by q about the centre: poses and tips in one transform.
        c, s = math.cos(q[2]), math.sin(q[2])
        turn = np.array([[c, -s], [s, c]])
        link1 = centre + q[:2] + turn @ (origin - centre)
        pose = (float(link1[0]), float(link1[1]), float(body.wrap_angle(yaw + q[2])))
        poses = body.compose(pose, local_poses)
        moved = (new_world - centre) @ turn.T + centre + q[:2]
        slip = np.linalg.norm(moved - old_world, axis=1)
        grip = (slip < GRIP_FRACTION * scale) & self._contacts.scaled
        st.poses, st.tips, st.theta = poses, moved.reshape(-1, 2, 2), theta_new
        st.gripping = grip.reshape(-1, 2)
        st.steps += 1
        centroid = poses[:, :2].mean(axis=0)
        # The path keeps a point per PATH_SPACING·l of travel, so it covers a long run.
        last = st.path[-1]
        if math.hypot(centroid[0] - last[0], centroid[1] - last[1]) >= PATH_SPACING * self.geometry.l:
            # A point per PATH_SPACING·l is a few a second: copying the array then is cheap,
            # and readers get one contiguous (k, 2) array.
            st.path = np.vstack([st.path[1 - self.path_length:], centroid[None, :]])
