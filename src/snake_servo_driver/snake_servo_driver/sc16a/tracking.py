"""Where the joints are between reports (board-neutral, no rclpy): the move plans sent, the
frames in effect per joint, and from them the estimates the planner and the reply checks use.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Callable

from snake_servo_driver.sc16a.arrival import MovePlan, PlannedFrame

# Reports further than this from the previous plan mean the servo is not following it
# (blocked, restarted, other hardware): plan the next move from the report instead.
TRUST_PLAN_DEG = 2.0


@dataclass
class Measurement:
    """A position report of one joint: t when it arrived, t_sample when the board read it (s).

    The board read the servo at some time in [t_sample, t_latest]: t_sample is the request's
    last byte on the wire, t_latest the arrival less the reply's own wire time. The checks
    allow for the whole interval. t_read is the best estimate in it (the estimates count
    from it): t_sample, moved on by how much later the reply came than the line allows (a
    board or a simulator on a busy machine that read the request late).
    """

    value: int
    angle_deg: float
    t: float
    t_sample: float = math.nan
    t_latest: float = math.nan
    t_read: float = math.nan

    def __post_init__(self) -> None:
        if math.isnan(self.t_sample):
            self.t_sample = self.t
        if math.isnan(self.t_latest) or self.t_latest < self.t_sample:
            self.t_latest = self.t_sample
        if math.isnan(self.t_read):
            self.t_read = self.t_sample
        self.t_read = min(max(self.t_read, self.t_sample), self.t_latest)


class MoveTracker:
    """The last two move plans and, per joint, the frames written (when each acts, its
    target and speed); times are the core's clock (s)."""

    def __init__(self) -> None:
        self.last_plan: MovePlan | None = None
        self.last_target_deg: dict[str, float] = {}
        self.last_target_t: float | None = None
        self.reset()

    def reset(self) -> None:
        """Forget the plans and frames (a new connection: the board may have restarted)."""
        self._frames: dict[str, PlannedFrame] = {}
        self._t0 = 0.0
        self._prev_frames: dict[str, PlannedFrame] = {}
        self._prev_t0 = 0.0
        # Per joint: (clock time the frame acts, target deg, speed deg/s).
        self.commanded: dict[str, deque[tuple[float, float, float]]] = {}

    def moved(self, plan: MovePlan, start: float, targets_deg: dict[str, float], now: float) -> None:
        """A move plan whose burst began at clock time ``start`` was written."""
        self.last_plan = plan
        self._prev_frames, self._prev_t0 = self._frames, self._t0
        self._t0 = start
        self._frames = {f.name: f for f in plan.frames}
        self.last_target_deg = targets_deg
        self.last_target_t = now

    def note_frame(self, name: str, t_act: float, target_deg: float, speed_deg_s: float) -> None:
        """A frame for joint ``name`` acts from ``t_act``."""
        self.commanded.setdefault(name, deque(maxlen=8)).append((t_act, target_deg, speed_deg_s))

    def hold(self, name: str, t: float, angle_deg: float) -> None:
        """Joint ``name`` was seen still at ``angle_deg`` since ``t`` (the start-up check)."""
        self.commanded[name] = deque([(t, angle_deg, 0.0)], maxlen=8)

    def forget(self, name: str) -> None:
        """The plan no longer says where joint ``name`` is (a confirmed jump)."""
        self._frames.pop(name, None)
        self._prev_frames.pop(name, None)
        self.commanded.pop(name, None)

    def predicted_deg(self, name: str, t: float) -> float | None:
        """Where the move plan acting at clock time t has the joint (deg; None if none)."""
        frame, t0 = self._frames.get(name), self._t0
        if t < t0:
            frame, t0 = self._prev_frames.get(name), self._prev_t0
        if frame is None:
            return None
        return frame.angle_at(t - t0)

    def estimate_deg(self, name: str, m: Measurement, t: float) -> float:
        """Joint ``name``'s angle at clock time ``t`` (deg) from its report ``m``: the report
        moved on by what the plan says the joint ran between the board reading it and ``t``.

        A report is up to a poll round old and each joint's age differs, so a pose of raw
        reports is skewed in time (a moving joint lags by speed × age). The plan's run is
        added only while the report agrees with the plan at its sample time (within
        TRUST_PLAN_DEG) and only while the plan still moves the joint: a servo that is
        blocked or stops short drifts off the plan and is shown where it was read, so a
        consumer waiting for arrival still sees it not arrive.

        The run counts from when the board read the servo (t_read): a board that answered
        late read it late, and counting from the request's time would put the joint ahead of
        where it is by speed × lateness, so a planner timing the next row by these estimates
        would send it before the joints arrive and redirect them short of the target.
        """
        then = self.predicted_deg(name, m.t_read)
        later = self.predicted_deg(name, t)
        if then is None or later is None or t <= m.t_read or abs(m.angle_deg - then) > TRUST_PLAN_DEG:
            return m.angle_deg
        return m.angle_deg + (later - then)

    def start_angle_deg(self, name: str, now: float, m: Measurement | None,
                        stale_after_s: float) -> tuple[float | None, Callable[[float], float] | None]:
        """Best estimate of where joint ``name`` is now (deg), and, while the previous plan
        still moves it, where it will be t s later (for planning the next move).

        A report is up to a poll round old, and the next target often comes while joints
        still finish their last degrees; the previous plan says where they are. The plan is
        trusted while the reports agree with it (within TRUST_PLAN_DEG at their time).
        """
        frame = self._frames.get(name)
        fresh = m if m is not None and now - m.t <= stale_after_s else None
        if frame is not None and frame.start_deg is not None:
            t = now - self._t0
            # Where the plan had the joint when the board read it (a report is up to a
            # round old when it arrives: at 9600 baud that alone can be 2° at full speed).
            at_report = None if fresh is None else frame.angle_at(fresh.t_read - self._t0)
            now_deg = frame.angle_at(t)
            trusted = fresh is None or (at_report is not None and abs(fresh.angle_deg - at_report) <= TRUST_PLAN_DEG)
            if trusted and now_deg is not None:
                moving = frame.arrival_s is not None and frame.arrival_s > t
                plan = frame

                def later(dt: float, now_deg: float = now_deg) -> float:
                    # Follow-ups not landed by now are dropped when the next move is sent.
                    a = plan.angle_at(t + dt, switch_cutoff=t)
                    return now_deg if a is None else a
                return now_deg, (later if moving else None)
        if fresh is not None:
            return fresh.angle_deg, None
        return self.last_target_deg.get(name), None
