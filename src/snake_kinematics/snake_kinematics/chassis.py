"""The body frame ``base_link``: the snake's virtual chassis, its twist and its drift (no rclpy).

Rollinson and Choset, "Virtual chassis for snake robots" (IROS 2011): a frame that moves with
the body as a whole, not with any one link. Origin at the centre of mass of the links (the
crosses are identical, so the mean of the link centres); x along the principal axis of the
link positions (the direction of their largest spread), pointing towards the head (link 1);
y = z × x (REP 103). In the plane the principal axis of the centred positions is the first
right singular vector of their SVD, which for two columns has the closed form
φ = ½·atan2(2·Sxy, Sxx − Syy) of their second moments, so a batch costs a few numpy calls.

Continuity. The principal axis is only defined up to sign, and jumps by 90° where the two
principal moments cross. A sign is kept consistent with the previous axis when one is given
(else it points from the tail to the head); where the moments are equal (no principal axis)
the previous axis is kept. Within the paper's joint limits (±45°, ±50° with the node's
margin) the five-link body never comes near that case: its anisotropy (λ1 − λ2)/(λ1 + λ2)
stays above 0.46 and the tail-to-head vector within 6° of the axis (tested), so the frame
neither swaps nor flips while the snake moves.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from snake_kinematics import body
from snake_kinematics.errors import GeometryError

# Below this anisotropy (λ1 − λ2)/(λ1 + λ2) the principal moments count as equal: the axis
# is then numerical noise and the previous one is kept.
DEGENERATE_ANISOTROPY = 1e-6
# Variance (m², rad²) of the components a planar model cannot observe (z, roll, pitch and
# their rates): large, so a filter ignores them, but not the zero that reads as certainty.
UNOBSERVED_VARIANCE = 1e6


def principal_axis(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centre (..., 2) in m, principal-axis angle (...,) in rad (mod π, in (−π/2, π/2]) and anisotropy (...,) of points (..., k, 2)."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim < 2 or pts.shape[-1] != 2 or pts.shape[-2] < 1:
        raise GeometryError(f'points of shape {pts.shape}; expected (..., k, 2) with k >= 1, in m')
    centre = pts.mean(axis=-2)
    d = pts - centre[..., None, :]
    sxx = np.mean(d[..., 0] * d[..., 0], axis=-1)
    syy = np.mean(d[..., 1] * d[..., 1], axis=-1)
    sxy = np.mean(d[..., 0] * d[..., 1], axis=-1)
    spread = sxx + syy
    split = np.hypot(sxx - syy, 2.0 * sxy)
    with np.errstate(invalid='ignore', divide='ignore'):
        anisotropy = np.where(spread > 0.0, split / spread, 0.0)
    return centre, 0.5 * np.arctan2(2.0 * sxy, sxx - syy), anisotropy


def chassis_poses(poses: np.ndarray, previous_yaw: float | np.ndarray | None = None) -> np.ndarray:
    """Virtual-chassis pose (x m, y m, yaw rad), shape (..., 3), of link poses (..., n + 1, 3).

    Without ``previous_yaw`` x points from the tail (last link) to the head (link 1); with it
    (the chassis yaw of the previous sample, shape (...,)) the sign keeps x within 90° of it
    and a degenerate body keeps it. Yaw is wrapped to [−π, π).
    """
    p = np.asarray(poses, dtype=float)
    if p.ndim < 2 or p.shape[-1] != 3:
        raise GeometryError(f'link poses of shape {p.shape}; expected (..., n + 1, 3)')
    if p.ndim == 2 and p.shape[0] <= _LOOP_MAX_LINKS and (previous_yaw is None or np.ndim(previous_yaw) == 0):
        one = None if previous_yaw is None else float(previous_yaw)
        return np.array(list(_chassis_loop(p.tolist(), one)))
    xy = p[..., :2]
    centre, phi, anisotropy = principal_axis(xy)
    if previous_yaw is None:
        reference = xy[..., 0, :] - xy[..., -1, :]
        # A body folded onto itself (or a single link) has no tail-to-head vector: link 1's
        # heading says where the head points.
        flat = np.hypot(reference[..., 0], reference[..., 1]) <= 1e-12 * (1.0 + np.abs(xy).max())
        head = p[..., 0, 2]
        reference = np.where(flat[..., None], np.stack([np.cos(head), np.sin(head)], axis=-1),
                             reference)
        fallback = np.arctan2(reference[..., 1], reference[..., 0])
    else:
        fallback = np.broadcast_to(np.asarray(previous_yaw, dtype=float), phi.shape)
        reference = np.stack([np.cos(fallback), np.sin(fallback)], axis=-1)
    yaw = np.where(anisotropy < DEGENERATE_ANISOTROPY, fallback, phi)
    along = np.cos(yaw) * reference[..., 0] + np.sin(yaw) * reference[..., 1]
    yaw = np.where(along < 0.0, yaw + math.pi, yaw)
    return np.concatenate([centre, np.asarray(body.wrap_angle(yaw))[..., None]], axis=-1)


# One body at a time, numpy's per-call overhead outweighs its speed for chains this short
# (as in body.py): the node's odom path builds the chassis with plain floats.
_LOOP_MAX_LINKS = 200


def _chassis_loop(poses: list[list[float]], previous_yaw: float | None) -> tuple[float, float, float]:
    """chassis_poses of one body (n + 1, 3) as lists, the same rules in plain Python."""
    n = len(poses)
    cx = sum(p[0] for p in poses) / n
    cy = sum(p[1] for p in poses) / n
    sxx = syy = sxy = 0.0
    for x, y, _ in poses:
        dx, dy = x - cx, y - cy
        sxx += dx * dx
        syy += dy * dy
        sxy += dx * dy
    sxx, syy, sxy = sxx / n, syy / n, sxy / n
    spread = sxx + syy
    anisotropy = math.hypot(sxx - syy, 2.0 * sxy) / spread if spread > 0.0 else 0.0
    phi = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    if previous_yaw is None:
        rx, ry = poses[0][0] - poses[-1][0], poses[0][1] - poses[-1][1]
        scale = 1.0 + max(abs(v) for p in poses for v in p[:2])
        if math.hypot(rx, ry) <= 1e-12 * scale:
            rx, ry = math.cos(poses[0][2]), math.sin(poses[0][2])
        fallback = math.atan2(ry, rx)
    else:
        fallback = float(previous_yaw)
        rx, ry = math.cos(fallback), math.sin(fallback)
    yaw = fallback if anisotropy < DEGENERATE_ANISOTROPY else phi
    if math.cos(yaw) * rx + math.sin(yaw) * ry < 0.0:
        yaw += math.pi
    return cx, cy, (yaw + math.pi) % (2.0 * math.pi) - math.pi


def chassis_sequence(poses: np.ndarray) -> np.ndarray:
    """Virtual-chassis poses (k, 3) of a time series of link poses (k, n + 1, 3), each sign kept from the one before."""
    p = np.asarray(poses, dtype=float)
    if p.ndim != 3:
        raise GeometryError(f'link poses of shape {p.shape}; expected (k, n + 1, 3)')
    out = np.empty((p.shape[0], 3))
    previous = None
    for k in range(p.shape[0]):
        out[k] = chassis_poses(p[k], previous)
        previous = out[k, 2]
    return out


class ChassisTracker:
    """The chassis of a stream of link poses: each sample's sign kept from the previous sample."""

    def __init__(self) -> None:
        self.yaw: float | None = None

    def reset(self) -> None:
        """Forget the previous axis (the next sample points x from tail to head again)."""
        self.yaw = None

    def update(self, poses: np.ndarray) -> tuple[float, float, float]:
        """Chassis pose (x m, y m, yaw rad) of one body's link poses (n + 1, 3)."""
        p = np.asarray(poses, dtype=float)
        if p.ndim != 2 or p.shape[-1] != 3:
            raise GeometryError(f'link poses of shape {p.shape}; expected (n + 1, 3)')
        x, y, yaw = _chassis_loop(p.tolist(), self.yaw)
        self.yaw = yaw
        return x, y, yaw


