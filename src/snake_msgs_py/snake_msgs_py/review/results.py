"""What the review computes about one run: moves, cycles, body path, streams (no rclpy).

The definitions are in ``snake_msgs_py.review.analysis``, which fills these from a bag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from snake_msgs_py import contract
from snake_msgs_py.review.arrival import ARRIVAL_METHOD, Arrival

TRACE_POINTS = 20_000
LATE_S = 0.1
LOST_GAP_FACTOR = 1.8


class Trace:
    """A time series decimated as it grows: at most ``limit`` rows kept, evenly thinned (s, values)."""

    def __init__(self, width: int, limit: int = TRACE_POINTS) -> None:
        self.width = width
        self.limit = max(2, limit)
        self.stride = 1
        self._seen = 0
        self._t: list[float] = []
        self._rows: list[Sequence[float]] = []

    def add(self, t: float, row: Sequence[float]) -> None:
        """Offer one sample; every stride-th is kept, the stride doubling when full."""
        if self._seen % self.stride == 0:
            if len(self._t) >= self.limit:
                self._t, self._rows = self._t[::2], self._rows[::2]
                self.stride *= 2
            if self._seen % self.stride == 0:
                self._t.append(t)
                self._rows.append(row)
        self._seen += 1

    @property
    def t(self) -> np.ndarray:
        """Kept times (s)."""
        return np.asarray(self._t, dtype=float)

    @property
    def values(self) -> np.ndarray:
        """Kept rows (samples × width), NaN where a row was shorter."""
        out = np.full((len(self._rows), self.width), np.nan)
        for k, row in enumerate(self._rows):
            n = min(len(row), self.width)
            out[k, :n] = row[:n]
        return out


@dataclass
class JointSeries:
    """Joint vectors over time: t (s), position/velocity (rad, rad/s; NaN if absent) per joint."""

    topic: str
    names: list[str]
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray

    @property
    def count(self) -> int:
        """Number of rows."""
        return len(self.t)


@dataclass
class Move:
    """One joint_targets row: start time (s), target (rad), speeds (rad/s), moving joints, arrivals."""

    index: int
    t: float
    target: np.ndarray
    speed: np.ndarray
    moving: list[int]
    arrivals: list[Arrival] = field(default_factory=list)
    tracking_error_rad: list[float] = field(default_factory=list)
    # When the board acted on the move's first frame (s; NaN without servo_config), and the
    # joints whose samples left the board's ramp (timed from the samples instead).
    board_t: float = math.nan
    flagged: list[str] = field(default_factory=list)

    @property
    def method(self) -> str:
        """How the move's arrivals were timed: 'board ramp', 'samples' or 'mixed'."""
        kinds = {'board ramp' if a.method.startswith('board ramp') else 'samples'
                 for a in self.arrivals}
        return kinds.pop() if len(kinds) == 1 else ('mixed' if kinds else 'none')

    @property
    def arrival(self) -> list[float]:
        """Arrival time of each moving joint (s), NaN where it never arrived."""
        return [a.t for a in self.arrivals]

    @property
    def arrived(self) -> bool:
        """True when every moving joint reached its target before the next move."""
        return all(math.isfinite(a.t) for a in self.arrivals)

    @property
    def spread_s(self) -> float:
        """Time between the first and last moving joint arriving (s); NaN if one never did."""
        if not self.moving:
            return 0.0
        spread = contract.arrival_spread_s(self.arrival) if self.arrived else None
        return math.nan if spread is None else spread

    @property
    def spread_sigma_s(self) -> float:
        """1σ uncertainty of spread_s (s): the first and last arrivals' in quadrature."""
        if not self.moving or not self.arrived:
            return math.nan
        first = min(self.arrivals, key=lambda a: a.t)
        last = max(self.arrivals, key=lambda a: a.t)
        if first is last:
            return 0.0
        return math.hypot(first.sigma, last.sigma)

    @property
    def end_s(self) -> float:
        """When the last moving joint arrived (s); NaN if one never did or none moved."""
        if not self.moving or not self.arrived:
            return math.nan
        return float(max(self.arrival))


