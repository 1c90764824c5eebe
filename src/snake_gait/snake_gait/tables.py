"""Gait tables in degrees and the synchronised moves derived from them (no rclpy).

The paper (Khan et al., section 2.3) gives the gait as joint angles per row (Table 1), the
row-to-row displacements (Table 4) and the joint speeds that make every joint of a move
arrive together (Table 5): the joint with the largest |Δθ| runs at the maximum speed, the
others at max·|Δθ|/max|Δθ|. Tables 4 and 5 are derived here by code from any table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

from snake_msgs_py.contract import JOINT_LIMIT_DEG, JOINT_SPEED_LIMIT_DEG_S

from snake_gait.errors import GaitTableError

# Table 1 of the paper, θ1..θ4 in degrees; row 7 repeats row 1 (one cycle = six moves).
KHAN_TABLE_1_DEG: tuple[tuple[float, ...], ...] = (
    (-45.0, 45.0, -45.0, 45.0),
    (-3.0, 19.0, -30.0, 38.0),
    (35.0, -25.0, 13.0, 3.0),
    (45.0, -45.0, 45.0, -45.0),
    (1.0, -17.0, 28.0, -37.0),
    (-36.0, 27.0, -16.0, 0.0),
    (-45.0, 45.0, -45.0, 45.0),
)

# Two rows closer than this (deg, every joint) are the same pose.
SAME_POSE_DEG = 1e-6

Row = tuple[float, ...]


def paper_round(value: float) -> int:
    """Round to the nearest integer, halves away from zero (how the paper's tables are printed)."""
    return int(math.copysign(math.floor(abs(value) + 0.5), value))


def displacement_deg(start_deg: Sequence[float], end_deg: Sequence[float]) -> Row:
    """Δθ of one move in degrees (end − start, joint by joint)."""
    if len(start_deg) != len(end_deg):
        raise GaitTableError(
            f'move from {len(start_deg)} to {len(end_deg)} joints; expected equal joint counts')
    return tuple(float(e) - float(s) for s, e in zip(start_deg, end_deg))


def displacement_table_deg(rows_deg: Sequence[Sequence[float]]) -> list[Row]:
    """Table 4: the displacement (deg) from each row to the next, len(rows) − 1 moves."""
    return [displacement_deg(a, b) for a, b in zip(rows_deg[:-1], rows_deg[1:])]


def move_time_s(delta_deg: Sequence[float], max_speed_deg_s: float,
                min_time_s: float = 0.0) -> float:
    """Time (s) of a synchronised move: max|Δθ| / max speed, or min_time_s if that is longer."""
    _check_speed(max_speed_deg_s)
    return max(max((abs(d) for d in delta_deg), default=0.0) / max_speed_deg_s, min_time_s)


def synchronised_speeds_deg_s(delta_deg: Sequence[float], max_speed_deg_s: float,
                              min_time_s: float = 0.0) -> Row:
    """Table 5 rule for one move: joint speeds (°/s, ≥ 0) so that every joint arrives together.

    The joint with the largest |Δθ| runs at max_speed_deg_s (unless min_time_s makes the move
    longer), the others at max·|Δθ|/max|Δθ|. A move of zero gives all zeros.
    """
    duration = move_time_s(delta_deg, max_speed_deg_s, min_time_s)
    if duration <= 0.0:
        return tuple(0.0 for _ in delta_deg)
    return tuple(abs(d) / duration for d in delta_deg)


def speed_table_deg_s(rows_deg: Sequence[Sequence[float]],
                      max_speed_deg_s: float = JOINT_SPEED_LIMIT_DEG_S) -> list[Row]:
    """Table 5: the synchronised speeds (°/s) of each move between consecutive rows."""
    return [synchronised_speeds_deg_s(d, max_speed_deg_s)
            for d in displacement_table_deg(rows_deg)]


def cycle_time_s(rows_deg: Sequence[Sequence[float]],
                 max_speed_deg_s: float = JOINT_SPEED_LIMIT_DEG_S) -> float:
    """Sum of the move times (s) over consecutive rows: Σ max|Δθ| / max speed."""
    return sum(move_time_s(d, max_speed_deg_s) for d in displacement_table_deg(rows_deg))


def _check_speed(max_speed_deg_s: float) -> None:
    if not (math.isfinite(max_speed_deg_s) and max_speed_deg_s > 0.0):
        raise GaitTableError(
            f'max speed {max_speed_deg_s} °/s; expected a finite speed > 0')


def _same_pose(a: Sequence[float], b: Sequence[float]) -> bool:
    return all(abs(x - y) <= SAME_POSE_DEG for x, y in zip(a, b))


@dataclass(frozen=True)
class GaitTable:
    """A validated gait: rows of joint angles (deg) stepped through cyclically.

    ``poses_deg`` are the distinct rows of one cycle; a closing row that repeats row 1 (as in
    the paper's Table 1) is dropped from them, and a table without one closes back to row 1.
    ``min_move_time_s`` (s, 0 = as fast as the speed limit allows) slows every move down to at
    least that duration, e.g. for a serpenoid sampled at a set frequency.
    """

    name: str
    poses_deg: tuple[Row, ...]
    source: str = ''
    min_move_time_s: float = 0.0

    @property
    def joint_count(self) -> int:
        """Number of joints of every row."""
        return len(self.poses_deg[0])

    @property
    def rows_per_cycle(self) -> int:
        """Moves (and published rows) per cycle."""
        return len(self.poses_deg)

    def closed_rows_deg(self) -> list[Row]:
        """The table as the paper prints it: the cycle's rows plus row 1 again at the end."""
        return list(self.poses_deg) + [self.poses_deg[0]]

    def pose_of_row(self, row: int) -> Row:
        """Pose (deg) of a 1-based row label; label rows_per_cycle + 1 is row 1 again."""
        if not 1 <= row <= self.rows_per_cycle + 1:
            raise GaitTableError(
                f'row {row} of gait {self.name!r}; expected 1..{self.rows_per_cycle + 1}')
        return self.poses_deg[(row - 1) % self.rows_per_cycle]

    def displacements_deg(self) -> list[Row]:
        """Table 4 of this gait: one displacement (deg) per move of a cycle."""
        return displacement_table_deg(self.closed_rows_deg())

    def speeds_deg_s(self, max_speed_deg_s: float = JOINT_SPEED_LIMIT_DEG_S) -> list[Row]:
        """Table 5 of this gait at max_speed_deg_s: synchronised speeds (°/s) per move."""
        return [synchronised_speeds_deg_s(d, max_speed_deg_s, self.min_move_time_s)
                for d in self.displacements_deg()]

    def cycle_time_s(self, max_speed_deg_s: float = JOINT_SPEED_LIMIT_DEG_S) -> float:
        """Ideal time (s) of one cycle at max_speed_deg_s (no serial time)."""
        return sum(move_time_s(d, max_speed_deg_s, self.min_move_time_s)
                   for d in self.displacements_deg())


def make_gait(name: str, rows_deg: Iterable[Sequence[float | str]], *, source: str = '',
              limit_deg: float = JOINT_LIMIT_DEG, min_move_time_s: float = 0.0,
              row_labels: Sequence[str] | None = None) -> GaitTable:
    """Validate rows (deg) and build a GaitTable; GaitTableError names the source, row and column.

    Rules: at least two rows, one joint count, finite angles within ±limit_deg, no row that
    repeats the row before it (a move of zero), at least two distinct poses. ``row_labels``
    (e.g. 'row 3 (line 5)') replace 'row <n>' in error messages.
    """
    where = source or name
    rows: list[Row] = []

    def label(r: int) -> str:
        return row_labels[r - 1] if row_labels and r - 1 < len(row_labels) else f'row {r}'

    for r, row in enumerate(rows_deg, start=1):
        if isinstance(row, (str, bytes)) or not isinstance(row, Iterable):
            raise GaitTableError(
                f'{where}: {label(r)} is {row!r}; expected a list of angles in degrees')
        values = []
        for c, value in enumerate(row, start=1):
            try:
                angle = float(value)
            except (TypeError, ValueError) as err:
                raise GaitTableError(
                    f'{where}: {label(r)}, column {c}: {value!r} is not a number;'
                    ' expected an angle in degrees') from err
            if isinstance(value, bool) or not math.isfinite(angle):
                raise GaitTableError(
                    f'{where}: {label(r)}, column {c}: {value!r}; expected a finite angle in'
                    ' degrees')
            if abs(angle) > limit_deg + 1e-9:
                raise GaitTableError(
                    f'{where}: {label(r)}, column {c}: {angle:g}° is outside the joint limit'
                    f' ±{limit_deg:g}°')
            values.append(angle)
        if not values:
            raise GaitTableError(f'{where}: {label(r)} is empty; expected one angle per joint')
        if rows and len(values) != len(rows[0]):
            raise GaitTableError(
                f'{where}: {label(r)} has {len(values)} joints, {label(1)} has {len(rows[0])};'
                ' expected one joint count')
        if rows and _same_pose(values, rows[-1]):
            raise GaitTableError(
                f'{where}: {label(r)} repeats {label(r - 1)} (a move of zero); expected a change')
        rows.append(tuple(values))
    if len(rows) < 2:
        raise GaitTableError(f'{where}: {len(rows)} row(s); expected at least two rows')
    poses = rows[:-1] if _same_pose(rows[-1], rows[0]) else rows
    if len(poses) < 2:
        raise GaitTableError(f'{where}: fewer than two distinct poses; expected a cycle of moves')
    if not (math.isfinite(min_move_time_s) and min_move_time_s >= 0.0):
        raise GaitTableError(
            f'{where}: min move time {min_move_time_s} s; expected a finite time ≥ 0')
    return GaitTable(name=name, poses_deg=tuple(poses), source=source,
                     min_move_time_s=float(min_move_time_s))


def khan_gait() -> GaitTable:
    """The paper's narrow-space gait (Table 1) as a GaitTable."""
    return make_gait('khan', KHAN_TABLE_1_DEG, source='built-in khan (Khan et al., Table 1)')
