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
from collections import OrderedDict
from dataclasses import replace
from typing import Iterator, Sequence

from snake_msgs_py import contract

from snake_servo_driver.common import wire
from snake_servo_driver.sc16a import motion, protocol
from snake_servo_driver.sc16a.calibration import JointCalibration
from snake_servo_driver.sc16a.plan_types import JointGoal, MovePlan, PlannedFrame

__all__ = ['DEFAULT_FILLER_BYTES', 'JointGoal', 'MovePlan', 'PLAN_CACHE', 'PlanCache', 'PlannedFrame',
           'ideal_move_time_s', 'plan_paper', 'plan_synchronised']

# Below this |Δθ| a joint is already there: its frame goes last and is left out of the spread.
MIN_MOVE_DEG = 0.1
# Latest a frame may start after the burst's first byte (s), and at most this many filler
# bytes (each pair a position request the board answers: a fast line is not flooded).
MAX_OFFSET_S = 0.06
MAX_OFFSET_BYTES = 48
# Default: frames back to back (lowest latency); slow starts do the timing, which measured
# as well as fillers on board_sim (docs/performance.md).
DEFAULT_FILLER_BYTES = 0
# Weight of move time against spread in the plan's cost (spread matters more).
STRETCH_WEIGHT = 0.05
# Fillers time frames only if they can span this much (at 9600 baud 48 bytes = 50 ms).
FILLER_WINDOW_S = 0.02
# Weight of pre-slow-start spread in the cost when slow starts do the timing.
SWITCH_SPREAD_WEIGHT = 1e-3
# A joint this much earlier than the last one gets a slow start and a follow-up frame.
SWITCH_MIN_S = 0.5e-3
# Candidate move times the search tries (between the shortest and max_stretch over the ideal).
# 8 instead of 24: 0.54 against 1.3 ms per plan on this machine, the same plans for 296 of
# 300 random moves and the same worst spread, the other 4 moves 1.6 ms longer on average
# (the search was the largest part of the driver's latency at 115200 baud).
MAX_STEPS = 8
# Plans kept by the plan cache (PLAN_CACHE): a gait repeats its rows, so a row planned from
# the same start angles again is taken from here.
PLAN_CACHE_SIZE = 256


def _delta(goal: JointGoal) -> float | None:
    # The servo goes where the rounded position value points, not to the exact target angle.
    if goal.start_deg is None:
        return None
    return abs(goal.aim_deg - goal.start_deg)


def _known_delta(goal: JointGoal) -> float:
    # Only for goals whose start is known (the synchronised planner checks that first).
    d = _delta(goal)
    if d is None:
        raise ValueError(f'{goal.name}: start angle unknown')
    return d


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
              channels: Iterator[int], switches: dict[int, tuple[int, float]] | None = None,
              delayed: dict[int, float] | None = None) -> MovePlan:
    """Lay the frames out at their start bytes, fill gaps with requests, predict arrivals.

    ``switches[i] = (final_speed, x_s)``: joint i starts at speeds[i] and a follow-up frame
    (same position, final_speed) lands x_s after its first frame's last byte.
    ``delayed[i] = t_s``: joint i's frame is not in the burst but written at t_s.
    """
    switches = switches or {}
    delayed = delayed or {}
    burst = bytearray()
    frames = []
    requests = []
    followups = []
    for i, start_b in zip(order, starts_bytes):
        g = goals[i]
        position = g.calibration.position_value(g.target_deg)
        frame = protocol.encode_position(g.channel, position, speeds[i])
        if i in delayed:
            start_s = delayed[i]
            done = start_s + protocol.FRAME_BYTES * byte_s
            followups.append((start_s, frame))
        else:
            while len(burst) + protocol.REQUEST_BYTES <= start_b:
                ch = next(channels)
                requests.append(ch)
                burst += protocol.encode_request(ch)
            start_s = len(burst) * byte_s
            burst += frame
            done = len(burst) * byte_s
        d = _delta(g)
        travel = None if d is None else motion.travel_s(d, g.calibration.speed_deg_s(speeds[i]))
        final = switch = None
        if i in switches and d is not None:
            final, x = switches[i]
            travel = motion.travel_s(d, g.calibration.speed_deg_s(speeds[i]), x,
                                     g.calibration.speed_deg_s(final))
            switch = done + x
            followups.append((switch - protocol.FRAME_BYTES * byte_s,
                              protocol.encode_position(g.channel, position, final)))
        cal = g.calibration
        frames.append(PlannedFrame(
            g.name, g.channel, position, speeds[i], start_s, done, travel,
            d is not None and d >= MIN_MOVE_DEG, final, switch, g.start_deg, cal.angle_deg(position),
            cal.speed_deg_s(speeds[i]), cal.speed_deg_s(final if final is not None else speeds[i])))
    arrivals = [f.arrival_s for f in frames]
    known = [a for a in arrivals if a is not None]
    if len(known) == len(arrivals):
        move_s: float | None = max(known, default=0.0)
        spread = contract.arrival_spread_s(f.done_s + f.travel_s for f in frames
                                           if f.moving and f.travel_s is not None) or 0.0
    else:
        move_s = spread = None
    return MovePlan(mode, tuple(frames), bytes(burst), tuple(requests), ideal_s, move_s, spread,
                    tuple(sorted(followups)))


