"""Khan et al., section 2.2: the four-bar of links 1–2–3 (eqs. 1–12) and its numerical inverse.

All quantities live in the *paper frame*, the frame in which the printed equations hold:

- (a, b) is the gripping scale tip of link 1, about which link 1 turns; (d, e) is the gripping
  tip of link 3, about which link 3 turns. Both are fixed ground pivots of the four-bar.
- φ is the direction of the crank r from (a, b) to the joint (h, k) between links 1 and 2
  (eq. 1); the coupler is link 2's centre member 2l; the rocker is r from (d, e) to the joint
  between links 2 and 3.
- Angles are counter-clockwise; the crank r makes 45° with its link's axis (the symmetric
  cross, r = √2·l for equal centre and transverse half-lengths; the constants 5π/4 in eq. 10
  and π/2 in eq. 11 assume it). In the start configuration (Table 1 row 1, a toggle
  position) φ = −π/4 and θ = +π/4, as the paper says ("appears to simply be π/4").

Reading the printed equations against that geometry fixes two details the text leaves open:

- eqs. 6 and 7 are used with the quadrant kept (atan2). Eq. 6 as printed (plain atan) is the
  same while k > e, which holds over the whole valid range; eq. 7 as printed would give
  ψ − π there (h < d throughout), and eq. 11 would then point link 3's crank the wrong way.
- ρ from eq. 3 is the interior angle at (h, k) (0 ≤ ρ ≤ π): the assembly branch in which the
  joint between links 2 and 3 lies clockwise of (d, e) as seen from (h, k), as in the start.

θ here is the paper's θ: the angle from link 2's centre member to the extension of link 1's
axis. The mapping to the joint angles of Table 1 (sign per grip side) lives in fourbar.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

from snake_msgs_py import contract
from snake_kinematics.errors import GeometryError, OutOfRangeError

QUARTER_PI = 0.25 * math.pi
# Eq. 12: |θ| ≤ π/4, the joint limit of the contract.
THETA_LIMIT_RAD = contract.JOINT_LIMIT_RAD
# Rounding slack on the acos arguments (values beyond it are a real domain error).
ACOS_SLACK = 1e-12


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _check_lengths(l: float, r: float) -> None:
    if not (math.isfinite(l) and l > 0.0 and math.isfinite(r) and r > 0.0):
        raise GeometryError(f'geometry l = {l!r}, r = {r!r}; expected finite lengths > 0')


def _acos(x: float, eq: str) -> float:
    if not math.isfinite(x) or abs(x) > 1.0 + ACOS_SLACK:
        raise OutOfRangeError(
            f'{eq}: acos argument {x!r} is outside [-1, 1]: the four-bar does not close for '
            'this crank angle (c longer than 2l + r or shorter than |2l - r|)')
    return math.acos(max(-1.0, min(1.0, x)))


@dataclass(frozen=True)
class Ground:
    """The two gripping tips of a four-bar in the paper frame: (a, b) of the crank link, (d, e) of the rocker link (m)."""

    a: float
    b: float
    d: float
    e: float


def start_ground(l: float, r: float, a: float = 0.0, b: float = 0.0) -> Ground:
    """The ground of the start configuration (Table 1 row 1): crank and coupler in line at φ = −π/4."""
    _check_lengths(l, r)
    phi0 = -QUARTER_PI
    # Toggle: (a, b), (h, k) and the 2–3 joint on one line; link 3 parallel to link 1, so its
    # rocker r points at φ0 − π/2 from (d, e).
    jx = a + (r + 2.0 * l) * math.cos(phi0)
    jy = b + (r + 2.0 * l) * math.sin(phi0)
    return Ground(a=a, b=b, d=jx - r * math.cos(phi0 - 0.5 * math.pi),
                  e=jy - r * math.sin(phi0 - 0.5 * math.pi))


def crank_point(phi: float, r: float, ground: Ground) -> tuple[float, float]:
    """Eq. 1: the joint (h, k) of links 1 and 2 (m) for crank angle φ (rad)."""
    return (r * math.cos(phi) + ground.a, r * math.sin(phi) + ground.b)


def diagonal(h: float, k: float, ground: Ground) -> float:
    """Eq. 2: c, the distance (m) from (d, e) to (h, k)."""
    return math.hypot(h - ground.d, k - ground.e)


def rho(c: float, l: float, r: float) -> float:
    """Eq. 3: ρ (rad), the angle at (h, k) between c and link 2's member 2l."""
    return _acos((4 * l * l + c * c - r * r) / (4 * l * c), 'eq. 3 (rho)')


def gamma(c: float, l: float, r: float) -> float:
    """Eq. 4: γ (rad), the angle at the 2–3 joint between 2l and link 3's r."""
    return _acos((4 * l * l + r * r - c * c) / (4 * l * r), 'eq. 4 (gamma)')


