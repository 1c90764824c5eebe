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

import math
from array import array
from typing import Any, Sequence

import numpy as np

from snake_msgs_py.bag.reader import BagReader
from snake_msgs_py.review.arrival import Arrival, estimate_arrival
from snake_msgs_py.review.fast import review_decoder
from snake_msgs_py.review.results import (BodyPath, Cycle, JointSeries, Move, RunSummary,
                                          StreamStats, Trace, envelope)
from snake_msgs_py.review.serial_timing import SerialTiming, joint_channel

MOVING_TOLERANCE_DEG = 2.0
ROW_MATCH_TOLERANCE_DEG = 0.1
# A cycle's body figures need body poses within this of its start and end (s).
BODY_COVER_MARGIN_S = 0.2
MAX_SAMPLES_PER_MOVE = 20_000
# A move is resolved when states this much newer than its end (s) have been seen.
MOVE_SETTLE_S = 1.0
NS_PER_S = 1e9


def topic_for(reader: BagReader, name: str) -> str | None:
    """The bag's topic whose last name component(s) equal ``name`` (first in sort order)."""
    matches = sorted(t for t in reader.topics
                     if t == name or t.endswith('/' + name.lstrip('/')))
    return matches[0] if matches else None


def _stamp_ns(msg: Any, log_time_ns: int) -> int:
    stamp = getattr(getattr(msg, 'header', None), 'stamp', None)
    if stamp is not None and (stamp.sec or stamp.nanosec):
        return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return log_time_ns


def _joint_order(name: str) -> tuple[int, str]:
    channel = joint_channel(name)
    return (channel if channel is not None else 1 << 30, name)


def _yaw(qz: float, qw: float) -> float:
    # Planar poses: the quaternion is a rotation about z only.
    return 2.0 * math.atan2(qz, qw)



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
        self.serial = SerialTiming()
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

    def on_diagnostics(self, statuses: Sequence[Any]) -> None:
        """The servo driver's /diagnostics: its baud rate and its worst frame lateness."""
        for status in statuses:
            if 'servo' not in status.name:
                continue
            for kv in status.values:
                if kv.key not in ('baudrate', 'followup_late_max_ms'):
                    continue
                try:
                    value = float(kv.value)
                except ValueError:
                    continue
                if kv.key == 'baudrate':
                    self.serial.on_baudrate(value)
                else:
                    late = self.driver_late_max_s
                    self.driver_late_max_s = (value / 1e3 if math.isnan(late)
                                              else max(late, value / 1e3))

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
        for k, name in enumerate(self.state_names):
            times[:, k] = [self.serial.sample_time(name, stamp) for stamp in opened.t]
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
            last_frame = self.serial.last_frame(self.target_names[j], move.t, opened.end)
            arrival = estimate_arrival(times[:, column], rows[:, column],
                                       float(move.target[j]), float(move.speed[j]), start,
                                       opened.end, last_frame)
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
            first_body, last_body = self.body_t[0], self.body_t[-1]
            for cycle in result:
                # np.interp holds the first/last sample outside the record: a cycle that
                # began before the first body pose (a recorder that found the kinematics
                # late) would come out short, so it gets no body figures at all.
                if (cycle.start_s < first_body - BODY_COVER_MARGIN_S
                        or cycle.end_s > last_body + BODY_COVER_MARGIN_S):
                    cycle.body_covered = False
                    continue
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
            analyser.serial.on_command(analyser.seconds(message.publish_time_ns),
                                       bytes(msg.data))
            continue
        if message.topic == diagnostics_topic:
            analyser.on_diagnostics(msg.status)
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
    summary.sample_times_from = analyser.serial.sample_times_from
    summary.driver_late_max_s = analyser.driver_late_max_s
    summary.state_stats = analyser.stats
    summary.cycle_list = analyser.cycles()
    summary.path = analyser.path()
    if summary.path is not None and len(analyser.body_t):
        summary.envelope = envelope(summary.path)
        a, _ = analyser.body_at(analyser.body_t[0])
        b, _ = analyser.body_at(analyser.body_t[-1])
        summary.total_displacement_m = float(np.linalg.norm(b - a))
        complete = [c for c in summary.complete_cycle_list if c.body_covered]
        if complete:
            # Heading and turn between cycle boundaries, where the body has the same shape
            # (from the first pose to the last, the shape change would count as a turn).
            a, yaw_a = analyser.body_at(complete[0].start_s)
            b, yaw_b = analyser.body_at(complete[-1].end_s)
            summary.total_turn_rad = yaw_b - yaw_a
        if float(np.linalg.norm(b - a)) > 1e-9:
            summary.heading_rad = math.atan2(b[1] - a[1], b[0] - a[0])
    return summary