def _slow_start(goal: JointGoal, speed: int, late_by_s: float, burst_s: float, done_s: float,
                frame_s: float, busy: list[tuple[float, float]]) -> tuple[int, float] | None:
    """(slow speed value, slow phase s) that delays ``goal``'s arrival by ``late_by_s``, with
    the follow-up frame after the burst, clear of the other follow-ups in ``busy`` (wire
    intervals), and landing well before the servo arrives; None if impossible."""
    cal = goal.calibration
    d = _known_delta(goal)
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
    return _assemble('paper', goals, order, speeds, starts, wire.byte_time_s(baud), ideal, iter(()))


class PlanCache:
    """Plans by their exact inputs, least recently used dropped beyond ``maxsize``.

    A plan is a pure function of its goals (name, channel, calibration, target, start angle,
    speed), the baud rate, ``max_stretch`` and ``max_filler_bytes``, plus the request
    channels it draws for filler gaps; only plans that drew none are kept, so a hit returns
    exactly what planning again would (the tests compare them byte for byte). Keys are the
    exact floats, not a grid: in the closed loop the start angles vary continuously with the
    publish time and no grid coarse enough to repeat would keep the plans exact; a row
    planned from rest (start angles at position values) repeats exactly.
    """

    def __init__(self, maxsize: int = PLAN_CACHE_SIZE) -> None:
        self.maxsize = maxsize
        self.enabled = True
        self.hits = 0
        self.misses = 0
        # key -> (the goals' calibrations, kept so their ids in the key stay theirs; plan)
        self._plans: OrderedDict[tuple[object, ...], tuple[tuple[JointCalibration, ...], MovePlan]] = OrderedDict()

    def clear(self) -> None:
        """Forget every plan and the counts."""
        self._plans.clear()
        self.hits = self.misses = 0

    def __len__(self) -> int:
        """Plans kept now."""
        return len(self._plans)

    def plan(self, goals: Sequence[JointGoal], baud: int, request_channels: Iterator[int],
             max_stretch: float, max_filler_bytes: int) -> MovePlan:
        """_plan_once's plan, from the cache when the same inputs were planned before."""
        if not self.enabled or self.maxsize <= 0:
            return _plan_once(goals, baud, request_channels, max_stretch, max_filler_bytes)
        key = (baud, max_stretch, max_filler_bytes,
               tuple((g.name, g.channel, id(g.calibration), g.target_deg, g.start_deg, g.speed_deg_s)
                     for g in goals))
        entry = self._plans.get(key)
        if entry is not None and all(c is g.calibration for c, g in zip(entry[0], goals)):
            self._plans.move_to_end(key)
            self.hits += 1
            return entry[1]
        self.misses += 1
        plan = _plan_once(goals, baud, request_channels, max_stretch, max_filler_bytes)
        if not plan.request_channels:
            self._plans[key] = (tuple(g.calibration for g in goals), plan)
            if len(self._plans) > self.maxsize:
                self._plans.popitem(last=False)
        return plan


# The driver's plans (one process plans one board's moves; bounded by PLAN_CACHE_SIZE).
PLAN_CACHE = PlanCache()