def lam(c: float, l: float, r: float) -> float:
    """Eq. 5: λ (rad), the angle at (d, e) between link 3's r and c."""
    return _acos((r * r + c * c - 4 * l * l) / (2 * r * c), 'eq. 5 (lambda)')


def xi(h: float, k: float, ground: Ground) -> float:
    """Eq. 6: ξ (rad), the direction of c from (d, e) to (h, k) measured from the y axis (atan2)."""
    return math.atan2(h - ground.d, k - ground.e)


def psi(h: float, k: float, ground: Ground) -> float:
    """Eq. 7: ψ (rad), the direction of c from (d, e) to (h, k) measured from the x axis (atan2)."""
    return math.atan2(k - ground.e, h - ground.d)


@dataclass(frozen=True)
class FourBarState:
    """Every quantity of eqs. 1–11 for one crank angle φ (lengths m, angles rad)."""

    phi: float
    h: float
    k: float
    c: float
    rho: float
    gamma: float
    lam: float
    xi: float
    psi: float
    theta: float
    phi2: float

    @property
    def theta_next(self) -> float:
        """The 2–3 joint angle in the paper's sense, θ' = φ − θ − φ2 (rad, not printed in the paper)."""
        return _wrap(self.phi - self.theta - self.phi2)


def solve(phi: float, l: float, r: float, ground: Ground) -> FourBarState:
    """Eqs. 1–11 for crank angle φ (rad): (h, k), c, ρ, γ, λ, ξ, ψ, θ (eq. 10) and φ2 (eq. 11)."""
    _check_lengths(l, r)
    if not math.isfinite(phi):
        raise OutOfRangeError(f'crank angle φ = {phi!r}; expected a finite angle in rad')
    h, k = crank_point(phi, r, ground)
    c = diagonal(h, k, ground)
    if c <= 0.0:
        raise OutOfRangeError(f'φ = {phi!r} rad puts (h, k) on (d, e): c = 0, eqs. 3 and 5 undefined')
    rho_ = rho(c, l, r)
    gamma_ = gamma(c, l, r)
    lam_ = lam(c, l, r)
    xi_ = xi(h, k, ground)
    psi_ = psi(h, k, ground)
    theta = _wrap(phi + rho_ + xi_ - 5.0 * QUARTER_PI)       # eq. 10
    phi2 = _wrap(lam_ + psi_ + 0.5 * math.pi)               # eq. 11
    return FourBarState(phi=phi, h=h, k=k, c=c, rho=rho_, gamma=gamma_, lam=lam_, xi=xi_,
                        psi=psi_, theta=theta, phi2=phi2)


def theta_of_phi(phi: float, l: float, r: float, ground: Ground, *, check_limit: bool = True) -> float:
    """Eq. 10: the joint angle θ (rad) for crank angle φ (rad); eq. 12 enforced unless told not to."""
    theta = solve(phi, l, r, ground).theta
    if check_limit and abs(theta) > THETA_LIMIT_RAD + 1e-12:
        raise OutOfRangeError(
            f'φ = {phi:.6f} rad gives θ = {math.degrees(theta):.3f}°, outside eq. 12 (|θ| ≤ {contract.JOINT_LIMIT_DEG:g}°)')
    return theta


@dataclass(frozen=True)
class PhiRange:
    """The crank interval (rad) over which θ runs monotonically through eq. 12's range, and why it ends."""

    phi_at_min_theta: float
    phi_at_max_theta: float
    theta_min: float
    theta_max: float
    min_end: str
    max_end: str


def _safe_theta(phi: float, l: float, r: float, ground: Ground) -> float | None:
    try:
        return solve(phi, l, r, ground).theta
    except OutOfRangeError:
        return None


