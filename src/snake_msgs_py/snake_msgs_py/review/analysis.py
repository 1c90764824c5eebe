"""The numbers of a recorded run, from one pass over a bag (no rclpy): moves, cycles, motion.

Topics are found by their last name component (``/snake/joint_states`` is ``joint_states``),
so a run recorded under any namespace is reviewed the same way. Times are seconds since the
first message of the bag; a message's time is its header stamp when it has one, else the
log (receive) time.

Definitions (the review issue, #12):
- a *move* starts at each joint_targets message; a joint *moves* when its target changes by
  more than MOVING_TOLERANCE_DEG;
- a joint's *arrival* is estimated, not thresholded (``estimate_arrival``): servos run at a
  constant speed (the one their frame commands), so the samples on the way lie on a line.
  Each sample's time is when the board sampled it: the latest position request for that
  joint's channel (channel i = joint_i) in servo_commands whose reply could have come back
  before the joint_states stamp (at the baud rate the driver reports on /diagnostics).
  After the move's last frame (which may switch the speed), a Theil-Sen line through the
  last APPROACH_SAMPLES samples is intersected with the target (median of the samples'
  own estimates); uncertainty from their spread, the position resolution, and the
  difference from the estimate with the commanded speed (a starved driver's late stamps
  bend the line). One sample on the way: its distance over the commanded speed; none: the
  bracket's middle, uncertainty width/√12. Always kept between the last sample on the way
  and the first at the target;
- the *arrival spread* of a move is the time between its first and last moving joint arriving,
  uncertainty the two arrivals' combined in quadrature;
- a *cycle* is one pass through the gait's rows. The planner publishes the start pose (row 1),
  then per cycle rows 2..n+1, row n+1 being row 1 again: a cycle starts with the target that
  follows a first-row target, and ends where the next one starts, or, for the last, when the
  joints arrive at the closing first-row target. A cycle the record cuts off is *partial*;
- per cycle: *displacement* of the body's centroid (mean link position of body_poses, else
  odom), *turn* (change of link 0's heading: at cycle boundaries the body has the same shape,
  so this is the rotation of the whole body), *body speed* (displacement / duration) and the
  *path heading* (direction of the displacement);
- the run's *turn* and *path heading*: the same, from the first complete cycle's start to the
  last one's end (heading from the first to the last pose when no cycle completed);
- the *lateral envelope* is the width, across the overall direction of travel, of the region
  the links sweep (max minus min of their perpendicular offsets);
- *tracking error*: per moving joint, mean |measured - target| over the samples after its
  arrival until the next move;
- joint_states *lost*: samples missing from gaps longer than LOST_GAP_FACTOR nominal periods;
  *late*: received more than LATE_S after their stamp.

Memory is bounded: moves are resolved as the pass goes (only the samples of the moves still
open are held, at most MAX_SAMPLES_PER_MOVE each); the traces kept for the figures are
decimated to at most TRACE_POINTS points; per message only the body centroid and heading
(24 bytes) and per move its result are kept.
"""

from __future__ import annotations

import bisect
import math
from array import array
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np

from snake_msgs_py.bag.reader import BagReader
from snake_msgs_py.review.fast import review_decoder

MOVING_TOLERANCE_DEG = 2.0
ROW_MATCH_TOLERANCE_DEG = 0.1
# A sample this close to the target counts as there: above the servo's position resolution
# (0.09-0.2° per position value over Table 2) so the last step is not taken for arrival.
AT_TARGET_DEG = 0.3
# Samples on the way used for the speed fit: the last few before arrival.
APPROACH_SAMPLES = 12
MIN_FIT_SAMPLES = 3
# Position resolution assumed for the uncertainty (deg): one position value of Table 2.
POSITION_RESOLUTION_DEG = 0.2
MAX_SAMPLES_PER_MOVE = 20_000
TRACE_POINTS = 20_000
# A move is resolved when states this much newer than its end (s) have been seen.
MOVE_SETTLE_S = 1.0
LATE_S = 0.1
LOST_GAP_FACTOR = 1.8
NS_PER_S = 1e9
# SC16A position requests (SPEC §3): 0x40, 0x40|channel; the reply is 3 bytes.
REQUEST_MARKER = 0x40
REPLY_BYTES = 3
REPLY_MARGIN = 0.75
BITS_PER_BYTE = 10  # 8N1
DEFAULT_BAUD = 9600.0
REQUESTS_KEPT = 256
ARRIVAL_METHOD = (f'constant-speed fit: a line through the last {APPROACH_SAMPLES} samples'
                  ' on the way (sample times from the position requests in servo_commands),'
                  ' intersected with the target; one sample: its distance over the commanded'
                  ' speed; bracketed by the samples; bracket middle when none was on the way')


