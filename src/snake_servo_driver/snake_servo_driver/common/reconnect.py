"""Reopening a lost device, as every board does it: exponential backoff and the state text
for /diagnostics (no rclpy, no I/O)."""

from __future__ import annotations

from typing import Callable

from snake_servo_driver.common.counters import Counters
from snake_servo_driver.errors import LinkError


class Backoff:
    """Exponential retry delay (s) between min_s and max_s, reset on success."""

    def __init__(self, min_s: float = 0.2, max_s: float = 2.0, factor: float = 2.0) -> None:
        self.min_s, self.max_s, self.factor = min_s, max_s, factor
        self.delay_s = min_s
        self.next_at = float('-inf')

    def due(self, now: float) -> bool:
        """True once the next attempt may be made."""
        return now >= self.next_at

    def failed(self, now: float) -> float:
        """Record a failed attempt; returns the delay until the next one (s)."""
        delay = self.delay_s
        self.next_at = now + delay
        self.delay_s = min(self.max_s, self.delay_s * self.factor)
        return delay

    def succeeded(self) -> None:
        """Record a success: the next failure retries after min_s."""
        self.delay_s = self.min_s
        self.next_at = float('-inf')


class Reconnect:
    """The reopen policy both boards share: backoff between attempts, the state text for
    /diagnostics, and the reconnect and link error counts."""

    def __init__(self, min_s: float, max_s: float) -> None:
        self.backoff = Backoff(min_s, max_s)
        self.state = 'not opened yet'
        self.ever_connected = False

    def try_open(self, open_: Callable[[], None], now: float, counters: Counters) -> bool:
        """Call ``open_`` if an attempt is due at ``now`` (s); True if the device just opened."""
        if not self.backoff.due(now):
            return False
        try:
            open_()
        except LinkError as err:
            delay = self.backoff.failed(now)
            self.state = f'{err}; retrying in {delay:.1f} s'
            return False
        self.backoff.succeeded()
        if self.ever_connected:
            counters.reconnects += 1
        self.ever_connected = True
        return True

    def opened(self, device: str, port: str) -> None:
        """Record the open: ``device`` is what ``port`` resolved to ('' if unknown)."""
        self.state = 'open' if device in ('', port) else f'open ({device})'

    def lost(self, err: LinkError, now: float, counters: Counters) -> None:
        """Record a connection lost at ``now`` (s) with ``err``; the next attempt after the backoff."""
        counters.link_errors += 1
        delay = self.backoff.failed(now)
        self.state = f'{err}; reopening in {delay:.1f} s'

    def restart(self) -> None:
        """Another device path: the next attempt is due at once."""
        self.backoff.succeeded()
        self.state = 'not opened yet'
