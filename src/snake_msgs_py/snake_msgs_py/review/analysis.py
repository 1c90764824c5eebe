"""The numbers of a recorded run, from a bag (no rclpy): joints, moves, cycles, body motion.

Topics are found by their last name component (``/snake/joint_states`` is ``joint_states``),
so a run recorded under any namespace is reviewed the same way. Times are seconds since the
first message of the bag; a message's time is its header stamp when it has one, else the
log (receive) time.

Definitions (the review issue):
- a *move* starts at each joint_targets message; its *arrival spread* is the time between
  the first and the last moving joint reaching within ARRIVAL_TOLERANCE_DEG of the new
  target, from joint_states (a joint moves when its target changes by more than the
  tolerance);
- a *cycle* is one pass through the gait's rows: a target equal to the first row starts one;
- *displacement per cycle* is how far the body's centroid (mean of the link positions in
  body_poses, else odom) travels between consecutive cycle starts;
- the *lateral envelope* is the width, across the overall direction of travel, of the region
  the links sweep (max minus min of their perpendicular offsets).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np

from snake_msgs_py.bag.reader import BagReader

ARRIVAL_TOLERANCE_DEG = 2.0
ROW_MATCH_TOLERANCE_DEG = 0.1
NS_PER_S = 1e9


def topic_for(reader: BagReader, name: str) -> str | None:
    """The bag's topic whose last name component(s) equal ``name`` (first in sort order)."""
    matches = sorted(t for t in reader.topics
                     if t == name or t.endswith('/' + name.lstrip('/')))
    return matches[0] if matches else None


def _stamp_s(msg: Any, log_time_ns: int, origin_ns: int) -> float:
    header = getattr(msg, 'header', None)
    stamp = getattr(header, 'stamp', None)
    if stamp is not None and (stamp.sec or stamp.nanosec):
        return (stamp.sec * NS_PER_S + stamp.nanosec - origin_ns) / NS_PER_S
    return (log_time_ns - origin_ns) / NS_PER_S


def _joint_order(name: str) -> tuple[int, str]:
    tail = name.rsplit('_', 1)[-1]
    return (int(tail), name) if tail.isdigit() else (1 << 30, name)


@dataclass
class JointSeries:
    """JointState messages as arrays: t (s), position/velocity (rad, NaN if absent), per joint."""

    topic: str
    names: list[str]
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray

    @property
    def count(self) -> int:
        """Number of messages."""
        return len(self.t)


def joint_series(reader: BagReader, topic: str | None, origin_ns: int) -> JointSeries | None:
    """All JointStates of a topic, columns in joint order (joint_1, joint_2, ...)."""
    if topic is None:
        return None
    rows = []
    names: list[str] = []
    for message, msg in reader.decoded([topic]):
        for name in msg.name:
            if name not in names:
                names.append(name)
        rows.append((_stamp_s(msg, message.log_time_ns, origin_ns), list(msg.name),
                     list(msg.position), list(msg.velocity)))
    names.sort(key=_joint_order)
    index = {n: i for i, n in enumerate(names)}
    t = np.array([r[0] for r in rows], dtype=float)
    position = np.full((len(rows), len(names)), np.nan)
    velocity = np.full((len(rows), len(names)), np.nan)
    for k, (_, row_names, pos, vel) in enumerate(rows):
        for j, name in enumerate(row_names):
            if j < len(pos):
                position[k, index[name]] = pos[j]
            if j < len(vel):
                velocity[k, index[name]] = vel[j]
    order = np.argsort(t, kind='stable')
    return JointSeries(topic, names, t[order], position[order], velocity[order])


@dataclass
class BodyPath:
    """Link positions over time from body_poses: t (s), xy (messages × links × 2, m)."""

    topic: str
    t: np.ndarray
    xy: np.ndarray

    @property
    def centroid(self) -> np.ndarray:
        """Mean link position per message (messages × 2, m)."""
        return np.nanmean(self.xy, axis=1)


def body_path(reader: BagReader, origin_ns: int) -> BodyPath | None:
    """Link positions from body_poses; else the single odom position as a one-link body."""
    topic = topic_for(reader, 'body_poses')
    samples = []
    if topic is not None:
        for message, msg in reader.decoded([topic]):
            samples.append((_stamp_s(msg, message.log_time_ns, origin_ns),
                            [(p.position.x, p.position.y) for p in msg.poses]))
    else:
        topic = topic_for(reader, 'odom')
        if topic is None:
            return None
        for message, msg in reader.decoded([topic]):
            p = msg.pose.pose.position
            samples.append((_stamp_s(msg, message.log_time_ns, origin_ns), [(p.x, p.y)]))
    if not samples:
        return None
    links = max(len(s[1]) for s in samples)
    xy = np.full((len(samples), links, 2), np.nan)
    for k, (_, points) in enumerate(samples):
        if points:
            xy[k, :len(points)] = points
    t = np.array([s[0] for s in samples])
    order = np.argsort(t, kind='stable')
    return BodyPath(topic, t[order], xy[order])


@dataclass
class Move:
    """One joint_targets row: start time (s), target (rad), moving joints, arrival times (s)."""

    index: int
    t: float
    target: np.ndarray
    moving: list[int]
    arrival: list[float]  # per moving joint, NaN if it never got within the tolerance

    @property
    def spread_s(self) -> float:
        """Time between the first and last moving joint arriving (s); NaN if one never did."""
        if not self.moving:
            return 0.0
        values = np.array(self.arrival)
        if np.isnan(values).any():
            return math.nan
        return float(values.max() - values.min())

    @property
    def arrived(self) -> bool:
        """True when every moving joint got within the tolerance before the next move."""
        return not np.isnan(np.array(self.arrival, dtype=float)).any()