def _landing_guess_s(goals: Sequence[JointGoal], tau: float) -> dict[str, float]:
    """When each frame's last byte lands if the frames go back to back (no fillers): the
    order _plan_once gives them then (moving joints by falling |Δθ|, then the still ones)."""
    delta = [_known_delta(g) for g in goals]
    moving = [i for i in range(len(goals)) if delta[i] >= MIN_MOVE_DEG]
    order = sorted(moving, key=lambda i: -delta[i]) + [i for i in range(len(goals)) if delta[i] < MIN_MOVE_DEG]
    return {goals[i].name: protocol.FRAME_BYTES * (slot + 1) * tau for slot, i in enumerate(order)}


def plan_synchronised(goals: Sequence[JointGoal], baud: int, request_channels: Iterator[int],
                      max_stretch: float = 0.03, max_filler_bytes: int = DEFAULT_FILLER_BYTES,
                      cache: PlanCache | None = PLAN_CACHE) -> MovePlan:
    """Speed values and frame timing so the moving joints arrive together (see the module doc).

    A joint still moving (``start_at``) keeps moving until its frame lands, so the move is
    planned again from where each joint will be when its frame lands, until the landing
    times agree (at most three plans). Without fillers the landing times of the plan from
    the current angles are known beforehand (_landing_guess_s) unless that plan would hold a
    frame back, so it is skipped: one plan cheaper, the same result except in that case
    (then another plan of the same fixed point; 292 of 300 random moves alike in the tests).
    ``cache`` (None: plan every time) returns a repeated plan without planning.
    """
    def once(gs: Sequence[JointGoal]) -> MovePlan:
        if cache is None:
            return _plan_once(gs, baud, request_channels, max_stretch, max_filler_bytes)
        return cache.plan(gs, baud, request_channels, max_stretch, max_filler_bytes)

    def landed(gs: Sequence[JointGoal], done: dict[str, float]) -> list[JointGoal]:
        return [replace(g, start_deg=g.start_at(done[g.name])) if g.start_at is not None else g for g in gs]
    moving_now = any(g.start_at is not None for g in goals) and all(g.start_deg is not None for g in goals)
    if moving_now and min(max_filler_bytes, int(MAX_OFFSET_S / wire.byte_time_s(baud))) == 0:
        # The first plan (from the current angles) would land its frames at the guess unless
        # it held one back; this is the second plan, and a third only if the landings moved.
        guess = _landing_guess_s(goals, wire.byte_time_s(baud))
        plan = once(landed(goals, guess))
        done = {f.name: f.done_s for f in plan.frames}
        return plan if done == guess else once(landed(goals, done))
    plan = once(goals)
    for _ in range(2):
        if plan.mode != 'synchronised' or all(g.start_at is None for g in goals):
            break
        done = {f.name: f.done_s for f in plan.frames}
        again = once(landed(goals, done))
        plan = again
        if {f.name: f.done_s for f in again.frames} == done:
            break   # each frame lands when the starts assumed
    return plan


