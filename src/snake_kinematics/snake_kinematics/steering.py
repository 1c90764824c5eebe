"""How a gait turns in the world model: one cycle of rows played quasi-statically (no rclpy).

A gait cycle played from the same starting shape moves the body by the same rigid motion
every cycle once the grips have settled (the model is invariant to where the body is). That
motion, repeated, carries every body point along a circle about its fixed point, so one
cycle is summed up by three numbers: the turn Δψ (rad, + = counter-clockwise, REP 103), the
arc length the centroid of the link centres travels (m), and their ratio, the curvature
(1/m). Rows are played as the planner plays them: each move a straight line in joint space
(every joint arriving together), in steps of the model's max_step_rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from snake_kinematics import body
from snake_kinematics.errors import GeometryError
from snake_kinematics.friction import Friction
from snake_kinematics.world import WorldModel

# Cycles played before the measured one: the first cycle starts with nothing gripping.
WARMUP_CYCLES = 1
# Joint step of the quasi-static solve (rad): gait_claim.py's setting.
STEP_RAD = math.radians(0.5)


@dataclass(frozen=True)
class CycleMotion:
    """One gait cycle in the world model: turn (rad, + = CCW), centroid arc and chord (m), curvature (1/m).

    The reference point is the cycle-averaged centroid of the link centres (motion_between).
    ``heading_offset_rad`` is the direction of its chord relative to link 1's heading at the
    start of the cycle. ``swept_width_m`` is how wide a band the whole body outline
    (body.outline_points) sweeps during the cycle: radially about the turn's centre, or
    across the chord when the cycle does not turn; a corridor of the same curvature must be
    at least that wide. ``band_offset_m`` is where the middle of that band lies relative
    to the reference point's path, + = left of travel: a follower that keeps the band in a
    corridor steers the reference point that far to the right of the corridor's middle.
    """

    turn_rad: float
    advance_m: float
    chord_m: float
    curvature_per_m: float
    heading_offset_rad: float
    swept_width_m: float
    band_offset_m: float = 0.0

    @property
    def turning_radius_m(self) -> float:
        """Radius (m) of the circle the centroid follows; inf when straight."""
        return math.inf if self.curvature_per_m == 0.0 else 1.0 / abs(self.curvature_per_m)


def arc_of_motion(chord_m: float, turn_rad: float) -> float:
    """Arc length (m) of the circle through two points a chord apart, turning turn_rad between them."""
    half = abs(turn_rad) / 2.0
    if half < 1e-9:
        return chord_m
    return chord_m * half / math.sin(half)


def play_rows(model: WorldModel, rows_rad: np.ndarray, record: bool = False) -> list[np.ndarray]:
    """Move the model through rows (k, n) rad in turn, each a straight line in joint space.

    Returns the link poses (n+1, 3) after every solve step when ``record``, else an empty list.
    """
    poses: list[np.ndarray] = []
    step = model.max_step_rad
    for target in rows_rad:
        start = model.current.theta.copy()
        largest = float(np.max(np.abs(target - start)))
        count = max(1, int(math.ceil(largest / step - 1e-9)))
        for k in range(1, count + 1):
            model.update(start + (target - start) * (k / count))
            if record:
                poses.append(model.current.poses.copy())
    return poses


def _check_rows(rows_deg: Sequence[Sequence[float]]) -> np.ndarray:
    rows = np.asarray(rows_deg, dtype=float)
    if rows.ndim != 2 or rows.shape[0] < 2 or rows.shape[1] < 1 or not np.all(np.isfinite(rows)):
        raise GeometryError(
            f'gait rows of shape {rows.shape}; expected at least two rows of finite angles in deg')
    return rows


def new_model(joint_count: int, geometry: body.CrossGeometry = body.CrossGeometry(),
              friction: Friction = Friction(), step_rad: float = STEP_RAD) -> WorldModel:
    """A WorldModel set up the way the steering measurements use it."""
    return WorldModel(joint_count, geometry, friction, max_step_rad=step_rad)


def evaluate_cycle(rows_deg: Sequence[Sequence[float]],
                   geometry: body.CrossGeometry = body.CrossGeometry(),
                   friction: Friction = Friction(), warmup_cycles: int = WARMUP_CYCLES,
                   step_rad: float = STEP_RAD) -> CycleMotion:
    """Play a gait cycle (rows in deg, the cycle closing back to row 1) and measure the last one.

    The body starts at rows_deg[0]; ``warmup_cycles`` cycles are played first so the grips
    are in their steady pattern, then one cycle is measured.
    """
    rows = np.radians(_check_rows(rows_deg))
    if warmup_cycles < 0:
        raise GeometryError(f'warmup_cycles = {warmup_cycles}; expected ≥ 0')
    cycle = np.concatenate([rows[1:], rows[:1]], axis=0)
    model = new_model(rows.shape[1], geometry, friction, step_rad)
    model.reset(rows[0])
    for _ in range(warmup_cycles):
        play_rows(model, cycle)
    before = model.current.poses.copy()
    track = play_rows(model, cycle, record=True)
    after = model.current.poses.copy()
    return motion_between(before, after, np.array(track), geometry)


def motion_between(before: np.ndarray, after: np.ndarray, track: np.ndarray,
                   geometry: body.CrossGeometry = body.CrossGeometry()) -> CycleMotion:
    """The cycle's motion from link poses at its start and end (same shape) and the poses during it (k, n+1, 3).

    The reference point is the centroid of the link centres averaged over the cycle (every
    solve step weighted alike, which for synchronised moves is proportional to time): it
    moves by the cycle's rigid motion like any body point, and unlike the centroid at one
    row it does not depend on which row the cycle starts at, so a mirrored gait measures
    the mirrored value.
    """
    turn = float(body.wrap_angle(after[0, 2] - before[0, 2]))
    track = np.asarray(track, dtype=float)
    if track.ndim != 3 or len(track) == 0:
        raise GeometryError(f'cycle track of shape {track.shape}; expected (k, links, 3) with k ≥ 1')
    c0 = track[..., :2].mean(axis=(0, 1))
    c, s = math.cos(turn), math.sin(turn)
    rot = np.array([[c, -s], [s, c]])
    c1 = rot @ (c0 - before[0, :2]) + after[0, :2]
    chord_vec = c1 - c0
    chord = float(np.hypot(*chord_vec))
    arc = arc_of_motion(chord, turn)
    curvature = turn / arc if arc > 0.0 else 0.0
    direction = math.atan2(chord_vec[1], chord_vec[0]) if chord > 0.0 else float(before[0, 2])
    offset = float(body.wrap_angle(direction - before[0, 2]))
    outline = body.outline_points(track, geometry).reshape(-1, 2)
    if abs(curvature) * chord > 1e-6:
        # The rigid motion's fixed point: the centre every body point circles about.
        centre = np.linalg.solve(np.eye(2) - rot, after[0, :2] - rot @ before[0, :2])
        radial = np.linalg.norm(outline - centre, axis=1)
        middle = 0.5 * (radial.max() + radial.min())
        band = math.copysign(1.0, turn) * (float(np.hypot(*(c0 - centre))) - middle)
    else:
        normal = np.array([-math.sin(direction), math.cos(direction)])
        radial = outline @ normal
        band = 0.5 * (radial.max() + radial.min()) - float(c0 @ normal)
    return CycleMotion(turn_rad=turn, advance_m=arc, chord_m=chord, curvature_per_m=curvature,
                       heading_offset_rad=offset,
                       swept_width_m=float(radial.max() - radial.min()), band_offset_m=band)