def moves(targets: JointSeries, states: JointSeries | None,
          tolerance_deg: float = ARRIVAL_TOLERANCE_DEG) -> list[Move]:
    """The moves of the run with the arrival of each moving joint, from the measured states."""
    tolerance = math.radians(tolerance_deg)
    result = []
    state_index = {n: i for i, n in enumerate(states.names)} if states is not None else {}
    for k in range(targets.count):
        start = targets.t[k]
        end = targets.t[k + 1] if k + 1 < targets.count else math.inf
        target = targets.position[k]
        previous = targets.position[k - 1] if k > 0 else None
        moving = [j for j in range(len(targets.names))
                  if not np.isnan(target[j]) and (
                      previous is None or np.isnan(previous[j])
                      or abs(target[j] - previous[j]) > tolerance)]
        arrival = []
        if states is not None:  # the states inside [start, end), states.t being sorted
            lo = int(np.searchsorted(states.t, start, side='left'))
            hi = int(np.searchsorted(states.t, end, side='left'))
        for j in moving:
            column = state_index.get(targets.names[j])
            if states is None or column is None:
                arrival.append(math.nan)
                continue
            first, last = lo, hi
            close = np.abs(states.position[first:last, column] - target[j]) <= tolerance
            hits = np.flatnonzero(close)
            arrival.append(float(states.t[first + hits[0]]) if hits.size else math.nan)
        result.append(Move(k, float(start), target, moving, arrival))
    return result


def cycle_starts(targets: JointSeries,
                 tolerance_deg: float = ROW_MATCH_TOLERANCE_DEG) -> list[int]:
    """Indices of the targets equal to the first row (each starts a cycle)."""
    if targets.count == 0:
        return []
    first = targets.position[0]
    tolerance = math.radians(tolerance_deg)
    return [k for k in range(targets.count)
            if np.all(np.abs(targets.position[k] - first) <= tolerance)]


def _position_at(path: BodyPath, t: float) -> np.ndarray:
    centroid = path.centroid
    return np.array([np.interp(t, path.t, centroid[:, 0]), np.interp(t, path.t, centroid[:, 1])])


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
class RunSummary:
    """Everything the report shows about one run."""

    bag: str
    duration_s: float
    topic_counts: dict[str, int]
    joint_names: list[str] = field(default_factory=list)
    targets: JointSeries | None = None
    states: JointSeries | None = None
    moves: list[Move] = field(default_factory=list)
    cycle_start_times: list[float] = field(default_factory=list)
    rows_per_cycle: int = 0
    path: BodyPath | None = None
    envelope: Envelope | None = None
    displacement_per_cycle_m: list[float] = field(default_factory=list)

    @property
    def cycles(self) -> int:
        """Cycles started in the run."""
        return len(self.cycle_start_times)

    @property
    def complete_cycles(self) -> int:
        """Cycles followed by the start of another (so known to be complete)."""
        return max(0, len(self.cycle_start_times) - 1)

    @property
    def cycle_times_s(self) -> list[float]:
        """Time between consecutive cycle starts (s)."""
        return list(np.diff(self.cycle_start_times))

    @property
    def spreads_s(self) -> list[float]:
        """Arrival spread of every move where all moving joints arrived (s)."""
        return [m.spread_s for m in self.moves if m.arrived and m.moving]

    @property
    def missed_moves(self) -> int:
        """Moves where some moving joint never got within the tolerance."""
        return sum(1 for m in self.moves if not m.arrived)

    @property
    def total_displacement_m(self) -> float:
        """Straight-line centroid travel from the first to the last body pose (m)."""
        if self.path is None or len(self.path.t) < 2:
            return 0.0
        c = self.path.centroid
        return float(np.linalg.norm(c[-1] - c[0]))


def summarise(reader: BagReader) -> RunSummary:
    """Compute the run's numbers from a bag."""
    origin = reader.start_ns
    summary = RunSummary(bag=str(reader.bag_dir), duration_s=reader.duration_ns / NS_PER_S,
                         topic_counts={t.name: t.message_count for t in reader.topics.values()})
    summary.targets = joint_series(reader, topic_for(reader, 'joint_targets'), origin)
    summary.states = joint_series(reader, topic_for(reader, 'joint_states'), origin)
    named = summary.targets or summary.states
    summary.joint_names = list(named.names) if named else []
    if summary.targets is not None and summary.targets.count:
        summary.moves = moves(summary.targets, summary.states)
        starts = cycle_starts(summary.targets)
        summary.cycle_start_times = [float(summary.targets.t[k]) for k in starts]
        if len(starts) > 1:
            summary.rows_per_cycle = int(round(float(np.median(np.diff(starts)))))
        else:
            summary.rows_per_cycle = summary.targets.count
    summary.path = body_path(reader, origin)
    if summary.path is not None:
        summary.envelope = envelope(summary.path)
        if len(summary.cycle_start_times) > 1:
            points = [_position_at(summary.path, t) for t in summary.cycle_start_times]
            summary.displacement_per_cycle_m = [
                float(np.linalg.norm(b - a)) for a, b in zip(points, points[1:])]
    return summary


def stats(values: Iterable[float]) -> tuple[float, float, float] | None:
    """(mean, min, max) of the finite values, None if there are none."""
    finite = [v for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return None
    return float(np.mean(finite)), float(np.min(finite)), float(np.max(finite))