class TwistEstimator:
    """Body-frame twist (vx m/s, vy m/s, ω rad/s) of a pose stream, by finite difference over a window.

    The quasi-static model moves the body in small solved steps, so the difference between two
    neighbouring samples jumps between zero and a step. The twist is therefore the difference
    between the newest pose and the oldest one within ``window_s`` (at least the previous
    sample): the mean velocity over that window, a moving average of the per-sample finite
    differences. The translation is turned into the body frame at the mean heading of the
    window; 0 s gives the plain difference to the previous sample.
    """

    def __init__(self, window_s: float = 0.1) -> None:
        self.window_s = window_s
        self._samples: deque[tuple[float, float, float, float]] = deque()
        self._unwrapped = 0.0

    @property
    def window_s(self) -> float:
        """Averaging window in s."""
        return self._window_s

    @window_s.setter
    def window_s(self, value: float) -> None:
        if not (math.isfinite(value) and value >= 0.0):
            raise GeometryError(f'twist window = {value!r} s; expected a finite time >= 0 s')
        self._window_s = float(value)

    def reset(self) -> None:
        """Forget the history (the next sample gives a zero twist)."""
        self._samples.clear()

    def update(self, t_s: float, pose: tuple[float, float, float]) -> tuple[float, float, float]:
        """Add the pose (x m, y m, yaw rad) at time t_s; the body-frame twist over the window."""
        x, y, yaw = pose
        samples = self._samples
        if samples and t_s <= samples[-1][0]:
            # A stamp that does not advance (a repeated or older message) adds no information.
            if t_s < samples[-1][0]:
                samples.clear()
            else:
                samples.pop()
        if samples:
            self._unwrapped = samples[-1][3] + float(body.wrap_angle(yaw - samples[-1][3]))
        else:
            self._unwrapped = yaw
        samples.append((t_s, x, y, self._unwrapped))
        while len(samples) > 2 and t_s - samples[1][0] >= self._window_s:
            samples.popleft()
        if len(samples) < 2:
            return (0.0, 0.0, 0.0)
        t0, x0, y0, yaw0 = samples[0]
        dt = t_s - t0
        dyaw = self._unwrapped - yaw0
        mid = yaw0 + 0.5 * dyaw
        c, s = math.cos(mid), math.sin(mid)
        dx, dy = x - x0, y - y0
        return ((c * dx + s * dy) / dt, (-s * dx + c * dy) / dt, dyaw / dt)


