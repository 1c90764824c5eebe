"""The rigid motion of one quasi-static step: the minimum of the friction dissipation (no rclpy).

Most steps keep one scale tip stuck: that case is solved as a one-dimensional rotation about
the tip and proved optimal by the force the tip must hold (:func:`pin`); the others by a
damped Newton iteration on a slightly smoothed dissipation in (tx, ty, ψ) (:func:`newton`).
Both take the cost and its derivatives from friction.StepProblem.evaluate.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np

from snake_kinematics.friction import Contacts, Points, StepProblem

# Smoothing of the dissipation near zero slip, relative to the step's largest deformation
# displacement: a coarse stage to get near, a fine one so a sticking tip barely slips.
SMOOTHING_STAGES = (1e-3, 1e-6)
NEWTON_ITERATIONS = 6
# Sticking candidates: the scale tips slipping least after Newton (at most this many, and
# only those slipping less than PIN_SLIP of the step) are held exactly in place in turn.
# Along two Table 1 cycles the tips that did stick slipped at most 8.7e-4 of the step after
# Newton: 0.01 keeps a margin of 11 and tries 78 pins that fail, where 0.05 tried 231 (a
# third of the solve time). The motion came out identical for the default friction and for
# two high-grip sets; 0.005 changed one of them by 5e-5 m (measured with scripts/benchmark.py).
PIN_CANDIDATES = 2
PIN_SLIP = 0.01
# Newton in the rotation about a pinned tip: at most this many iterations, done when the
# update is below the tolerance (rad). A step's rotation is ~1e-2 rad; 4–6 iterations.
# Newton converges quadratically here (updates 1e-5, 1e-8, 1e-14 … rad measured), so an
# update below 1e-8 rad leaves an error far below it; 1e-13 cost one or two more
# evaluations per pin for a change of 1e-9 m in a cycle's travel (measured with scripts/benchmark.py).
PIN_ITERATIONS = 30
PIN_TOLERANCE_RAD = 1e-8
# A pinned tip whose friction load is at most this (1 = the edge of its friction set) is the
# step's optimum; the slack only absorbs rounding.
PIN_LOAD_MAX = 1.0 + 1e-9
# Smoothing of the other contacts' dissipation about a pinned tip, relative to the step
# (only keeps a second tip that also sticks from dividing by zero).
PIN_SMOOTHING = 1e-9


class RigidMotion(NamedTuple):
    """One step's solution: the motion q = (tx m, ty m, ψ rad) and the scale tip held in place, if any."""

    q: np.ndarray
    pinned: int | None


def newton(prob: StepProblem, q: np.ndarray, eps2: float, iterations: int) -> np.ndarray:
    """Damped Newton on the smoothed dissipation from q (the case where every contact slips)."""
    q0, q1, q2 = (float(v) for v in q)
    for _ in range(iterations):
        # The value comes with the derivatives (the same sum as a value-only call).
        current, (g0, g1, g2), (h00, h01, h02, h11, h12, h22) = prob.evaluate(
            q0, q1, q2, eps2, derivatives=True)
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
            value = prob.evaluate(c0, c1, c2, eps2)[0]
            if value <= current - 1e-4 * t * decrement:
                break
            t *= 0.25
            if t < 1e-4:
                return np.array([q0, q1, q2])
        q0, q1, q2 = c0, c1, c2
        if decrement < 1e-10 * value:
            break
    return np.array([q0, q1, q2])


def pin(prob: StepProblem, j: int, psi: float, eps2: float) -> tuple[np.ndarray, float]:
    """Contact j held in place: the best rotation ψ (rad) about it, and how loaded that leaves j.

    Newton in ψ on the others' (smoothed) dissipation, from ``psi``: along the motions
    q(ψ) that keep j where it was, f(ψ) = cost(q(ψ)), f' = g·q', f'' = q'ᵀ·H·q' + g·q''.
    Returns the motion q and the load on j's friction: the force j must take to balance the
    others at q, as a fraction of the most its friction can give in that direction. A load
    ≤ 1 proves q is the step's optimum (the dissipation is convex and j's share of it is the
    support function of its friction set), so no further search is needed.
    """
    rx, ry = prob.relative[j]
    tx, ty = prob.old[j][0] - prob.centre[0], prob.old[j][1] - prob.centre[1]

    def along(angle: float) -> tuple[float, float, float, float, float]:
        """Cost, its first and second derivative in ψ, and the others' pull (x, y)."""
        c, s = math.cos(angle), math.sin(angle)
        value, (g0, g1, g2), (h00, h01, h02, h11, h12, h22) = prob.evaluate(
            tx - (c * rx - s * ry), ty - (s * rx + c * ry), angle, eps2, skip=j, derivatives=True)
        d0, d1 = s * rx + c * ry, s * ry - c * rx            # q'(ψ); q'₂ = 1
        first = g0 * d0 + g1 * d1 + g2
        second = (h00 * d0 * d0 + h11 * d1 * d1 + h22
                  + 2.0 * (h01 * d0 * d1 + h02 * d0 + h12 * d1)
                  + g0 * (c * rx - s * ry) + g1 * (s * rx + c * ry))   # g·q''(ψ)
        return value, first, second, g0, g1

    current = along(psi)
    step = 0.0
    for _ in range(PIN_ITERATIONS):
        value, first, second = current[:3]
        step = -first / second if second > 0.0 else -math.copysign(1e-3, first)
        while True:
            trial = along(psi + step)
            if trial[0] <= value or abs(step) < PIN_TOLERANCE_RAD:
                break
            step *= 0.25
        if trial[0] > value:
            break
        psi += step
        current = trial
        if abs(step) < PIN_TOLERANCE_RAD:
            break
    load = prob.load(j, (current[3], current[4]))
    cq, sq = math.cos(psi), math.sin(psi)
    return np.array([tx - (cq * rx - sq * ry), ty - (sq * rx + cq * ry), psi]), load


def solve_rigid_motion(relative: Points, centre: Sequence[float], old: Points,
                       axes: Points, contacts: Contacts, scale: float,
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
    prob = StepProblem(relative, centre, old, axes, contacts)
    pin_eps2 = (PIN_SMOOTHING * scale) ** 2
    zero = np.zeros(3)
    starts = [(prob.cost(zero), zero)]
    best, best_cost, tried = RigidMotion(zero, None), math.inf, -1
    if guess is not None:
        if guess.pinned is not None:
            tried = guess.pinned
            pinned_q, load = pin(prob, tried, float(guess.q[2]), pin_eps2)
            if load <= PIN_LOAD_MAX:
                return RigidMotion(pinned_q, tried)
            best, best_cost = RigidMotion(pinned_q, tried), prob.cost(pinned_q)
        starts.append((prob.cost(guess.q), np.asarray(guess.q, dtype=float)))
    _, q = min(starts, key=lambda item: item[0])
    for rel_eps in SMOOTHING_STAGES:
        q = newton(prob, q, (rel_eps * scale) ** 2, NEWTON_ITERATIONS)
    cost = prob.cost(q)
    if cost < best_cost:
        best, best_cost = RigidMotion(q, None), cost
    slip = prob.tip_slips(q)
    for j in sorted((i for i in range(len(slip)) if i != tried and slip[i] <= PIN_SLIP * scale),
                    key=slip.__getitem__)[:PIN_CANDIDATES]:
        pinned_q, load = pin(prob, j, float(q[2]), pin_eps2)
        if load <= PIN_LOAD_MAX:
            return RigidMotion(pinned_q, j)
        cost = prob.cost(pinned_q)
        if cost < best_cost:
            best, best_cost = RigidMotion(pinned_q, j), cost
    return best
