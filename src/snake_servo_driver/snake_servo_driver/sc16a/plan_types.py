"""What a move plan is (no rclpy): one joint's goal, its planned frame, and the plan of a move.

The planners in sync.py make them; tracking.py and the driver read them. Angles in degrees,
speeds in deg/s, times in seconds from the moment the burst's first byte starts on the wire.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Callable

from snake_servo_driver.sc16a import motion
from snake_servo_driver.sc16a.calibration import JointCalibration


@dataclass(frozen=True)
class JointGoal:
    """One joint's part of a move: where it is, where it goes, the ideal speed (deg, deg/s)."""

    name: str
    channel: int
    calibration: JointCalibration
    target_deg: float
    start_deg: float | None = None
    speed_deg_s: float | None = None
    # Where the joint will be t s after the burst starts, if it is still moving (deg).
    start_at: Callable[[float], float] | None = None

    @functools.cached_property
    def aim_deg(self) -> float:
        """Where the rounded position value of the target points (deg), computed once."""
        cal = self.calibration
        return cal.angle_deg(cal.position_value(self.target_deg))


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
    start_deg: float | None = None  # where the joint was when planned
    target_deg: float = 0.0         # where its position value points (deg)
    speed_deg_s: float = 0.0        # speed of the first frame
    final_speed_deg_s: float = 0.0  # speed after the follow-up frame

    @property
    def arrival_s(self) -> float | None:
        """Predicted arrival time (None if the start angle was unknown)."""
        return None if self.travel_s is None else self.done_s + self.travel_s

    def angle_at(self, t: float, switch_cutoff: float = math.inf) -> float | None:
        """Where the plan has the joint ``t`` s after the burst began (deg; None if unknown);
        a follow-up landing after ``switch_cutoff`` is taken as never sent (a newer move
        replaces pending follow-ups)."""
        if self.start_deg is None:
            return None
        switch = self.switch_s if self.switch_s is not None and self.switch_s <= switch_cutoff else None
        run = motion.distance_deg(t - self.done_s, self.speed_deg_s,
                                  math.inf if switch is None else switch - self.done_s, self.final_speed_deg_s)
        return motion.toward(self.start_deg, self.target_deg, run)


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