@dataclass
class Cycle:
    """One pass through the gait's rows, with the body's motion over it (m, rad, s)."""

    index: int
    start_s: float
    end_s: float
    rows: int
    complete: bool
    displacement_m: float = math.nan
    turn_rad: float = math.nan
    # False when the body poses do not span the cycle: its body figures stay NaN.
    body_covered: bool = True
    heading_rad: float = math.nan

    @property
    def duration_s(self) -> float:
        """End minus start (s)."""
        return self.end_s - self.start_s

    @property
    def speed_m_s(self) -> float:
        """Displacement over duration (m/s)."""
        return self.displacement_m / self.duration_s if self.duration_s > 0 else math.nan


@dataclass
class BodyPath:
    """Link positions over time (decimated for the figures): t (s), xy (samples × links × 2, m)."""

    topic: str
    t: np.ndarray
    xy: np.ndarray

    @property
    def centroid(self) -> np.ndarray:
        """Mean link position per sample (samples × 2, m)."""
        if self.xy.size == 0:
            return np.zeros((0, 2))
        mean: np.ndarray = np.nanmean(self.xy, axis=1)
        return mean


@dataclass
class Envelope:
    """Swept region across the direction of travel: along (m), lower/upper offsets (m)."""

    direction: np.ndarray
    normal: np.ndarray
    origin: np.ndarray
    along: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    @property
    def width_m(self) -> float:
        """Max minus min perpendicular offset of any link over the run (m)."""
        return float(np.nanmax(self.upper) - np.nanmin(self.lower)) if self.along.size else 0.0

    def outline_xy(self) -> np.ndarray:
        """The envelope as a closed polygon in the odom frame (points × 2, m)."""
        upper = self.origin + np.outer(self.along, self.direction) + np.outer(self.upper,
                                                                                self.normal)
        lower = self.origin + np.outer(self.along, self.direction) + np.outer(self.lower,
                                                                                self.normal)
        return np.vstack([upper, lower[::-1], upper[:1]])


def envelope(path: BodyPath, bins: int = 40) -> Envelope:
    """The swept envelope of all links, in bins along the overall direction of travel."""
    centroid = path.centroid
    valid = centroid[~np.isnan(centroid).any(axis=1)]
    origin = valid[0] if len(valid) else np.zeros(2)
    travel = valid[-1] - valid[0] if len(valid) > 1 else np.zeros(2)
    if np.linalg.norm(travel) < 1e-9:
        travel = np.array([1.0, 0.0])
    direction = travel / np.linalg.norm(travel)
    normal = np.array([-direction[1], direction[0]])
    points = path.xy.reshape(-1, 2)
    points = points[~np.isnan(points).any(axis=1)] - origin
    along = points @ direction
    across = points @ normal
    if along.size == 0:
        empty = np.array([])
        return Envelope(direction, normal, origin, empty, empty, empty)
    edges = np.linspace(along.min(), along.max() + 1e-12, bins + 1)
    which = np.clip(np.digitize(along, edges) - 1, 0, bins - 1)
    centres, lower, upper = [], [], []
    for b in range(bins):
        mask = which == b
        if mask.any():
            centres.append(0.5 * (edges[b] + edges[b + 1]))
            lower.append(across[mask].min())
            upper.append(across[mask].max())
    return Envelope(direction, normal, origin, np.array(centres), np.array(lower),
                    np.array(upper))


@dataclass
class StreamStats:
    """Arrival regularity of one topic: count, lost (from gaps) and late messages."""

    count: int = 0
    lost: int = 0
    late: int = 0
    first_s: float = math.nan
    last_s: float = math.nan
    _gaps: list[float] = field(default_factory=list)

    def add(self, t: float, delay_s: float) -> None:
        """One message at stamp t (s), received delay_s after its stamp."""
        if self.count:
            self._gaps.append(t - self.last_s)
            if len(self._gaps) >= 4096:
                self._fold()
        else:
            self.first_s = t
        self.last_s = t
        self.count += 1
        if delay_s > LATE_S:
            self.late += 1

    def _fold(self) -> None:
        # Gaps are judged against the nominal period so far; only their count is kept.
        if self.count > 1:
            period = (self.last_s - self.first_s) / (self.count - 1)
            if period > 0:
                self.lost += sum(int(round(g / period)) - 1 for g in self._gaps
                                 if g > LOST_GAP_FACTOR * period)
        self._gaps.clear()

    def finish(self) -> None:
        """Judge the remaining gaps."""
        self._fold()


