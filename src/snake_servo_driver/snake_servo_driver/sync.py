"""Arrival synchronisation: turn one ideal move into SC16A frames that arrive together (no rclpy).

A target's velocities define one move time for all joints, but speed values are integers
(Table 3) and frames leave one after another (4 bytes each), so the paper's way (round each
speed, send the frames back to back) spreads arrivals by tens of ms. ``plan_synchronised``
picks a move time at most ``max_stretch`` over the ideal and, per joint, the slowest speed
value that still arrives by then from its place on the wire. What is left over (a joint
arriving early) is removed by a slow start: the joint's frame carries a slightly lower speed
value and a follow-up frame at a planned moment restores its speed, so a late follow-up
moves the arrival by only a few percent of its lateness. Optionally (``max_filler_bytes``)
frames can instead be spaced on the wire by position requests, timing them by the baud
rate itself. Times are seconds from the moment the burst's first byte starts on the wire;
arrival = when the servo reaches its target at the commanded speed(s).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Iterator, Sequence

from snake_servo_driver import protocol
from snake_servo_driver.calibration import JointCalibration

# Below this |Δθ| a joint is already there: its frame goes last and is left out of the spread.
MIN_MOVE_DEG = 0.1
# Latest a frame may start after the burst's first byte (s), and at most this many filler
# bytes (each pair a position request the board answers: a fast line is not flooded).
MAX_OFFSET_S = 0.06
MAX_OFFSET_BYTES = 48
# Default: frames back to back (lowest latency); slow starts do the timing, which measured
# as well as fillers on board_sim (src/snake_servo_driver/BENCHMARKS.md).
DEFAULT_FILLER_BYTES = 0
# Weight of move time against spread in the plan's cost (spread matters more).
STRETCH_WEIGHT = 0.05
# Fillers time frames only if they can span this much (at 9600 baud 48 bytes = 50 ms).
FILLER_WINDOW_S = 0.02
# Weight of pre-slow-start spread in the cost when slow starts do the timing.
SWITCH_SPREAD_WEIGHT = 1e-3
# A joint this much earlier than the last one gets a slow start and a follow-up frame.
SWITCH_MIN_S = 0.5e-3


@dataclass(frozen=True)
class JointGoal:
    """One joint's part of a move: where it is, where it goes, the ideal speed (deg, deg/s)."""

    name: str
    channel: int
    calibration: JointCalibration
    target_deg: float
    start_deg: float | None = None
    speed_deg_s: float | None = None


@dataclass(frozen=True)
class PlannedFrame:
    """A joint's frame in the burst and its predicted timing (s from burst start)."""

    name: str
    channel: int
    position: int
    speed: int
    start_s: float
    done_s: float
    travel_s: float | None          # from done_s to the target, including any slow start
    moving: bool
    final_speed: int | None = None  # speed value of the follow-up frame, if any
    switch_s: float | None = None   # when the follow-up frame's last byte arrives

    @property
    def arrival_s(self) -> float | None:
        """Predicted arrival time (None if the start angle was unknown)."""
        return None if self.travel_s is None else self.done_s + self.travel_s


@dataclass(frozen=True)
class MovePlan:
    """Frames (wire order), the burst bytes and the predicted timing of one move."""

    mode: str
    frames: tuple[PlannedFrame, ...]
    burst: bytes
    request_channels: tuple[int, ...]
    ideal_s: float
    move_s: float | None
    spread_s: float | None
    followups: tuple[tuple[float, bytes], ...] = ()   # (write start s, frame), time order

    def offsets_ms(self) -> dict[str, float]:
        """Each joint's frame start offset in ms (for /diagnostics)."""
        return {f.name: f.start_s * 1e3 for f in self.frames}


def _delta(goal: JointGoal) -> float | None:
    # The servo goes where the rounded position value points, not to the exact target angle.
    if goal.start_deg is None:
        return None
    cal = goal.calibration
    return abs(cal.angle_deg(cal.position_value(goal.target_deg)) - goal.start_deg)


