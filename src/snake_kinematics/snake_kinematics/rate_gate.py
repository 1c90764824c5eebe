"""A rate limit for the node's outputs, on whatever clock the caller reads (no rclpy)."""

from __future__ import annotations

import math


class RateGate:
    """Lets an output through at most once per ``period_s`` (0 = always), in slots a whole period apart.

    Slots advance by a whole period from the last one, so a caller whose ticks jitter around
    the same period is not cut to every other tick; no two outputs come closer than half a
    period, and over any run there is at most one more than the period allows.
    """

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self._next_s = -math.inf

    def open(self, now_s: float) -> bool:
        """Whether an output may go out at now_s (s); if so, the slot is taken."""
        if now_s < self._next_s:
            return False
        self._next_s = max(self._next_s + self.period_s, now_s + 0.5 * self.period_s)
        return True