@dataclass
class RunSummary:
    """Everything the report shows about one run."""

    bag: str
    duration_s: float
    topic_counts: dict[str, int]
    joint_names: list[str] = field(default_factory=list)
    targets: JointSeries | None = None
    states: JointSeries | None = None
    moves: list[Move] = field(default_factory=list)
    cycle_list: list[Cycle] = field(default_factory=list)
    path: BodyPath | None = None
    envelope: Envelope | None = None
    heading_rad: float = math.nan
    total_displacement_m: float = 0.0
    total_turn_rad: float = math.nan
    state_stats: StreamStats = field(default_factory=StreamStats)
    truncated: bool = False
    arrival_method: str = ARRIVAL_METHOD
    sample_times_from: str = 'joint_states stamps'
    # The servo driver's worst lateness of a timed frame (its /diagnostics): how far its
    # own timestamps can be trusted.
    driver_late_max_s: float = math.nan
    board: str = ''   # the board of the recorded configuration ('' without servo_config)

    @property
    def complete_cycle_list(self) -> list[Cycle]:
        """The cycles that ran to their end."""
        return [c for c in self.cycle_list if c.complete]

    @property
    def partial_cycle(self) -> Cycle | None:
        """The last cycle if the record cut it off, else None."""
        return next((c for c in self.cycle_list if not c.complete), None)

    @property
    def cycles(self) -> int:
        """Cycles started in the run."""
        return len(self.cycle_list)

    @property
    def complete_cycles(self) -> int:
        """Cycles that ran to their end."""
        return len(self.complete_cycle_list)

    @property
    def rows_per_cycle(self) -> int:
        """Rows of a complete cycle (0 if none completed)."""
        rows = [c.rows for c in self.complete_cycle_list]
        return int(np.median(rows)) if rows else 0

    @property
    def cycle_start_times(self) -> list[float]:
        """Start of each cycle (s)."""
        return [c.start_s for c in self.cycle_list]

    @property
    def cycle_times_s(self) -> list[float]:
        """Duration of each complete cycle (s)."""
        return [c.duration_s for c in self.complete_cycle_list]

    @property
    def displacement_per_cycle_m(self) -> list[float]:
        """Centroid displacement of each complete cycle (m)."""
        return [c.displacement_m for c in self.complete_cycle_list]

    @property
    def turn_per_cycle_rad(self) -> list[float]:
        """Turn of each complete cycle (rad, counter-clockwise positive)."""
        return [c.turn_rad for c in self.complete_cycle_list]

    @property
    def speed_per_cycle_m_s(self) -> list[float]:
        """Body speed of each complete cycle (m/s)."""
        return [c.speed_m_s for c in self.complete_cycle_list]

    @property
    def spreads_s(self) -> list[float]:
        """Arrival spread of every move where all moving joints arrived (s)."""
        return [m.spread_s for m in self.moves if m.arrived and m.moving]

    @property
    def board_latencies_s(self) -> list[float]:
        """Per move, joint_targets stamp to the board acting on its first frame (s): a
        starved driver shows here."""
        return [m.board_t - m.t for m in self.moves if math.isfinite(m.board_t)]

    @property
    def method_counts(self) -> dict[str, int]:
        """Moves with a spread per timing method ('board ramp', 'samples', 'mixed')."""
        counts: dict[str, int] = {}
        for m in self.moves:
            if m.arrived and m.moving:
                counts[m.method] = counts.get(m.method, 0) + 1
        return counts

    @property
    def spread_sigmas_s(self) -> list[float]:
        """Uncertainty (1σ) of each of spreads_s (s)."""
        return [m.spread_sigma_s for m in self.moves if m.arrived and m.moving]

    @property
    def missed_moves(self) -> int:
        """Moves where some moving joint never reached its target."""
        return sum(1 for m in self.moves if not m.arrived)

    @property
    def tracking_errors_rad(self) -> list[float]:
        """Per move and moving joint, the mean |measured - target| after arrival (rad)."""
        return [e for m in self.moves for e in m.tracking_error_rad if math.isfinite(e)]


def stats(values: Iterable[float]) -> tuple[float, float, float] | None:
    """(mean, min, max) of the finite values, None if there are none."""
    finite = [v for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return None
    return float(np.mean(finite)), float(np.min(finite)), float(np.max(finite))