@lru_cache(maxsize=64)
def valid_range(l: float, r: float, ground: Ground, phi_start: float = -QUARTER_PI,
                step: float = math.radians(0.25)) -> PhiRange:
    """Walk φ both ways from ``phi_start`` while θ stays monotone, closable and within eq. 12."""
    theta0 = _safe_theta(phi_start, l, r, ground)
    if theta0 is None:
        raise OutOfRangeError(f'the four-bar does not close at the start φ = {phi_start!r} rad')
    probe = _safe_theta(phi_start - step, l, r, ground)
    probe_up = _safe_theta(phi_start + step, l, r, ground)
    if probe is not None:
        slope = _wrap(theta0 - probe)
    elif probe_up is not None:
        slope = _wrap(probe_up - theta0)
    else:
        raise OutOfRangeError(f'the four-bar locks at φ = {phi_start!r} rad')
    sign = 1.0 if slope > 0 else -1.0        # dθ/dφ sign on this branch

    def walk(direction: float, target: float) -> tuple[float, float, str]:
        phi, theta = phi_start, theta0
        for _ in range(int(2 * math.pi / step)):
            if (theta - target) * (1 if target > 0 else -1) >= 0:
                return _bisect_theta(phi - direction * step, phi, target, l, r, ground), target, 'eq. 12'
            nxt_phi = phi + direction * step
            nxt = _safe_theta(nxt_phi, l, r, ground)
            if nxt is None:
                return _bisect_edge(phi, nxt_phi, l, r, ground)
            if _wrap(nxt - theta) * direction * sign <= 0:
                return phi, theta, 'θ(φ) stops being monotone'
            phi, theta = nxt_phi, nxt
        raise OutOfRangeError('θ(φ) never reaches the joint limit on this branch')

    lo_phi, lo_theta, lo_end = walk(-sign, -THETA_LIMIT_RAD)
    hi_phi, hi_theta, hi_end = walk(sign, THETA_LIMIT_RAD)
    return PhiRange(lo_phi, hi_phi, lo_theta, hi_theta, lo_end, hi_end)


def _bisect_theta(phi_a: float, phi_b: float, target: float, l: float, r: float,
                  ground: Ground) -> float:
    fa = solve(phi_a, l, r, ground).theta - target if _safe_theta(phi_a, l, r, ground) is not None else None
    if fa is None:
        return phi_b
    for _ in range(200):
        mid = 0.5 * (phi_a + phi_b)
        fm = solve(mid, l, r, ground).theta - target
        if (fm > 0) == (fa > 0):
            phi_a, fa = mid, fm
        else:
            phi_b = mid
        if abs(phi_b - phi_a) < 1e-15:
            break
    return 0.5 * (phi_a + phi_b)


def _bisect_edge(phi_ok: float, phi_bad: float, l: float, r: float,
                 ground: Ground) -> tuple[float, float, str]:
    for _ in range(200):
        mid = 0.5 * (phi_ok + phi_bad)
        if _safe_theta(mid, l, r, ground) is None:
            phi_bad = mid
        else:
            phi_ok = mid
        if abs(phi_bad - phi_ok) < 1e-15:
            break
    return phi_ok, solve(phi_ok, l, r, ground).theta, 'toggle position (the four-bar locks)'


def phi_of_theta(theta: float, l: float, r: float, ground: Ground,
                 phi_start: float = -QUARTER_PI, tol: float = 1e-13) -> float:
    """The numerical inverse of eq. 10, θ → φ (rad), on the branch through ``phi_start``.

    The paper's "forward kinematics … not readily apparent": θ(φ) is monotone on the valid
    range, so a bracketed Newton iteration (bisection as the fall-back) converges to ~1e-13.
    Raises OutOfRangeError outside eq. 12 or beyond a toggle position.
    """
    if not math.isfinite(theta):
        raise OutOfRangeError(f'θ = {theta!r}; expected a finite angle in rad')
    if abs(theta) > THETA_LIMIT_RAD + 1e-12:
        raise OutOfRangeError(f'θ = {math.degrees(theta):.3f}° is outside eq. 12 (|θ| ≤ {contract.JOINT_LIMIT_DEG:g}°)')
    rng = valid_range(l, r, ground, phi_start)
    if theta < rng.theta_min - 1e-12 or theta > rng.theta_max + 1e-12:
        edge = rng.min_end if theta < rng.theta_min else rng.max_end
        raise OutOfRangeError(
            f'θ = {math.degrees(theta):.3f}° is outside the reachable range '
            f'[{math.degrees(rng.theta_min):.3f}°, {math.degrees(rng.theta_max):.3f}°] '
            f'of this four-bar ({edge})')
    lo, hi = sorted((rng.phi_at_min_theta, rng.phi_at_max_theta))
    f_lo = solve(lo, l, r, ground).theta - theta
    if abs(f_lo) < tol:
        return lo
    phi = 0.5 * (lo + hi)
    for _ in range(200):
        f = solve(phi, l, r, ground).theta - theta
        if abs(f) < tol:
            return phi
        if (f > 0) == (f_lo > 0):
            lo, f_lo = phi, f
        else:
            hi = phi
        if hi - lo < 1e-15:
            return phi
        # Newton on a one-sided difference taken towards the bracket's interior; near a
        # toggle θ(φ) steepens like a square root, so fall back to bisection when the step
        # leaves the bracket or the probe does not close.
        step = 1e-8 * (1.0 if hi - phi > phi - lo else -1.0)
        probe_theta = _safe_theta(phi + step, l, r, ground)
        nxt = 0.5 * (lo + hi)
        if probe_theta is not None:
            slope = (probe_theta - (f + theta)) / step
            if slope != 0.0 and lo < phi - f / slope < hi:
                nxt = phi - f / slope
        phi = nxt
    return phi
