"""Moves of a run from joint_targets and joint_states: arrivals, tracking error, cycles (no rclpy).

The definitions (move, moving joint, arrival, spread, cycle, tracking error) are in
``snake_msgs_py.review.analysis``, which feeds a MoveTracker in one pass over the bag.
Memory is bounded: a move is resolved once states MOVE_SETTLE_S newer than its end have been
seen, so only the samples of the moves still open are held (at most MAX_SAMPLES_PER_MOVE
each); the joint_states trace kept for the figures is decimated (results.Trace).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from snake_msgs_py.review.arrival import Arrival, estimate_arrival
from snake_msgs_py.review.results import Cycle, JointSeries, Move, StreamStats, Trace
from snake_msgs_py.review.ramps import RAMP_TOLERANCE_DEG, BoardRamps

MOVING_TOLERANCE_DEG = 2.0
ROW_MATCH_TOLERANCE_DEG = 0.1
MAX_SAMPLES_PER_MOVE = 20_000
# A move is resolved when states this much newer than its end (s) have been seen.
MOVE_SETTLE_S = 1.0


def _joint_order(name: str) -> tuple[int, str]:
    """joint_2 before joint_10: by the number the name ends with, then by name."""
    tail = name.rsplit('_', 1)[-1]
    return (int(tail) if tail.isdigit() else 1 << 30, name)


class _OpenMove:
    """A move whose samples are still arriving."""

    def __init__(self, move: Move, columns: list[int | None]) -> None:
        self.move = move
        self.columns = columns  # state column of each target joint
        self.end = math.inf
        self.t: list[float] = []
        self.rows: list[Sequence[float]] = []
        self.dropped = 0
        self.start_pos: np.ndarray | None = None

    def add(self, t: float, row: Sequence[float]) -> None:
        if t >= self.end:
            if self.t and self.t[-1] >= self.end:
                return  # one sample past the end closes the bracket; more are not needed
        if len(self.t) < MAX_SAMPLES_PER_MOVE:
            self.t.append(t)
            self.rows.append(row)
        else:
            self.dropped += 1


class MoveTracker:
    """Targets and measured joint angles in time order (s); moves resolved as they settle."""

    def __init__(self) -> None:
        self.target_names: list[str] = []
        self.state_names: list[str] = []
        self.state_index: dict[str, int] = {}
        self.target_t: list[float] = []
        self.target_rows: list[np.ndarray] = []
        self.target_speeds: list[np.ndarray] = []
        self.moves: list[Move] = []
        self.open: list[_OpenMove] = []
        self.state_trace: Trace | None = None
        self.last_state: np.ndarray | None = None
        self.newest_state_s = -math.inf
        self.stats = StreamStats()
        self.ramps = BoardRamps()

    # -- inputs ---------------------------------------------------------------------------
    def on_target(self, t: float, names: Sequence[str], position: Sequence[float],
                  velocity: Sequence[float]) -> None:
        """A joint_targets at t (s): targets (rad) and speeds (rad/s) per name; opens a move."""
        if not self.target_names:
            self.target_names = sorted(names, key=_joint_order)
        order = {n: i for i, n in enumerate(self.target_names)}
        target = np.full(len(self.target_names), np.nan)
        speed = np.full(len(self.target_names), np.nan)
        for j, name in enumerate(names):
            i = order.get(name)
            if i is None:
                continue
            if j < len(position):
                target[i] = position[j]
            if j < len(velocity):
                speed[i] = abs(velocity[j])
        previous = self.target_rows[-1] if self.target_rows else None
        tolerance = math.radians(MOVING_TOLERANCE_DEG)
        moving = [j for j in range(len(target)) if np.isfinite(target[j]) and (
            previous is None or not np.isfinite(previous[j])
            or abs(target[j] - previous[j]) > tolerance)]
        self.target_t.append(t)
        self.target_rows.append(target)
        self.target_speeds.append(speed)
        move = Move(len(self.moves), t, target, speed, moving)
        self.moves.append(move)
        if self.open:
            self.open[-1].end = t
        columns = [self.state_index.get(n) for n in self.target_names]
        opened = _OpenMove(move, columns)
        if self.last_state is not None:
            opened.start_pos = self.last_state
        self.open.append(opened)

    def on_state(self, t: float, delay_s: float, names: Sequence[str],
                 position: Sequence[float]) -> None:
        """A joint_states at t (s), received delay_s after its stamp: angles (rad) per name."""
        self.stats.add(t, delay_s)
        for name in names:
            if name not in self.state_index:
                self.state_index[name] = len(self.state_names)
                self.state_names.append(name)
                for opened in self.open:
                    opened.columns = [self.state_index.get(n) for n in self.target_names]
        row = [math.nan] * len(self.state_names)
        for j, name in enumerate(names):
            if j < len(position):
                row[self.state_index[name]] = position[j]
        if self.state_trace is None:
            # The figure's columns are the joints of the first message (our driver always
            # sends all of them); later extra joints still count for the moves.
            self.state_trace = Trace(max(len(row), 1))
        self.state_trace.add(t, row)
        self.last_state = np.asarray(row)
        self.ramps.on_state(names, position)
        for opened in self.open:
            if opened.move.t <= t:
                opened.add(t, row)
        if t > self.newest_state_s:
            self.newest_state_s = t
        while self.open and self.open[0].end + MOVE_SETTLE_S < self.newest_state_s:
            self._resolve(self.open.pop(0))

    # -- resolution -----------------------------------------------------------------------
    def _resolve(self, opened: _OpenMove) -> None:
        move = opened.move
        acted = [self.ramps.command_time(self.target_names[j], move.t, opened.end)
                 for j in move.moving]
        move.board_t = min((a for a in acted if math.isfinite(a)), default=math.nan)
        t = np.asarray(opened.t, dtype=float)
        width = len(self.state_names)
        rows = np.full((len(opened.rows), width), np.nan)
        times = np.full((len(opened.rows), width), np.nan)
        # Every position is at its message's stamp (the driver moves each report on to it).
        for k, row in enumerate(opened.rows):
            rows[k, :len(row)] = row
        times[:, :] = t[:, None]
        for j in move.moving:
            column = opened.columns[j] if j < len(opened.columns) else None
            if column is None or column >= width or t.size == 0:
                board, _ = self.ramps.arrival(self.target_names[j], move.t, opened.end,
                                              float(move.target[j]), np.array([]), np.array([]))
                move.arrivals.append(board if board is not None else
                                     Arrival(math.nan, math.nan, 'no joint_states'))
                move.tracking_error_rad.append(math.nan)
                continue
            start = None
            if opened.start_pos is not None and column < len(opened.start_pos) and \
                    np.isfinite(opened.start_pos[column]):
                start = float(opened.start_pos[column])
            name = self.target_names[j]
            board, deviation = self.ramps.arrival(name, move.t, opened.end, float(move.target[j]),
                                                  times[:, column], rows[:, column])
            if board is not None and not deviation > RAMP_TOLERANCE_DEG:
                arrival = board
            else:
                last_frame = max((r.t_command for r in self.ramps.ramps.get(name, ())
                                  if move.t <= r.t_command < opened.end), default=-math.inf)
                arrival = estimate_arrival(times[:, column], rows[:, column],
                                           float(move.target[j]), float(move.speed[j]), start,
                                           opened.end, last_frame)
                if board is not None:
                    # The servo left the ramp the board was told: the samples time it.
                    arrival.method = (f'samples ({name} off the board ramp by {deviation:.1f}°'
                                      f' > {RAMP_TOLERANCE_DEG:g}°): {arrival.method}')
                    move.flagged.append(name)
            move.arrivals.append(arrival)
            settled = (t > arrival.t) & (t < opened.end)
            after = rows[settled, column] if math.isfinite(arrival.t) else np.array([])
            after = after[np.isfinite(after)]
            move.tracking_error_rad.append(
                float(np.mean(np.abs(after - move.target[j]))) if after.size else math.nan)

    def finish(self) -> None:
        """Resolve the moves still open (the record ended)."""
        while self.open:
            self._resolve(self.open.pop(0))
        self.stats.finish()

    # -- outputs --------------------------------------------------------------------------
    def joint_series(self, topic: str, targets: bool) -> JointSeries | None:
        """The targets (or, targets False, the decimated measured angles) as a series."""
        if targets:
            if not self.target_t:
                return None
            rows = np.vstack(self.target_rows)
            return JointSeries(topic, list(self.target_names), np.asarray(self.target_t),
                               rows, np.vstack(self.target_speeds))
        if self.state_trace is None:
            return None
        values = self.state_trace.values
        order = sorted(range(len(self.state_names)), key=lambda i: _joint_order(
            self.state_names[i]))
        return JointSeries(topic, [self.state_names[i] for i in order], self.state_trace.t,
                           values[:, order], np.full((len(values), len(order)), np.nan))

    def cycles(self, end_of_record: float) -> list[Cycle]:
        """The cycles through the gait's rows (a last one cut off ends at end_of_record, s)."""
        rows = self.target_rows
        if not rows:
            return []
        tolerance = math.radians(ROW_MATCH_TOLERANCE_DEG)
        first = rows[0]
        is_first = [bool(np.all(np.abs(r - first) <= tolerance)) for r in rows]
        starts = [k for k in range(1, len(rows)) if is_first[k - 1] and not is_first[k]]
        result = []
        for n, s in enumerate(starts):
            if n + 1 < len(starts):
                nxt = starts[n + 1]
                cycle = Cycle(n, self.target_t[s], self.target_t[nxt], nxt - s, True)
            else:
                closing = next((k for k in range(s + 1, len(rows)) if is_first[k]), None)
                end = self.moves[closing].end_s if closing is not None else math.nan
                if closing is not None and math.isfinite(end):
                    cycle = Cycle(n, self.target_t[s], end, closing - s + 1, True)
                else:
                    last = closing if closing is not None else len(rows) - 1
                    cycle = Cycle(n, self.target_t[s], float(end_of_record), last - s + 1,
                                  False)
            result.append(cycle)
        return result