def ideal_move_time_s(goals: Sequence[JointGoal]) -> float:
    """Move time the target's velocities define: the slowest joint's |Δθ|/speed, each speed
    clamped to its calibrated range (a missing or zero speed means the fastest)."""
    worst = 0.0
    for g in goals:
        d = _delta(g)
        if d is None or d < MIN_MOVE_DEG:
            continue
        cal = g.calibration
        v = g.speed_deg_s if g.speed_deg_s and g.speed_deg_s > 0 else cal.max_speed_deg_s
        v = min(max(v, cal.min_speed_deg_s), cal.max_speed_deg_s)
        worst = max(worst, d / v)
    return worst


def _paper_speed(goal: JointGoal, ideal_s: float) -> int:
    cal = goal.calibration
    if goal.speed_deg_s is not None and goal.speed_deg_s > 0:
        return cal.speed_value(goal.speed_deg_s)
    d = _delta(goal)
    if d is None or ideal_s <= 0:
        return protocol.SPEED_MAX
    return cal.speed_value(d / ideal_s)


def _assemble(mode: str, goals: Sequence[JointGoal], order: Sequence[int], speeds: Sequence[int],
              starts_bytes: Sequence[int], byte_s: float, ideal_s: float,
              channels: Iterator[int], switches: dict[int, tuple[int, float]] | None = None) -> MovePlan:
    """Lay the frames out at their start bytes, fill gaps with requests, predict arrivals.

    ``switches[i] = (final_speed, x_s)``: joint i starts at speeds[i] and a follow-up frame
    (same position, final_speed) lands x_s after its first frame's last byte.
    """
    switches = switches or {}
    burst = bytearray()
    frames = []
    requests = []
    followups = []
    for i, start_b in zip(order, starts_bytes):
        g = goals[i]
        while len(burst) + protocol.REQUEST_BYTES <= start_b:
            ch = next(channels)
            requests.append(ch)
            burst += protocol.encode_request(ch)
        start_b = len(burst)
        position = g.calibration.position_value(g.target_deg)
        burst += protocol.encode_position(g.channel, position, speeds[i])
        done = len(burst) * byte_s
        d = _delta(g)
        travel = None if d is None else d / g.calibration.speed_deg_s(speeds[i])
        final = switch = None
        if i in switches and d is not None:
            final, x = switches[i]
            w0, w1 = g.calibration.speed_deg_s(speeds[i]), g.calibration.speed_deg_s(final)
            travel = x + (d - w0 * x) / w1
            switch = done + x
            followups.append((switch - protocol.FRAME_BYTES * byte_s,
                              protocol.encode_position(g.channel, position, final)))
        frames.append(PlannedFrame(g.name, g.channel, position, speeds[i], start_b * byte_s, done,
                                   travel, d is not None and d >= MIN_MOVE_DEG, final, switch))
    arrivals = [f.arrival_s for f in frames if f.moving]
    known = all(f.travel_s is not None for f in frames)
    move_s = max((f.arrival_s for f in frames), default=0.0) if known else None
    spread = (max(arrivals) - min(arrivals)) if known and arrivals else (0.0 if known else None)
    return MovePlan(mode, tuple(frames), bytes(burst), tuple(requests), ideal_s, move_s, spread,
                    tuple(sorted(followups)))


