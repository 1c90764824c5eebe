"""The numbers of a recorded run, from one pass over a bag (no rclpy): moves, cycles, motion.

Topics are found by their last name component (``/snake/joint_states`` is ``joint_states``),
so a run recorded under any namespace is reviewed the same way. Times are seconds since the
first message of the bag; a message's time is its header stamp when it has one, else the
log (receive) time.

Definitions:
- a *move* starts at each joint_targets message; a joint *moves* when its target changes by
  more than MOVING_TOLERANCE_DEG;
- a joint's *arrival* is when the board brought it to its target, replayed from what the
  board was told (``ramps``): the driver's configuration (servo_config) and every byte it
  wrote with its wire start (servo_commands), through the board's own frame parser and
  motion model: the SC16A runs a servo from where it is at the frame's speed value from the
  frame's last byte on, a Dynamixel X arrives Profile Velocity ms after its Sync Write
  (time-based profile). joint_states confirm it: a joint whose samples leave the predicted
  ramp by more than RAMP_TOLERANCE_DEG, or any joint of a bag without servo_config, is timed
  from its samples (``estimate_arrival``: a constant-speed line through the samples on the
  way, intersected with the target, with its 1σ). Each arrival names its method;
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

This module is the pass over the bag; the moves, arrivals and cycles are ``moves``, the
body's motion is ``body``, the board's ramps from the serial bytes ``ramps``.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

from snake_msgs_py.bag.reader import BagReader
from snake_msgs_py.review.body import BODY_COVER_MARGIN_S, BodyTrack, yaw
from snake_msgs_py.review.fast import header_stamp_ns, review_decoder
from snake_msgs_py.review.moves import (MAX_SAMPLES_PER_MOVE, MOVE_SETTLE_S, MOVING_TOLERANCE_DEG,
                                        ROW_MATCH_TOLERANCE_DEG, MoveTracker)
from snake_msgs_py.review.results import RunSummary
from snake_msgs_py.review.ramps import METHOD as RAMP_METHOD

# The limits of the definitions above, importable from here as before the split.
__all__ = ['BODY_COVER_MARGIN_S', 'MAX_SAMPLES_PER_MOVE', 'MOVE_SETTLE_S', 'MOVING_TOLERANCE_DEG',
           'NS_PER_S', 'ROW_MATCH_TOLERANCE_DEG', 'summarise', 'topic_for']

NS_PER_S = 1e9


def topic_for(reader: BagReader, name: str) -> str | None:
    """The bag's topic whose last name component(s) equal ``name`` (first in sort order)."""
    matches = sorted(t for t in reader.topics
                     if t == name or t.endswith('/' + name.lstrip('/')))
    return matches[0] if matches else None


def _stamp_ns(msg: Any, log_time_ns: int) -> int:
    """The message's header stamp (ns), else (no header, or a zero stamp) its log time."""
    stamp_ns = header_stamp_ns(msg)
    return stamp_ns if stamp_ns else log_time_ns


def _driver_late_max_s(statuses: Sequence[Any], late_s: float) -> float:
    """The servo driver's /diagnostics: its worst frame lateness (s), SC16A only."""
    for status in statuses:
        if 'servo' not in status.name:
            continue
        for kv in status.values:
            if kv.key != 'followup_late_max_ms':
                continue
            try:
                value = float(kv.value)
            except ValueError:
                continue
            late_s = value / 1e3 if math.isnan(late_s) else max(late_s, value / 1e3)
    return late_s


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
    config_topic = topic_for(reader, 'servo_config')
    diagnostics_topic = topic_for(reader, 'diagnostics')
    wanted = [t for t in (targets_topic, states_topic, poses_topic, odom_topic, commands_topic,
                          diagnostics_topic) if t]
    moves, body = MoveTracker(), BodyTrack()
    driver_late_max_s = math.nan

    def seconds(ns: int) -> float:
        return (ns - origin) / NS_PER_S

    decoders = {topic: review_decoder(reader, topic) for topic in wanted}
    if config_topic:
        # Latched, so logged whenever the recorder matched it, maybe after the first bytes:
        # read before the pass (one small message), so that every byte is replayed.
        config_decoder = review_decoder(reader, config_topic)
        for message in reader.messages([config_topic]):
            moves.ramps.on_config(str(config_decoder(message.data).data))
            break
    for message in reader.messages(wanted):
        msg = decoders[message.topic](message.data)
        if message.topic == commands_topic:
            moves.ramps.on_command(seconds(message.publish_time_ns), msg, origin)
            continue
        if message.topic == diagnostics_topic:
            driver_late_max_s = _driver_late_max_s(msg.status, driver_late_max_s)
            continue
        stamp_ns = _stamp_ns(msg, message.log_time_ns)
        t = seconds(stamp_ns)
        if message.topic == states_topic:
            moves.on_state(t, (message.log_time_ns - stamp_ns) / NS_PER_S, msg.name,
                           msg.position)
        elif message.topic == targets_topic:
            moves.on_target(t, msg.name, msg.position, msg.velocity)
        elif message.topic == poses_topic:
            head = msg.poses[0].orientation if len(msg.poses) else None
            body.add(message.topic, t, _positions(msg),
                     yaw(head.z, head.w) if head is not None else math.nan)
        else:
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            body.add(message.topic, t, [(p.x, p.y)], yaw(q.z, q.w))
    moves.finish()
    summary.targets = moves.joint_series(targets_topic or '', True)
    summary.states = moves.joint_series(states_topic or '', False)
    named = summary.targets or summary.states
    summary.joint_names = list(named.names) if named else []
    summary.moves = moves.moves
    summary.driver_late_max_s = driver_late_max_s
    ramps = moves.ramps
    if ramps.replay is not None:
        summary.arrival_method = RAMP_METHOD
        summary.board = ramps.board
    else:
        summary.arrival_method = f'samples only ({ramps.problem}): {summary.arrival_method}'
    summary.state_stats = moves.stats
    summary.cycle_list = moves.cycles(max(moves.newest_state_s, body.last_s))
    body.measure_cycles(summary.cycle_list)
    body.measure_run(summary)
    return summary
