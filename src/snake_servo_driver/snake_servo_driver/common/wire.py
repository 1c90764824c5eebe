"""The serial line's timing, the same on both boards (8N1): the one place a byte's wire time is computed."""

from __future__ import annotations

from snake_servo_driver.errors import ProtocolError

# 8N1: start bit + 8 data bits + stop bit.
BITS_PER_BYTE = 10


def byte_time_s(baud: int) -> float:
    """Wire time of one byte in seconds at ``baud`` (8N1); ProtocolError unless ``baud`` > 0."""
    if baud <= 0:
        raise ProtocolError(f'baud rate must be positive, got {baud}')
    return BITS_PER_BYTE / baud


def wire_time_s(n_bytes: int, baud: int) -> float:
    """Wire time of ``n_bytes`` in seconds at ``baud`` (8N1)."""
    return n_bytes * byte_time_s(baud)