def _slow_start(goal: JointGoal, speed: int, late_by_s: float, burst_s: float, done_s: float,
                frame_s: float, busy: list[tuple[float, float]]) -> tuple[int, float] | None:
    """(slow speed value, slow phase s) that delays ``goal``'s arrival by ``late_by_s``, with
    the follow-up frame after the burst, clear of the other follow-ups in ``busy`` (wire
    intervals), and landing well before the servo arrives; None if impossible."""
    cal = goal.calibration
    d = _delta(goal)
    w = cal.speed_deg_s(speed)
    for slow in range(speed - 1, protocol.SPEED_MIN - 1, -1):
        w0 = cal.speed_deg_s(slow)
        x = late_by_s / (1.0 - w0 / w)
        land = done_s + x
        if not (land > burst_s + 0.01 and w0 * x < 0.8 * d):
            continue
        lo, hi = land - frame_s - frame_s / 4, land + frame_s / 4
        if any(lo < b_hi and b_lo < hi for b_lo, b_hi in busy):
            continue   # two follow-ups on the wire at once: the second would land late
        busy.append((lo, hi))
        return slow, x
    return None


def plan_paper(goals: Sequence[JointGoal], baud: int) -> MovePlan:
    """The paper's way: each speed rounded to the nearest value, frames back to back in joint order."""
    ideal = ideal_move_time_s(goals)
    order = list(range(len(goals)))
    speeds = [_paper_speed(g, ideal) for g in goals]
    starts = [protocol.FRAME_BYTES * k for k in order]
    return _assemble('paper', goals, order, speeds, starts, protocol.byte_time_s(baud), ideal, iter(()))


