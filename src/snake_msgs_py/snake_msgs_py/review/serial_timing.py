"""When each position frame reached the board, from the bytes the driver sent (servo_commands, no rclpy).

servo_commands holds the SC16A position+speed frames with their send times, so the time
each frame reached the board follows from the baud rate (the driver reports it on
/diagnostics). Sample times need no such reconstruction: the driver publishes every
joint_states position at its header stamp (each board report moved on by its move plan to
the stamp; a servo off its plan is shown as read), so the stamp is the sample time of
every joint.
"""

from __future__ import annotations

import math
from collections import deque

# SC16A position requests (docs/design.md#sc16a-protocol) are 0x40, 0x40|channel; frames start 0x40|channel.
REQUEST_MARKER = 0x40
BITS_PER_BYTE = 10  # 8N1
DEFAULT_BAUD = 9600.0
FRAMES_KEPT = 256


def joint_channel(name: str) -> int | None:
    """The SC16A channel of joint ``name`` (joint_i is channel i), None if it has no number."""
    tail = name.rsplit('_', 1)[-1]
    return int(tail) if tail.isdigit() else None


class SerialTiming:
    """Position frames per channel, as they reached the board (s since the bag's start)."""

    def __init__(self) -> None:
        self.frames: dict[int, deque[float]] = {}
        self.byte_s = BITS_PER_BYTE / DEFAULT_BAUD

    def on_command(self, t: float, data: bytes) -> None:
        """servo_commands bytes sent at t (s): note when each frame reached the board."""
        for i in range(len(data) - 1):
            if data[i] == REQUEST_MARKER and data[i + 1] & REQUEST_MARKER:
                continue   # a position request, not a frame
            if data[i] & REQUEST_MARKER and data[i] != REQUEST_MARKER and (
                    i == 0 or data[i - 1] != REQUEST_MARKER):
                # A position+speed frame 0x40|channel, pos_hi, pos_lo, speed.
                frames = self.frames.setdefault(data[i] & 0x3F, deque(maxlen=FRAMES_KEPT))
                frames.append(t + (i + 4) * self.byte_s)

    def on_baudrate(self, baud: float) -> None:
        """The serial line's rate (from the driver's /diagnostics)."""
        if baud > 0:
            self.byte_s = BITS_PER_BYTE / baud

    def last_frame(self, name: str, start: float, end: float) -> float:
        """When the last frame for joint ``name`` sent in [start, end) reached the board (s)."""
        channel = joint_channel(name)
        if channel is None:
            return -math.inf
        return max((f for f in self.frames.get(channel, ()) if start <= f < end),
                   default=-math.inf)
