"""When the board sampled each joint, from the bytes the driver sent (servo_commands, no rclpy).

The driver publishes a joint_states once every joint has answered; each position is the
reply to that joint's latest position request whose reply (request and reply bytes) can have
come back by then. servo_commands holds the requests and the position+speed frames with
their send times, so the sampling time of each position and the time each frame reached the
board follow from the baud rate (the driver reports it on /diagnostics).
"""

from __future__ import annotations

import bisect
import math
from collections import deque

# SC16A position requests (SPEC §3): 0x40, 0x40|channel; the reply is 3 bytes.
REQUEST_MARKER = 0x40
REPLY_BYTES = 3
REPLY_MARGIN = 0.75
BITS_PER_BYTE = 10  # 8N1
DEFAULT_BAUD = 9600.0
REQUESTS_KEPT = 256


def joint_channel(name: str) -> int | None:
    """The SC16A channel of joint ``name`` (joint_i is channel i), None if it has no number."""
    tail = name.rsplit('_', 1)[-1]
    return int(tail) if tail.isdigit() else None


class SerialTiming:
    """Position requests and frames per channel, as sent (s since the bag's start)."""

    def __init__(self) -> None:
        self.requests: dict[int, list[float]] = {}
        self.frames: dict[int, deque[float]] = {}
        self.byte_s = BITS_PER_BYTE / DEFAULT_BAUD
        self.sample_times_from = 'joint_states stamps'

    def on_command(self, t: float, data: bytes) -> None:
        """servo_commands bytes sent at t (s): note when each request and frame went out."""
        for i in range(len(data) - 1):
            # Only a request starts with 0x40 itself; frames start 0x40|channel (SPEC §3).
            if data[i] == REQUEST_MARKER and data[i + 1] & REQUEST_MARKER:
                channel = data[i + 1] & 0x3F
                sent = self.requests.setdefault(channel, [])
                bisect.insort(sent, t + (i + 2) * self.byte_s)
                if len(sent) > 2 * REQUESTS_KEPT:
                    del sent[:REQUESTS_KEPT]
                self.sample_times_from = 'servo_commands'
            elif data[i] & REQUEST_MARKER and data[i] != REQUEST_MARKER and (
                    i == 0 or data[i - 1] != REQUEST_MARKER):
                # A position+speed frame 0x40|channel, pos_hi, pos_lo, speed.
                frames = self.frames.setdefault(data[i] & 0x3F, deque(maxlen=REQUESTS_KEPT))
                frames.append(t + (i + 4) * self.byte_s)

    def on_baudrate(self, baud: float) -> None:
        """The serial line's rate (from the driver's /diagnostics)."""
        if baud > 0:
            self.byte_s = BITS_PER_BYTE / baud

    def sample_time(self, name: str, stamp: float) -> float:
        """When the board sampled joint ``name``'s position that a joint_states at stamp holds (s).

        Without servo_commands, the stamp.
        """
        channel = joint_channel(name)
        sent = self.requests.get(channel) if channel is not None else None
        if not sent:
            return stamp
        # A request (stored as the time its last byte reached the board, when the board
        # samples) is answered REPLY_BYTES later; publish times lag the writes a little.
        latest = stamp - REPLY_MARGIN * REPLY_BYTES * self.byte_s
        k = bisect.bisect_right(sent, latest)
        return sent[k - 1] if k else stamp

    def last_frame(self, name: str, start: float, end: float) -> float:
        """When the last frame for joint ``name`` sent in [start, end) reached the board (s)."""
        channel = joint_channel(name)
        if channel is None:
            return -math.inf
        return max((f for f in self.frames.get(channel, ()) if start <= f < end),
                   default=-math.inf)
