"""Motion profiles of a simulated Dynamixel X servo: velocity-based and time-based trapezoids.

Units: positions in pulses (4096 per turn, float), velocities in pulses/s, accelerations in
pulses/s², times in seconds of the simulator's clock. A profile is a short chain of
constant-acceleration segments from the present position and velocity to the goal, so
positions and arrival times are exact, not sampled.

Velocity-based (Drive Mode bit 2 clear), after the e-manual's profile description: cruise at
v_max, ramps at a_max; a_max infinite is the rectangular profile, a distance too short to
reach v_max gives a triangle. A new goal while moving keeps the present velocity (velocity
override): moving away or too fast to stop in time, the servo first brakes to rest.
Time-based (bit 2 set): the move takes exactly ``move_s`` with ramps of ``ramp_s`` (at most
half of ``move_s``); with a present velocity v0 the first ramp goes from v0 to the cruise
velocity, so the arrival time stays ``move_s`` after the command (a simulator choice: the
e-manual does not say how its firmware overrides a time-based profile).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from snake_servo_driver.dynamixel.table import (PROFILE_TYPE_RECTANGULAR, PROFILE_TYPE_STEP,
                                          PROFILE_TYPE_TRAPEZOIDAL, PROFILE_TYPE_TRIANGULAR)

INF = math.inf


@dataclass(frozen=True, slots=True)
class Segment:
    """Constant acceleration ``a`` from (t0, p0, v0) for ``duration`` s."""

    t0: float
    p0: float
    v0: float
    a: float
    duration: float

    def position(self, t: float) -> float:
        """Position (pulses) at ``t`` within the segment."""
        dt = t - self.t0
        return self.p0 + self.v0 * dt + 0.5 * self.a * dt * dt

    def velocity(self, t: float) -> float:
        """Velocity (pulses/s) at ``t`` within the segment."""
        return self.v0 + self.a * (t - self.t0)


@dataclass(frozen=True)
class Profile:
    """A planned move: segments from t_start, ending at rest on ``target`` at t_end."""

    t_start: float
    start: float
    target: float
    segments: tuple[Segment, ...]
    kind: int        # PROFILE_TYPE_* bits of Moving Status(123)

    @property
    def t_end(self) -> float:
        """Arrival time (s)."""
        if not self.segments:
            return self.t_start
        last = self.segments[-1]
        return last.t0 + last.duration

    def _segment(self, t: float) -> Segment | None:
        if t >= self.t_end:
            return None
        for s in self.segments:
            if t < s.t0 + s.duration:
                return s
        return None

    def position(self, t: float) -> float:
        """Position (pulses) at ``t`` (the start before t_start, the target after t_end)."""
        if t <= self.t_start:
            return self.start
        s = self._segment(t)
        return self.target if s is None else s.position(t)

    def velocity(self, t: float) -> float:
        """Velocity (pulses/s) at ``t`` (0 after arrival)."""
        if t < self.t_start:
            return 0.0
        s = self._segment(t)
        return 0.0 if s is None else s.velocity(t)

    def acceleration(self, t: float) -> float:
        """Acceleration (pulses/s²) at ``t`` (0 after arrival)."""
        s = self._segment(t) if t >= self.t_start else None
        return 0.0 if s is None else s.a


def at_rest(t: float, position: float) -> Profile:
    """A servo holding ``position`` from ``t``."""
    return Profile(t, position, position, (), PROFILE_TYPE_STEP)


def _chain(t: float, p: float, pieces: list[tuple[float, float, float]]) -> tuple[Segment, ...]:
    """Segments from (v0, a, duration) pieces, each starting where the previous one ended."""
    out = []
    for v0, a, dur in pieces:
        if dur <= 0.0:
            continue
        seg = Segment(t, p, v0, a, dur)
        out.append(seg)
        t += dur
        p = seg.position(t)
    return tuple(out)


def _from_rest(d: float, v_max: float, a_max: float) -> tuple[list[tuple[float, float, float]], int]:
    """Pieces (signed, direction +1) covering distance d >= 0 from rest, and the profile type."""
    if d <= 0.0:
        return [], PROFILE_TYPE_STEP
    if a_max == INF:
        return [(v_max, 0.0, d / v_max)], PROFILE_TYPE_RECTANGULAR
    vp = min(v_max, math.sqrt(a_max * d))
    cruise = max(0.0, d - vp * vp / a_max)
    kind = PROFILE_TYPE_TRIANGULAR if vp < v_max else PROFILE_TYPE_TRAPEZOIDAL
    return [(0.0, a_max, vp / a_max), (vp, 0.0, cruise / vp), (vp, -a_max, vp / a_max)], kind


def _flip(pieces: list[tuple[float, float, float]], s: float) -> list[tuple[float, float, float]]:
    return [(s * v, s * a, dur) for v, a, dur in pieces]


def velocity_profile(t: float, p0: float, v0: float, target: float, v_max: float,
                     a_max: float) -> Profile:
    """Velocity-based profile from (p0, v0) at ``t`` to rest on ``target``; v_max > 0, a_max > 0 or INF."""
    if v_max <= 0.0 or a_max <= 0.0:
        raise ValueError(f'v_max {v_max} and a_max {a_max} must be positive (or inf)')
    dist = target - p0
    if v_max == INF:
        return Profile(t, p0, target, (), PROFILE_TYPE_STEP)
    s = 1.0 if dist > 0 or (dist == 0 and v0 < 0) else -1.0
    d, u = abs(dist), v0 * s       # distance and present velocity along the move
    pieces: list[tuple[float, float, float]] = []
    if a_max == INF or u == 0.0:
        rest, kind = _from_rest(d, v_max, a_max)
        pieces = _flip(rest, s)
    elif u < 0.0 or u * u / (2 * a_max) > d:
        # Moving away, or too fast to stop before the goal: brake to rest first, then go back.
        brake = abs(u) / a_max
        acc = -math.copysign(a_max, u)
        travelled = u * brake + 0.5 * acc * brake * brake           # along s
        pieces = _flip([(u, acc, brake)], s)
        remaining = d - travelled
        rest, kind = _from_rest(abs(remaining), v_max, a_max)
        pieces += _flip(rest, s if remaining >= 0 else -s)
    else:
        vp = min(v_max, math.sqrt(a_max * d + u * u / 2))
        t1 = abs(vp - u) / a_max
        d1 = (u + vp) / 2 * t1
        d3 = vp * vp / (2 * a_max)
        cruise = max(0.0, d - d1 - d3)
        kind = PROFILE_TYPE_TRIANGULAR if vp < v_max else PROFILE_TYPE_TRAPEZOIDAL
        pieces = _flip([(u, a_max if vp >= u else -a_max, t1), (vp, 0.0, cruise / vp),
                        (vp, -a_max, vp / a_max)], s)
    return Profile(t, p0, target, _chain(t, p0, pieces), kind)


def time_profile(t: float, p0: float, v0: float, target: float, move_s: float, ramp_s: float) -> Profile:
    """Time-based profile: at rest on ``target`` exactly ``move_s`` after ``t``, ramps ``ramp_s``."""
    if move_s <= 0.0:
        raise ValueError(f'move time {move_s} s must be positive')
    ramp = min(max(ramp_s, 0.0), move_s / 2)
    dist = target - p0
    if ramp == 0.0:
        pieces = [(dist / move_s, 0.0, move_s)]
        kind = PROFILE_TYPE_RECTANGULAR
    else:
        vp = (dist - v0 * ramp / 2) / (move_s - ramp)
        pieces = [(v0, (vp - v0) / ramp, ramp), (vp, 0.0, move_s - 2 * ramp), (vp, -vp / ramp, ramp)]
        kind = PROFILE_TYPE_TRIANGULAR if 2 * ramp >= move_s else PROFILE_TYPE_TRAPEZOIDAL
    if dist == 0.0 and v0 == 0.0:
        return Profile(t, p0, target, (), PROFILE_TYPE_STEP)
    return Profile(t, p0, target, _chain(t, p0, pieces), kind)