@dataclass(frozen=True)
class DriftRates:
    """How fast the dead-reckoned pose grows uncertain, and how far off a modelled velocity is.

    Variances per metre travelled (x and y in m²/m, yaw in rad²/m) and per radian turned
    (yaw, rad²/rad); ``twist_relative_error`` is the standard deviation of a velocity as a
    fraction of it.
    """

    position_m2_per_m: float
    yaw_rad2_per_m: float
    yaw_rad2_per_rad: float = 0.0
    twist_relative_error: float = 0.0

    def __post_init__(self) -> None:
        for name in ('position_m2_per_m', 'yaw_rad2_per_m', 'yaw_rad2_per_rad',
                     'twist_relative_error'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise GeometryError(f'drift rate {name} = {value!r}; expected a finite value >= 0')


# Variance floors: the pose starts known (odom's origin is where the body started), up to
# rounding; a velocity at rest is known to about 3 mm/s and 0.003 rad/s (the model's
# solved steps, of 2° of joint motion, come a few per second).
POSE_FLOOR_VARIANCE = 1e-9
TWIST_FLOOR_VARIANCE = 1e-5


class DriftModel:
    """Covariances of a dead-reckoned odometry: variances that grow with the distance travelled and turned.

    Errors of the friction model (slip it does not predict, friction it gets wrong) add up
    along the way, taken as a random walk in distance: the variance of x and y grows by
    ``position_m2_per_m`` per metre the chassis travels, that of yaw by ``yaw_rad2_per_m``
    per metre and ``yaw_rad2_per_rad`` per radian it turns. Only the pose the model observes
    (x, y, yaw) gets them; z, roll and pitch get UNOBSERVED_VARIANCE. A velocity is off by
    ``twist_relative_error`` of itself (the same model error, seen over a short time), plus
    a floor.
    """

    def __init__(self, rates: DriftRates) -> None:
        self.rates = rates
        self.distance_m = 0.0
        self.turned_rad = 0.0
        self._last: tuple[float, float, float] | None = None

    def reset(self) -> None:
        """Start again from zero uncertainty at the next pose (a new origin)."""
        self.distance_m = self.turned_rad = 0.0
        self._last = None

    def update(self, pose: tuple[float, float, float]) -> None:
        """Add the path from the previous pose (x m, y m, yaw rad) to this one."""
        if self._last is not None:
            self.distance_m += math.hypot(pose[0] - self._last[0], pose[1] - self._last[1])
            self.turned_rad += abs(float(body.wrap_angle(pose[2] - self._last[2])))
        self._last = (float(pose[0]), float(pose[1]), float(pose[2]))

    def pose_covariance(self) -> tuple[float, ...]:
        """Row-major 6×6 covariance (x, y, z, roll, pitch, yaw), 36 values, in m² and rad²."""
        r = self.rates
        position = r.position_m2_per_m * self.distance_m
        yaw = r.yaw_rad2_per_m * self.distance_m + r.yaw_rad2_per_rad * self.turned_rad
        return _diagonal(position, position, yaw, POSE_FLOOR_VARIANCE)

    def twist_covariance(self, twist: tuple[float, float, float]) -> tuple[float, ...]:
        """Row-major 6×6 covariance (vx, vy, vz, ωx, ωy, ωz), 36 values, in m²/s² and rad²/s², of a body-frame twist."""
        e2 = self.rates.twist_relative_error ** 2
        speed2 = twist[0] * twist[0] + twist[1] * twist[1]
        return _diagonal(e2 * speed2, e2 * speed2, e2 * twist[2] * twist[2], TWIST_FLOOR_VARIANCE)


def _diagonal(x: float, y: float, yaw: float, floor: float) -> tuple[float, ...]:
    """A 6×6 diagonal covariance (row-major, 36 values) of the planar components, the others unobserved."""
    cov = [0.0] * 36
    cov[0], cov[7], cov[35] = x + floor, y + floor, yaw + floor
    cov[14] = cov[21] = cov[28] = UNOBSERVED_VARIANCE
    return tuple(cov)
