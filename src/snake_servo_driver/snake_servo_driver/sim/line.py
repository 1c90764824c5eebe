"""The byte-timed serial line of the simulators (no I/O): one direction of a UART in explicit
time. Bytes queue back to back behind those still on the line, each complete one byte time
(10 bits at the baud rate, 8N1) after the one before; a device acts on a byte once it is complete.
"""

from __future__ import annotations

from collections import deque
from typing import Callable, Iterator

from snake_servo_driver.common import wire

# What a device model tells its listener as it happens: (kind, item); each model names its kinds.
Listener = Callable[[str, object], None]


class ByteLine:
    """One direction of the line: the bytes in flight with the time each is complete (s)."""

    def __init__(self, baud: int) -> None:
        self.byte_s = wire.byte_time_s(baud)
        self.pending: deque[tuple[float, int]] = deque()   # (t byte complete, byte)
        self.free_at = float('-inf')                       # when the last queued byte is complete

    def send(self, data: bytes, t: float, delay_s: float = 0.0) -> None:
        """Queue ``data``: its first byte starts ``delay_s`` after ``t`` or after the line is free, whichever is later."""
        if not data:
            return
        start = max(t, self.free_at) + delay_s
        for i, b in enumerate(data):
            self.pending.append((start + (i + 1) * self.byte_s, b))
        self.free_at = start + len(data) * self.byte_s

    def due(self, t: float) -> Iterator[tuple[float, int]]:
        """Take each (completion time, byte) complete by ``t``, in order."""
        while self.pending and self.pending[0][0] <= t:
            yield self.pending.popleft()

    def take(self, t: float) -> bytes:
        """The bytes complete by ``t``, taken off the line."""
        return bytes(b for _, b in self.due(t))

    def next_time(self) -> float | None:
        """When the next byte is complete (None if the line is idle)."""
        return self.pending[0][0] if self.pending else None

    def backlog_s(self, t: float) -> float:
        """Wire time (s) still needed at ``t`` for the bytes queued so far (0 when idle)."""
        return max(0.0, self.free_at - t)

    def clear(self) -> None:
        """Drop the bytes in flight (the port went away)."""
        self.pending.clear()