def _plan_once(goals: Sequence[JointGoal], baud: int, request_channels: Iterator[int],
               max_stretch: float, max_filler_bytes: int) -> MovePlan:
    """Speed values and frame start bytes so the moving joints arrive together, with the move
    time at most ``max_stretch`` over the ideal; falls back to the paper's way when a start
    angle is unknown. Gaps (at most ``max_filler_bytes``) are filled with position requests
    drawn from ``request_channels``; with 0 the frames go back to back and slow starts do
    all the timing."""
    if any(g.start_deg is None for g in goals):
        return plan_paper(goals, baud)
    tau = wire.byte_time_s(baud)
    frame_s = protocol.FRAME_BYTES * tau
    ideal = ideal_move_time_s(goals)
    # Each joint's |Δθ| once: the search below needs it thousands of times.
    delta = [_known_delta(g) for g in goals]
    moving = [i for i in range(len(goals)) if delta[i] >= MIN_MOVE_DEG]
    still = [i for i in range(len(goals)) if i not in moving]
    if not moving:
        return _assemble('synchronised', goals, list(range(len(goals))),
                         [_paper_speed(g, ideal) for g in goals],
                         [protocol.FRAME_BYTES * k for k in range(len(goals))], tau, ideal, request_channels)
    # travel[i][s]: time joint i needs at speed value s (index 0 unused: 0 is never sent).
    travel = {i: [math.inf] + [delta[i] / w for w in goals[i].calibration.speeds_deg_s[1:]] for i in moving}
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
    steps = max(1, min(MAX_STEPS, math.ceil((t_hi - t_lo) / (tau / 4))))
    best: tuple[float, list[tuple[int, int, int]]] | None = None
    # The search below runs for every target (it was the largest part of the
    # driver's latency at 115200 baud): loop invariants hoisted, miss() inlined.
    fb = protocol.FRAME_BYTES
    frame_tau = fb * tau
    window_lo, window_hi = (fb - 2) * tau, (fb + max_b + 2) * tau
    slot_ends = [(slot + 1) * fb * tau for slot in range(len(moving))]
    bisect_left, bisect_right, floor, ceil = bisect.bisect_left, bisect.bisect_right, math.floor, math.ceil
    for k in range(steps + 1):
        target = t_lo + (t_hi - t_lo) * k / steps
        options = {}
        for i in moving:
            tr = travel[i]
            opts = []
            # travel falls as s rises: only s with travel in the offset window can fit.
            neg = neg_travel[i]
            s_first = 1 + bisect_left(neg, -(target - window_lo))
            s_last = bisect_right(neg, -(target - window_hi))
            for s in range(s_first, s_last + 1):
                ideal_b = (target - tr[s]) / tau - fb
                for b in (2 * floor(ideal_b / 2), 2 * ceil(ideal_b / 2)):
                    if 0 <= b <= max_b:
                        e = (b + fb) * tau + tr[s] - target
                        opts.append((e if e >= 0 else -e * early_weight, s, b))
            # Always offered: for each slot a frame may end up in, the slowest speed on time
            # from there (a slow start fixes the earliness), or flat out if none is.
            for end in slot_ends:
                s_on = min(protocol.SPEED_MAX, 1 + bisect_left(neg, -(target - end)))
                e = frame_tau + tr[s_on] - target
                opts.append((e if e >= 0 else -e * early_weight, s_on, 0))
            opts.sort()
            options[i] = opts
        # Greedy in order of each joint's preferred start byte: a frame takes its best
        # option at or after the end of the previous frame (pushed later if none is free).
        order = sorted(moving, key=lambda i: (options[i][0][2], -delta[i]))
        free_b = 0
        chosen = []
        for i in order:
            tr = travel[i]
            pick: tuple[float, int, int] | None = None
            for _, s, b in options[i]:
                b2 = b if b > free_b else free_b
                e = (b2 + fb) * tau + tr[s] - target
                e = e if e >= 0 else -e * early_weight
                if pick is None or e < pick[0]:
                    pick = (e, s, b2)
                if b >= free_b:
                    break   # options are sorted by error: the first free one is the best free one
            assert pick is not None   # every joint has its always-offered options
            chosen.append((i, pick[1], pick[2]))
            free_b = pick[2] + fb
        shift = chosen[0][2]
        arrivals = [(b - shift + protocol.FRAME_BYTES) * tau + travel[i][s] for i, s, b in chosen]
        spread = contract.arrival_spread_s(arrivals) or 0.0
        # Spread left here is removed below by slow starts (timer-timed, so less exact than
        # the wire): with fillers allowed prefer plans that need few; without, move time.
        cost = early_weight * spread + STRETCH_WEIGHT * max(0.0, max(arrivals) - ideal)
        if best is None or cost < best[0]:
            best = (cost, [(i, s, b - shift) for i, s, b in chosen])
    assert best is not None   # steps >= 1: at least one candidate plan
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
    delayed: dict[int, float] = {}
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
            elif b * tau + rest > burst_s + frame_s:
                # Even the slowest start cannot wait long enough (say 3° in 2 s, below Table 3's
                # 2 °/s): hold the frame back until after the burst instead; its lateness then
                # counts in full. (A small rest inside the burst is left as it is.)
                t = b * tau + rest
                while clash := next(((lo, hi) for lo, hi in busy if lo < t + frame_s and t < hi), None):
                    t = clash[1]   # after a follow-up already planned there
                delayed[i] = t
                busy.append((t, t + frame_s))
    return _assemble('synchronised', goals, order, speeds, starts, tau, ideal, request_channels, switches,
                     delayed)
