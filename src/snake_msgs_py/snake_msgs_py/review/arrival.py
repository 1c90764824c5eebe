"""A joint's arrival time at its target, estimated from its samples on the way (no rclpy).

Servos run at a constant speed (the one their frame commands), so the samples on the way lie
on a line: a Theil-Sen line through the last APPROACH_SAMPLES samples after the move's last
frame is intersected with the target (see ``estimate_arrival``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# A sample this close to the target counts as there: above the servo's position resolution
# (0.09-0.2° per position value over Table 2) so the last step is not taken for arrival.
AT_TARGET_DEG = 0.3
# Samples on the way used for the speed fit: the last few before arrival.
APPROACH_SAMPLES = 12
MIN_FIT_SAMPLES = 3
# Position resolution assumed for the uncertainty (deg): one position value of Table 2.
POSITION_RESOLUTION_DEG = 0.2
ARRIVAL_METHOD = (f'constant-speed fit: a line through the last {APPROACH_SAMPLES} samples'
                  ' on the way (sampled at their joint_states stamps),'
                  ' intersected with the target; one sample: its distance over the commanded'
                  ' speed; bracketed by the samples; bracket middle when none was on the way')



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
