"""A course in the world model: a corridor that bends, and a pure-pursuit follower that steers a gait through it (no rclpy).

The corridor is the band of half-width W/2 about a centreline: a straight entry along +x
from the origin, an arc turning by ``bend_rad`` (+ = left) with radius ``bend_radius_m``
(0 = a sharp corner), and a straight exit. Both straights run on to infinity, so the walls
are everywhere W/2 from the centreline. The clearance of a body point is W/2 minus its
distance to the centreline (exact for such a band; at a sharp corner it rounds the outer
wall, the tighter case).

The follower acts at row boundaries, where the planner changes its rows. Its pose estimate
uses only the modelled body: the centroid of the link centres and the principal axis of
the link centres (pointing to the head), corrected by how far both sit, at that row, off
the path of the middle of the band the outline sweeps (calibrate, measured once per
steering point from a steady cycle): so pure pursuit keeps that band, not the centroid,
on the corridor's centreline. Pure pursuit turns that
into a curvature; the caller's steering map into the rows to play. Every solve step, every
extremity of the body outline (body.outline_points) is checked against the walls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from snake_kinematics import body
from snake_kinematics.errors import GeometryError
from snake_kinematics.friction import Friction
from snake_kinematics.steering import STEP_RAD, motion_between, new_model, play_rows

# Rows for a commanded curvature (1/m, + = left): the whole steered cycle, in degrees.
RowsForCurvature = Callable[[float], Sequence[Sequence[float]]]


@dataclass(frozen=True)
class Corridor:
    """A corridor of width_m about a centreline: entry straight, arc (+ = left), exit straight; lengths in m."""

    width_m: float
    entry_m: float
    bend_rad: float
    bend_radius_m: float
    exit_m: float

    def __post_init__(self) -> None:
        for name in ('width_m', 'entry_m', 'bend_radius_m', 'exit_m'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise GeometryError(f'corridor {name} = {value!r}; expected a finite length ≥ 0 m')
        if self.width_m <= 0.0:
            raise GeometryError(f'corridor width {self.width_m!r} m; expected > 0')
        if not (math.isfinite(self.bend_rad) and abs(self.bend_rad) < math.pi):
            raise GeometryError(f'corridor bend {self.bend_rad!r} rad; expected |bend| < π')

    @property
    def length_m(self) -> float:
        """Length (m) of the centreline from the origin to the end of the exit straight."""
        return self.entry_m + abs(self.bend_rad) * self.bend_radius_m + self.exit_m

    def _arc(self) -> tuple[np.ndarray, float, float]:
        """Centre of the arc (m), the start angle of its radius (rad), and the turn's sign."""
        sign = 1.0 if self.bend_rad >= 0.0 else -1.0
        centre = np.array([self.entry_m, sign * self.bend_radius_m])
        return centre, -sign * math.pi / 2.0, sign

    def point_at(self, s_m: float) -> tuple[float, float, float]:
        """Centreline point (x m, y m) and heading (rad) at arc length s_m (any s: the straights run on)."""
        if s_m <= self.entry_m:
            return s_m, 0.0, 0.0
        centre, start, sign = self._arc()
        arc = abs(self.bend_rad) * self.bend_radius_m
        if s_m <= self.entry_m + arc and arc > 0.0:
            a = start + sign * (s_m - self.entry_m) / self.bend_radius_m
            return (float(centre[0] + self.bend_radius_m * math.cos(a)),
                    float(centre[1] + self.bend_radius_m * math.sin(a)), sign * (s_m - self.entry_m)
                    / self.bend_radius_m)
        ex, ey, _ = self._arc_end()
        rest = s_m - self.entry_m - arc
        return ex + rest * math.cos(self.bend_rad), ey + rest * math.sin(self.bend_rad), self.bend_rad

    def _arc_end(self) -> tuple[float, float, float]:
        centre, start, sign = self._arc()
        a = start + self.bend_rad
        return (float(centre[0] + self.bend_radius_m * math.cos(a)),
                float(centre[1] + self.bend_radius_m * math.sin(a)), self.bend_rad)

    def locate(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance (m) of points (..., 2) to the centreline, and the arc length (m) of their nearest point."""
        p = np.asarray(points, dtype=float)
        x, y = p[..., 0], p[..., 1]
        # Entry straight, running back to −∞.
        d1 = np.where(x <= self.entry_m, np.abs(y), np.hypot(x - self.entry_m, y))
        s1 = np.minimum(x, self.entry_m)
        # Exit straight from the arc's end, running on to +∞.
        ex, ey, h = self._arc_end()
        u = np.array([math.cos(h), math.sin(h)])
        along = (x - ex) * u[0] + (y - ey) * u[1]
        across = -(x - ex) * u[1] + (y - ey) * u[0]
        arc = abs(self.bend_rad) * self.bend_radius_m
        d3 = np.where(along >= 0.0, np.abs(across), np.hypot(x - ex, y - ey))
        s3 = self.entry_m + arc + np.maximum(along, 0.0)
        dist, s = d1, s1
        pick = d3 < dist
        dist, s = np.where(pick, d3, dist), np.where(pick, s3, s)
        if arc > 0.0:
            centre, start, sign = self._arc()
            ang = np.arctan2(y - centre[1], x - centre[0])
            # Angle travelled along the arc from its start, in the turn's direction.
            t = np.mod(sign * (ang - start), 2.0 * math.pi)
            inside = t <= abs(self.bend_rad)
            d2 = np.where(inside, np.abs(np.hypot(x - centre[0], y - centre[1]) - self.bend_radius_m),
                          np.inf)
            s2 = self.entry_m + t * self.bend_radius_m
            pick = d2 < dist
            dist, s = np.where(pick, d2, dist), np.where(pick, s2, s)
        return dist, s

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance (m) from each point (..., 2) to the nearer wall; negative outside the corridor."""
        return self.width_m / 2.0 - self.locate(points)[0]

    def walls(self, spacing_m: float, before_m: float, after_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Left and right wall (k, 2) in m, sampled every spacing_m from s = −before_m to length + after_m."""
        s = np.arange(-before_m, self.length_m + after_m + spacing_m / 2.0, spacing_m)
        pts = np.array([self.point_at(float(v)) for v in s])
        n = np.stack([-np.sin(pts[:, 2]), np.cos(pts[:, 2])], axis=-1)
        half = self.width_m / 2.0
        return pts[:, :2] + half * n, pts[:, :2] - half * n


def body_frame(poses: np.ndarray) -> tuple[np.ndarray, float]:
    """Centroid (m) of the link centres and the heading (rad) of their principal axis, towards the head."""
    centres = np.asarray(poses, dtype=float)[:, :2]
    c = centres.mean(axis=0)
    d = centres - c
    cov = d.T @ d
    w, v = np.linalg.eigh(cov)
    axis = v[:, int(np.argmax(w))]
    if axis @ (centres[0] - centres[-1]) < 0.0:
        axis = -axis
    return c, math.atan2(axis[1], axis[0])


@dataclass(frozen=True)
class RowCalibration:
    """Where the body frame sits off the path of its swept band's middle at each row boundary.

    ``lateral_m[k]`` (+ = left) and ``heading_rad[k]`` are the offsets of the body frame at
    the start of the move into row k + 1 (row index k, 0-based) from that path, for one
    steered cycle played in steady state; ``curvature_per_m`` is the cycle's.
    """

    curvature_per_m: float
    lateral_m: tuple[float, ...]
    heading_rad: tuple[float, ...]


def calibrate(rows_deg: Sequence[Sequence[float]], geometry: body.CrossGeometry = body.CrossGeometry(),
              friction: Friction = Friction(), step_rad: float = STEP_RAD) -> RowCalibration:
    """Offsets of the body frame from the band-middle path at every row, from one steady cycle of rows_deg.

    The path is the circle (or, without turn, the line) along the middle of the band the
    outline sweeps in the cycle: what the walls see, where a follower should keep the
    corridor's centreline.
    """
    rows = np.radians(np.asarray(rows_deg, dtype=float))
    cycle = np.concatenate([rows[1:], rows[:1]], axis=0)
    model = new_model(rows.shape[1], geometry, friction, step_rad)
    model.reset(rows[0])
    play_rows(model, cycle)
    before = model.current.poses.copy()
    at_rows, track = [before], []
    for target in cycle:
        track += play_rows(model, target[None, :], record=True)
        at_rows.append(model.current.poses.copy())
    after = model.current.poses
    motion = motion_between(before, after, np.array(track), geometry)
    outline = body.outline_points(np.array(track), geometry).reshape(-1, 2)
    lateral, heading = [], []
    turn = motion.turn_rad
    if abs(motion.curvature_per_m) * motion.chord_m > 1e-6:
        c, s = math.cos(turn), math.sin(turn)
        rot = np.array([[c, -s], [s, c]])
        centre = np.linalg.solve(np.eye(2) - rot, after[0, :2] - rot @ before[0, :2])
        radial = np.linalg.norm(outline - centre, axis=1)
        middle = 0.5 * (radial.max() + radial.min())
        sign = math.copysign(1.0, turn)
        for poses in at_rows[:-1]:
            cf, h = body_frame(poses)
            d = cf - centre
            # Travel is counter-clockwise about the centre for a left turn.
            tangent = math.atan2(d[1], d[0]) + sign * math.pi / 2.0
            lateral.append(float(sign * (middle - np.hypot(*d))))
            heading.append(float(body.wrap_angle(h - tangent)))
    else:
        direction = before[0, 2] + motion.heading_offset_rad
        n = np.array([-math.sin(direction), math.cos(direction)])
        across = outline @ n
        middle = 0.5 * (across.max() + across.min())
        for poses in at_rows[:-1]:
            cf, h = body_frame(poses)
            lateral.append(float(cf @ n - middle))
            heading.append(float(body.wrap_angle(h - direction)))
    return RowCalibration(motion.curvature_per_m, tuple(lateral), tuple(heading))


class PoseEstimator:
    """The band-middle path's pose from the body at a row boundary, for the curvature being played.

    Holds calibrations at several curvatures (calibrate) and interpolates their offsets
    linearly in curvature.
    """

    def __init__(self, calibrations: Sequence[RowCalibration]) -> None:
        if not calibrations:
            raise GeometryError('no row calibrations; expected at least one')
        ordered = sorted(calibrations, key=lambda c: c.curvature_per_m)
        self.curvatures = np.array([c.curvature_per_m for c in ordered])
        self.lateral = np.array([c.lateral_m for c in ordered])
        self.heading = np.array([c.heading_rad for c in ordered])

    def offsets(self, row: int, curvature_per_m: float) -> tuple[float, float]:
        """Lateral (m, + = left) and heading (rad) offset of the body frame at row index ``row``."""
        lat = float(np.interp(curvature_per_m, self.curvatures, self.lateral[:, row]))
        head = float(np.interp(curvature_per_m, self.curvatures, self.heading[:, row]))
        return lat, head

    def estimate(self, row: int, poses: np.ndarray, curvature_per_m: float) -> tuple[np.ndarray, float]:
        """Position (m) and heading (rad) of the band-middle path at the body's place."""
        lat, head = self.offsets(row, curvature_per_m)
        c, h = body_frame(poses)
        heading = h - head
        n = np.array([-math.sin(heading), math.cos(heading)])
        return c - lat * n, heading


@dataclass
class CourseRun:
    """The outcome of one run: clearance (m), where it was smallest (centreline s and the outline point, m), progress."""

    min_clearance_m: float
    min_clearance_s_m: float
    min_clearance_xy_m: tuple[float, float]
    reached_end: bool
    cycles: float
    rows_played: int
    clamped_rows: int
    snapshots: list[np.ndarray] = field(default_factory=list)     # link poses (n+1, 3)
    estimates: list[tuple[float, float, float]] = field(default_factory=list)
    curvatures: list[float] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """True when the body reached the end without any outline point touching a wall."""
        return self.reached_end and self.min_clearance_m > 0.0


def pure_pursuit_curvature(position: np.ndarray, heading: float, goal: Sequence[float]) -> float:
    """Curvature (1/m, + = left) of the arc from position with heading (rad) through goal (m)."""
    dx, dy = goal[0] - position[0], goal[1] - position[1]
    dist = math.hypot(dx, dy)
    if dist <= 0.0:
        return 0.0
    alpha = math.atan2(dy, dx) - heading
    return 2.0 * math.sin(alpha) / dist


def run_course(corridor: Corridor, base_rows_deg: Sequence[Sequence[float]],
               rows_for_curvature: RowsForCurvature, lookahead_m: float,
               estimator: PoseEstimator | None = None,
               curvature_range_per_m: tuple[float, float] = (-math.inf, math.inf),
               geometry: body.CrossGeometry = body.CrossGeometry(), friction: Friction = Friction(),
               max_cycles: int = 40, snapshot_every_rows: int = 1,
               step_rad: float = STEP_RAD) -> CourseRun:
    """Steer a gait through the corridor by pure pursuit at every row boundary; measure the clearance.

    ``estimator`` turns the body into a pose (default: calibrated on the straight gait
    alone). The body starts in base_rows_deg[0] with its estimate on the centreline at
    s = 0, heading along the corridor; the run ends when the estimate passes the end of the
    exit straight (or after max_cycles).
    """
    if not (math.isfinite(lookahead_m) and lookahead_m > 0.0):
        raise GeometryError(f'lookahead {lookahead_m!r} m; expected a finite length > 0 m')
    base = np.asarray(base_rows_deg, dtype=float)
    count = base.shape[0]
    if estimator is None:
        estimator = PoseEstimator([calibrate(base.tolist(), geometry, friction, step_rad)])
    # Place the body so that its estimate is at the corridor's start, heading +x.
    local = body.link_poses(np.radians(base[0]), geometry.l)
    pos, heading = estimator.estimate(0, local, 0.0)
    c, s = math.cos(-heading), math.sin(-heading)
    rot = np.array([[c, -s], [s, c]])
    origin = rot @ (local[0, :2] - pos)
    model = new_model(base.shape[1], geometry, friction, step_rad)
    model.reset(np.radians(base[0]), (float(origin[0]), float(origin[1]), float(local[0, 2] - heading)))
    run = CourseRun(min_clearance_m=math.inf, min_clearance_s_m=0.0, min_clearance_xy_m=(0.0, 0.0),
                    reached_end=False, cycles=0.0,
                    rows_played=0, clamped_rows=0)
    lo, hi = curvature_range_per_m
    row = 0
    kappa = 0.0
    for _ in range(max_cycles * count):
        # The rows that brought the body here were steered for kappa (clamped to the map).
        pos, heading = estimator.estimate(row, model.current.poses, min(max(kappa, lo), hi))
        s_now = float(corridor.locate(pos)[1])
        run.estimates.append((float(pos[0]), float(pos[1]), heading))
        if s_now >= corridor.length_m:
            run.reached_end = True
            break
        goal = corridor.point_at(s_now + lookahead_m)
        kappa = pure_pursuit_curvature(pos, heading, goal)
        if not lo <= kappa <= hi:
            run.clamped_rows += 1
        rows = np.asarray(rows_for_curvature(kappa), dtype=float)
        run.curvatures.append(kappa)
        row = (row + 1) % count
        track = play_rows(model, np.radians(rows[row])[None, :], record=True)
        outline = body.outline_points(np.array(track), geometry)
        clear = corridor.clearance(outline)
        k = int(np.argmin(clear))
        if clear.flat[k] < run.min_clearance_m:
            run.min_clearance_m = float(clear.flat[k])
            point = outline.reshape(-1, 2)[k]
            run.min_clearance_s_m = float(corridor.locate(point)[1])
            run.min_clearance_xy_m = (float(point[0]), float(point[1]))
        run.rows_played += 1
        if run.rows_played % snapshot_every_rows == 0:
            run.snapshots.append(model.current.poses.copy())
    run.cycles = run.rows_played / count
    return run