def topic_for(reader: BagReader, name: str) -> str | None:
    """The bag's topic whose last name component(s) equal ``name`` (first in sort order)."""
    matches = sorted(t for t in reader.topics
                     if t == name or t.endswith('/' + name.lstrip('/')))
    return matches[0] if matches else None


def _stamp_ns(msg: Any, log_time_ns: int) -> int:
    stamp = getattr(getattr(msg, 'header', None), 'stamp', None)
    if stamp is not None and (stamp.sec or stamp.nanosec):
        return stamp.sec * 1_000_000_000 + stamp.nanosec
    return log_time_ns


def _joint_order(name: str) -> tuple[int, str]:
    tail = name.rsplit('_', 1)[-1]
    return (int(tail), name) if tail.isdigit() else (1 << 30, name)


def _yaw(qz: float, qw: float) -> float:
    # Planar poses: the quaternion is a rotation about z only.
    return 2.0 * math.atan2(qz, qw)


def wrap(angle_rad: float) -> float:
    """An angle wrapped into [-π, π) (rad)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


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
class Arrival:
    """When a joint reached its target (s, NaN if it never did), its 1σ uncertainty (s), how."""

    t: float
    sigma: float
    method: str


def estimate_arrival(t: np.ndarray, position: np.ndarray, target: float, speed: float,
                     start: float | None = None, end: float = math.inf,
                     last_frame: float = -math.inf) -> Arrival:
    """Arrival time (s) of one joint at ``target`` (rad) from samples t (s), position (rad).

    ``speed`` is the commanded speed (rad/s; NaN or ≤ 0 if unknown: the slope is then fitted),
    ``start`` where the joint was when the move began, ``end`` when the next move began (the
    samples may go one past it, to close the bracket when none reached the target in time),
    ``last_frame`` when the last frame of the move (which may switch the speed) was sent.
    """
    at = math.radians(AT_TARGET_DEG)
    finite = np.isfinite(position)
    t, position = t[finite], position[finite]
    distance = np.abs(target - position)
    inside = t < end
    after = np.flatnonzero(~inside)
    # The first sample after the next move began still shows this target if the joint had
    # not left it yet (it leaves only once the next frame reaches it).
    counted = inside.copy()
    if after.size:
        counted[after[0]] = True
    there = np.flatnonzero((distance <= at) & counted)
    if there.size:
        first = int(there[0])
        if first == 0:
            # Already there at the first sample of the move: no information on when.
            return Arrival(float(t[0]), math.nan, 'there at the first sample')
        before = np.arange(first)
    else:
        before = np.flatnonzero(inside)
        if before.size == 0:
            return Arrival(math.nan, math.nan, 'no samples')
        first = -1
    moving = before
    if start is not None:
        moving = before[np.abs(position[before] - start) > at]  # left the start
    # At one speed from the last frame on: fit only the samples after it, when enough are.
    steady = moving[t[moving] > last_frame]
    if steady.size >= MIN_FIT_SAMPLES:
        moving = steady
    moving = moving[-APPROACH_SAMPLES:]
    resolution = math.radians(POSITION_RESOLUTION_DEG)
    estimate = sigma = math.nan
    method = ''
    usable_speed = math.isfinite(speed) and speed > 0.0
    rate = speed if usable_speed else 0.0  # rad/s, for the bracket's margin
    if moving.size >= MIN_FIT_SAMPLES:
        # The servo's actual speed is the slope of its samples on the way (its speed value
        # is quantised). Theil-Sen: a sample whose time is off (a late process) is outvoted.
        tm, pm = t[moving], position[moving]
        pairs = [(pm[b] - pm[a]) / (tm[b] - tm[a]) for a in range(tm.size)
                 for b in range(a + 1, tm.size) if tm[b] > tm[a]]
        slope = float(np.median(pairs)) if pairs else 0.0
        towards = math.copysign(1.0, target - pm[-1])
        if slope * towards > 1e-9:
            # Each sample's own arrival estimate along that slope; their median.
            each = tm + (target - pm) / slope
            estimate = float(np.median(each))
            mad = 1.4826 * float(np.median(np.abs(each - estimate)))
            floor = resolution / abs(slope) / math.sqrt(12.0)
            sigma = math.hypot(mad, floor) * math.sqrt(math.pi / 2.0 / each.size)
            if usable_speed:
                # Times distorted (a starved driver stamps late) bend the fitted slope away
                # from the commanded speed: the two estimates' difference joins the error.
                commanded = float(np.median(tm + np.abs(target - pm) / speed))
                sigma = math.hypot(sigma, commanded - estimate)
            rate = abs(slope)
            method = 'line fit'
    if not method and moving.size and usable_speed:
        estimates = t[moving] + distance[moving] / speed
        estimate = float(np.mean(estimates))
        sigma = resolution / speed / math.sqrt(12.0)
        method = 'speed fit'
    # The bracket: after the last sample on the way, and no later than the first sample
    # at the target (plus the time to cover the "at the target" margin at that speed).
    lo = float(t[before[-1]]) if before.size else float(t[0])
    if first >= 0:
        hi = float(t[first]) + (at / rate if rate > 0.0 else 0.0)
    elif after.size and math.isfinite(estimate):
        hi = float(t[after[0]])  # the move was cut by the next one: the next sample bounds it
        method += ', no sample at the target'
    else:
        return Arrival(math.nan, math.nan, 'not arrived')
    if math.isfinite(estimate) and lo <= estimate <= hi:
        return Arrival(estimate, sigma, method)
    if math.isfinite(estimate):
        if first < 0 and estimate > hi + (hi - lo):
            return Arrival(math.nan, math.nan, 'not arrived')
        # Outside the bracket the samples disagree with the model: trust the samples.
        clipped = min(max(estimate, lo), hi)
        return Arrival(clipped, max(sigma, abs(estimate - clipped)), method + ', clipped')
    lo = float(t[first - 1])
    return Arrival(0.5 * (lo + float(t[first])), (float(t[first]) - lo) / math.sqrt(12.0),
                   'bracket')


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
        if not self.arrived:
            return math.nan
        values = self.arrival
        return float(max(values) - min(values))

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
        return np.nanmean(self.xy, axis=1)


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


class _Analyser:
    """Consumes the run's messages in one pass and keeps only what the summary needs."""

    def __init__(self, origin_ns: int) -> None:
        self.origin_ns = origin_ns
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
        self.body_t = array('d')
        self.body_x = array('d')
        self.body_y = array('d')
        self.body_yaw = array('d')
        self.link_trace: Trace | None = None
        self.links = 0
        self.body_topic = ''
        self.requests: dict[int, list[float]] = {}
        self.frames: dict[int, deque] = {}
        self.byte_s = BITS_PER_BYTE / DEFAULT_BAUD
        self.sample_times_from = 'joint_states stamps'
        self.driver_late_max_s = math.nan

    def seconds(self, ns: int) -> float:
        return (ns - self.origin_ns) / NS_PER_S

    # -- inputs ---------------------------------------------------------------------------
    def on_target(self, t: float, names: Sequence[str], position: Sequence[float],
                  velocity: Sequence[float]) -> None:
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
        for opened in self.open:
            if opened.move.t <= t:
                opened.add(t, row)
        if t > self.newest_state_s:
            self.newest_state_s = t
        while self.open and self.open[0].end + MOVE_SETTLE_S < self.newest_state_s:
            self._resolve(self.open.pop(0))

    def on_command(self, t: float, data: bytes) -> None:
        """servo_commands bytes sent at t (s): note when each position request went out."""
        for i in range(len(data) - 1):
            # Only a request starts with 0x40 itself; frames start 0x40|channel (SPEC §3).
            if data[i] == REQUEST_MARKER and data[i + 1] & REQUEST_MARKER:
                channel = data[i + 1] & 0x3F
                sent = self.requests.setdefault(channel, [])
                bisect.insort(sent, t + (i + 2) * self.byte_s)
                if len(sent) > 2 * REQUESTS_KEPT:
                    del sent[:REQUESTS_KEPT]
                self.sample_times_from = 'servo_commands'
            elif data[i] & REQUEST_MARKER and data[i] != REQUEST_MARKER and (
                    i == 0 or data[i - 1] != REQUEST_MARKER):
                # A position+speed frame 0x40|channel, pos_hi, pos_lo, speed.
                frames = self.frames.setdefault(data[i] & 0x3F, deque(maxlen=REQUESTS_KEPT))
                frames.append(t + (i + 4) * self.byte_s)

    def on_baudrate(self, baud: float) -> None:
        """The serial line's rate (from the driver's /diagnostics)."""
        if baud > 0:
            self.byte_s = BITS_PER_BYTE / baud

    def sample_time(self, name: str, stamp: float) -> float:
        """When the board sampled joint ``name``'s position that a joint_states at stamp holds.

        The driver publishes a joint_states once every joint has answered; each position is
        the reply to that joint's latest request whose reply (request and reply bytes) can
        have come back by then. Without servo_commands, the stamp.
        """
        tail = name.rsplit('_', 1)[-1]
        sent = self.requests.get(int(tail)) if tail.isdigit() else None
        if not sent:
            return stamp
        # A request (stored as the time its last byte reached the board, when the board
        # samples) is answered REPLY_BYTES later; publish times lag the writes a little.
        latest = stamp - REPLY_MARGIN * REPLY_BYTES * self.byte_s
        k = bisect.bisect_right(sent, latest)
        return sent[k - 1] if k else stamp

    def on_body(self, topic: str, t: float, xy: Sequence[tuple[float, float]],
                yaw: float) -> None:
        self.body_topic = topic
        if not xy:
            return
        cx = sum(p[0] for p in xy) / len(xy)
        cy = sum(p[1] for p in xy) / len(xy)
        self.body_t.append(t)
        self.body_x.append(cx)
        self.body_y.append(cy)
        self.body_yaw.append(yaw)
        if self.link_trace is None or len(xy) > self.links:
            self.links = max(self.links, len(xy))
            if self.link_trace is None:
                self.link_trace = Trace(2 * self.links)
        self.link_trace.add(t, [v for p in xy for v in p])

    # -- resolution -----------------------------------------------------------------------
    def _resolve(self, opened: _OpenMove) -> None:
        move = opened.move
        t = np.asarray(opened.t, dtype=float)
        width = len(self.state_names)
        rows = np.full((len(opened.rows), width), np.nan)
        times = np.full((len(opened.rows), width), np.nan)
        # Sample times only now: servo_commands may be received (logged) after the
        # joint_states that used their replies, so the requests are looked up late.
        for k, row in enumerate(opened.rows):
            rows[k, :len(row)] = row
        for column, name in enumerate(self.state_names):
            times[:, column] = [self.sample_time(name, stamp) for stamp in opened.t]
        for j in move.moving:
            column = opened.columns[j] if j < len(opened.columns) else None
            if column is None or column >= width or t.size == 0:
                move.arrivals.append(Arrival(math.nan, math.nan, 'no joint_states'))
                move.tracking_error_rad.append(math.nan)
                continue
            start = None
            if opened.start_pos is not None and column < len(opened.start_pos) and \
                    np.isfinite(opened.start_pos[column]):
                start = float(opened.start_pos[column])
            tail = self.target_names[j].rsplit('_', 1)[-1]
            sent = [f for f in self.frames.get(int(tail), ()) if move.t <= f < opened.end] \
                if tail.isdigit() else []
            arrival = estimate_arrival(times[:, column], rows[:, column],
                                       float(move.target[j]), float(move.speed[j]), start,
                                       opened.end, max(sent, default=-math.inf))
            move.arrivals.append(arrival)
            settled = (t > arrival.t) & (t < opened.end)
            after = rows[settled, column] if math.isfinite(arrival.t) else np.array([])
            after = after[np.isfinite(after)]
            move.tracking_error_rad.append(
                float(np.mean(np.abs(after - move.target[j]))) if after.size else math.nan)

    def finish(self) -> None:
        while self.open:
            self._resolve(self.open.pop(0))
        self.stats.finish()

    # -- outputs --------------------------------------------------------------------------
    def joint_series(self, topic: str, targets: bool) -> JointSeries | None:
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

    def body_at(self, t: float) -> tuple[np.ndarray, float]:
        """Centroid (m) and link 0 heading (rad, unwrapped) at t, interpolated."""
        times = np.frombuffer(self.body_t)
        yaw = np.unwrap(np.frombuffer(self.body_yaw))
        point = np.array([np.interp(t, times, np.frombuffer(self.body_x)),
                          np.interp(t, times, np.frombuffer(self.body_y))])
        return point, float(np.interp(t, times, yaw))

    def cycles(self) -> list[Cycle]:
        rows = self.target_rows
        if not rows:
            return []
        tolerance = math.radians(ROW_MATCH_TOLERANCE_DEG)
        first = rows[0]
        is_first = [bool(np.all(np.abs(r - first) <= tolerance)) for r in rows]
        starts = [k for k in range(1, len(rows)) if is_first[k - 1] and not is_first[k]]
        end_of_record = max(self.newest_state_s,
                            self.body_t[-1] if len(self.body_t) else -math.inf)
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
        if len(self.body_t) >= 1:
            for cycle in result:
                a, yaw_a = self.body_at(cycle.start_s)
                b, yaw_b = self.body_at(cycle.end_s)
                cycle.displacement_m = float(np.linalg.norm(b - a))
                cycle.turn_rad = yaw_b - yaw_a
                cycle.heading_rad = (math.atan2(b[1] - a[1], b[0] - a[0])
                                     if cycle.displacement_m > 1e-9 else math.nan)
        return result

    def path(self) -> BodyPath | None:
        if self.link_trace is None:
            return None
        values = self.link_trace.values
        return BodyPath(self.body_topic, self.link_trace.t,
                        values.reshape(len(values), -1, 2))