def plan_synchronised(goals: Sequence[JointGoal], baud: int, request_channels: Iterator[int],
                      max_stretch: float = 0.03, max_filler_bytes: int = DEFAULT_FILLER_BYTES) -> MovePlan:
    """Speed values and frame start bytes so the moving joints arrive together, with the move
    time at most ``max_stretch`` over the ideal; falls back to the paper's way when a start
    angle is unknown. Gaps (at most ``max_filler_bytes``) are filled with position requests
    drawn from ``request_channels``; with 0 the frames go back to back and slow starts do
    all the timing."""
    if any(g.start_deg is None for g in goals):
        return plan_paper(goals, baud)
    tau = protocol.byte_time_s(baud)
    frame_s = protocol.FRAME_BYTES * tau
    ideal = ideal_move_time_s(goals)
    moving = [i for i, g in enumerate(goals) if _delta(g) >= MIN_MOVE_DEG]
    still = [i for i in range(len(goals)) if i not in moving]
    if not moving:
        return _assemble('synchronised', goals, list(range(len(goals))),
                         [_paper_speed(g, ideal) for g in goals],
                         [protocol.FRAME_BYTES * k for k in range(len(goals))], tau, ideal, request_channels)
    # travel[i][s]: time joint i needs at speed value s (index 0 unused: 0 is never sent).
    travel = {i: [math.inf] + [_delta(goals[i]) / goals[i].calibration.speed_deg_s(s)
                               for s in range(1, protocol.SPEED_MAX + 1)] for i in moving}
    neg_travel = {i: [-t for t in travel[i][1:]] for i in moving}   # increasing, for bisect
    max_b = min(max_filler_bytes, int(MAX_OFFSET_S / tau))
    # Arriving late stretches the move; arriving early a slow start can fix (less exactly
    # than the wire), so unless fillers can time the frames, early is nearly free.
    fillers_time = max_b * tau >= FILLER_WINDOW_S
    early_weight = 1.0 if fillers_time else SWITCH_SPREAD_WEIGHT

    def miss(e: float) -> float:
        return e if e >= 0 else -e * early_weight
    t_lo = ideal + frame_s
    t_hi = max(t_lo, ideal * (1.0 + max_stretch))
    steps = max(1, min(24, math.ceil((t_hi - t_lo) / (tau / 4))))
    best = None
    for k in range(steps + 1):
        target = t_lo + (t_hi - t_lo) * k / steps
        options = {}
        for i in moving:
            tr = travel[i]
            opts = []
            # travel falls as s rises: only s with travel in the offset window can fit.
            neg = neg_travel[i]
            s_first = 1 + bisect.bisect_left(neg, -(target - (protocol.FRAME_BYTES - 2) * tau))
            s_last = bisect.bisect_right(neg, -(target - (protocol.FRAME_BYTES + max_b + 2) * tau))
            for s in range(s_first, s_last + 1):
                ideal_b = (target - tr[s]) / tau - protocol.FRAME_BYTES
                for b in (2 * math.floor(ideal_b / 2), 2 * math.ceil(ideal_b / 2)):
                    if 0 <= b <= max_b:
                        opts.append((miss((b + protocol.FRAME_BYTES) * tau + tr[s] - target), s, b))
            # Always offered: for each slot a frame may end up in, the slowest speed on time
            # from there (a slow start fixes the earliness), or flat out if none is.
            for slot in range(len(moving)):
                end = (slot + 1) * protocol.FRAME_BYTES * tau
                s_on = min(protocol.SPEED_MAX, 1 + bisect.bisect_left(neg, -(target - end)))
                opts.append((miss(protocol.FRAME_BYTES * tau + tr[s_on] - target), s_on, 0))
            opts.sort()
            options[i] = opts
        # Greedy in order of each joint's preferred start byte: a frame takes its best
        # option at or after the end of the previous frame (pushed later if none is free).
        order = sorted(moving, key=lambda i: (options[i][0][2], -_delta(goals[i])))
        free_b = 0
        chosen = []
        for i in order:
            tr = travel[i]
            pick = None
            for _, s, b in options[i]:
                b2 = max(b, free_b)
                e = miss((b2 + protocol.FRAME_BYTES) * tau + tr[s] - target)
                if pick is None or e < pick[0]:
                    pick = (e, s, b2)
                if b >= free_b:
                    break   # options are sorted by error: the first free one is the best free one
            chosen.append((i, pick[1], pick[2]))
            free_b = pick[2] + protocol.FRAME_BYTES
        shift = chosen[0][2]
        arrivals = [(b - shift + protocol.FRAME_BYTES) * tau + travel[i][s] for i, s, b in chosen]
        spread = max(arrivals) - min(arrivals)
        # Spread left here is removed below by slow starts (timer-timed, so less exact than
        # the wire): with fillers allowed prefer plans that need few; without, move time.
        cost = early_weight * spread + STRETCH_WEIGHT * max(0.0, max(arrivals) - ideal)
        if best is None or cost < best[0]:
            best = (cost, [(i, s, b - shift) for i, s, b in chosen])
    chosen = best[1]
    end_b = chosen[-1][2] + protocol.FRAME_BYTES
    order = [i for i, _, _ in chosen] + still
    speeds = [0] * len(goals)
    for i, s, _ in chosen:
        speeds[i] = s
    for i in still:
        speeds[i] = _paper_speed(goals[i], ideal)
    starts = [b for _, _, b in chosen] + [end_b + protocol.FRAME_BYTES * k for k in range(len(still))]
    arrival = {i: (b + protocol.FRAME_BYTES) * tau + travel[i][s] for i, s, b in chosen}
    latest = max(arrival.values())
    burst_s = (end_b + protocol.FRAME_BYTES * len(still)) * tau
    switches = {}
    busy: list[tuple[float, float]] = []
    for i, s, b in chosen:
        late = latest - arrival[i]
        if late <= SWITCH_MIN_S:
            continue
        # First the slowest speed value that still arrives by the latest joint, then a slow
        # start one value (or a few) lower absorbs the remainder.
        tr = travel[i]
        final = min(v for v in range(1, protocol.SPEED_MAX + 1) if tr[v] <= tr[s] + late + 1e-12)
        speeds[i] = final
        rest = tr[s] + late - tr[final]
        if rest > SWITCH_MIN_S:
            slow = _slow_start(goals[i], final, rest, burst_s, (b + protocol.FRAME_BYTES) * tau, frame_s, busy)
            if slow is not None:
                speeds[i] = slow[0]
                switches[i] = (final, slow[1])
    return _assemble('synchronised', goals, order, speeds, starts, tau, ideal, request_channels, switches)
