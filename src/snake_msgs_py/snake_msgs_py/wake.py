"""Event-driven waking for nodes: a one-shot timer set to a time, and a rate limit.

A node that acts when a message arrives still needs a timer for what a rate limit held back:
``OneShot`` fires once at the time it was set to (steady clock, s) and then waits to be set
again, so a node with nothing due is not woken at all (a fixed-rate timer wakes it every
period, message or not). ``RateGate`` is the rate limit: at most one event per period.
A subscription that other nodes could flood goes through intake.py instead, which keeps the
flood out of the executor.
"""

from __future__ import annotations

import math
import time
from typing import Callable

from rclpy.callback_groups import CallbackGroup
from rclpy.node import Node

# Shortest delay a OneShot is set to (s): a due time already past fires at once, not in a loop.
MIN_DELAY_S = 0.0005


class OneShot:
    """A timer that calls ``callback()`` once at the steady-clock time (s) it was last set to."""

    def __init__(self, node: Node, callback: Callable[[], None],
                 callback_group: CallbackGroup | None = None) -> None:
        self._callback = callback
        self._timer = node.create_timer(1.0, self._fire, callback_group=callback_group,
                                        autostart=False)
        self.due_s: float | None = None   # when it fires (time.monotonic s); None: not set

    def set(self, due_s: float | None, now_s: float | None = None) -> None:
        """Fire at ``due_s`` (monotonic s; replaces an earlier setting); None: do not fire."""
        if due_s == self.due_s and due_s is not None:
            return   # already set to that (the node recomputes it after every callback)
        self._timer.cancel()
        self.due_s = due_s
        if due_s is None:
            return
        now = time.monotonic() if now_s is None else now_s
        self._timer.timer_period_ns = int(max(due_s - now, MIN_DELAY_S) * 1e9)
        self._timer.reset()

    def at_latest(self, due_s: float, now_s: float | None = None) -> None:
        """Fire at ``due_s`` unless it is already set to fire sooner."""
        if self.due_s is None or due_s < self.due_s:
            self.set(due_s, now_s)

    def _fire(self) -> None:
        self._timer.cancel()
        self.due_s = None
        self._callback()


class RateGate:
    """Lets an event through at most once per ``period_s`` (0 = always), in slots a whole period apart.

    Slots advance by a whole period from the last one, so events that jitter around the same
    period are not cut to every other one; no two come closer than half a period, and over
    any run there is at most one more than the period allows.
    """

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.next_s = -math.inf   # the next slot's time (s on the caller's clock)

    def open(self, now_s: float) -> bool:
        """Whether an event may pass at now_s (s); if so, the slot is taken."""
        if now_s < self.next_s:
            return False
        self.next_s = max(self.next_s + self.period_s, now_s + 0.5 * self.period_s)
        return True