def _positions(msg: Any) -> list[tuple[float, float]]:
    return [(p.position.x, p.position.y) for p in msg.poses]


def summarise(reader: BagReader) -> RunSummary:
    """Compute the run's numbers from a bag, reading it once."""
    origin = reader.start_ns
    summary = RunSummary(bag=str(reader.bag_dir), duration_s=reader.duration_ns / NS_PER_S,
                         topic_counts={t.name: t.message_count for t in reader.topics.values()},
                         truncated=reader.truncated)
    targets_topic = topic_for(reader, 'joint_targets')
    states_topic = topic_for(reader, 'joint_states')
    poses_topic = topic_for(reader, 'body_poses')
    odom_topic = None if poses_topic else topic_for(reader, 'odom')
    commands_topic = topic_for(reader, 'servo_commands')
    diagnostics_topic = topic_for(reader, 'diagnostics')
    wanted = [t for t in (targets_topic, states_topic, poses_topic, odom_topic, commands_topic,
                          diagnostics_topic) if t]
    analyser = _Analyser(origin)
    decoders = {topic: review_decoder(reader, topic) for topic in wanted}
    for message in reader.messages(wanted):
        msg = decoders[message.topic](message.data)
        if message.topic == commands_topic:
            analyser.on_command(analyser.seconds(message.publish_time_ns), bytes(msg.data))
            continue
        if message.topic == diagnostics_topic:
            for status in msg.status:
                for kv in status.values:
                    if 'servo' not in status.name or kv.key not in (
                            'baudrate', 'followup_late_max_ms'):
                        continue
                    try:
                        value = float(kv.value)
                    except ValueError:
                        continue
                    if kv.key == 'baudrate':
                        analyser.on_baudrate(value)
                    else:
                        late = analyser.driver_late_max_s
                        analyser.driver_late_max_s = (value / 1e3 if math.isnan(late)
                                                      else max(late, value / 1e3))
            continue
        stamp_ns = _stamp_ns(msg, message.log_time_ns)
        t = analyser.seconds(stamp_ns)
        if message.topic == states_topic:
            analyser.on_state(t, (message.log_time_ns - stamp_ns) / NS_PER_S, msg.name,
                              msg.position)
        elif message.topic == targets_topic:
            analyser.on_target(t, msg.name, msg.position, msg.velocity)
        elif message.topic == poses_topic:
            head = msg.poses[0].orientation if len(msg.poses) else None
            analyser.on_body(message.topic, t, _positions(msg),
                             _yaw(head.z, head.w) if head is not None else math.nan)
        else:
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            analyser.on_body(message.topic, t, [(p.x, p.y)], _yaw(q.z, q.w))
    analyser.finish()
    summary.targets = analyser.joint_series(targets_topic or '', True)
    summary.states = analyser.joint_series(states_topic or '', False)
    named = summary.targets or summary.states
    summary.joint_names = list(named.names) if named else []
    summary.moves = analyser.moves
    summary.sample_times_from = analyser.sample_times_from
    summary.driver_late_max_s = analyser.driver_late_max_s
    summary.state_stats = analyser.stats
    summary.cycle_list = analyser.cycles()
    summary.path = analyser.path()
    if summary.path is not None and len(analyser.body_t):
        summary.envelope = envelope(summary.path)
        a, _ = analyser.body_at(analyser.body_t[0])
        b, _ = analyser.body_at(analyser.body_t[-1])
        summary.total_displacement_m = float(np.linalg.norm(b - a))
        complete = summary.complete_cycle_list
        if complete:
            # Heading and turn between cycle boundaries, where the body has the same shape
            # (from the first pose to the last, the shape change would count as a turn).
            a, yaw_a = analyser.body_at(complete[0].start_s)
            b, yaw_b = analyser.body_at(complete[-1].end_s)
            summary.total_turn_rad = yaw_b - yaw_a
        if float(np.linalg.norm(b - a)) > 1e-9:
            summary.heading_rad = math.atan2(b[1] - a[1], b[0] - a[0])
    return summary


def stats(values: Iterable[float]) -> tuple[float, float, float] | None:
    """(mean, min, max) of the finite values, None if there are none."""
    finite = [v for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return None
    return float(np.mean(finite)), float(np.min(finite)), float(np.max(finite))
