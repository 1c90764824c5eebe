"""What the driver core needs from a servo board (no rclpy, no I/O): the board interface.

The core (driver.py with targets.py, replies.py, tracking.py, report.py) is the same for
every board: limits, e-stop, the target queue, the device check, health, joint_states. What
a board's wire format decides (how a move becomes bytes, how a position is asked for and
answered, what a speed value means) sits behind this interface, one module per board
(sc16a.py today), so that another board is one new module implementing ``Board``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator, Protocol, Sequence

from snake_servo_driver.sync import MovePlan


class Written(bytes):
    """Bytes written to the device, with ``before`` and ``after``: the core's monotonic clock
    (s) around the write call, between which the device got them. A bytes object to every
    other reader (servo_commands)."""

    before: float
    after: float

    def __new__(cls, data: bytes, before: float, after: float) -> 'Written':
        chunk = super().__new__(cls, data)
        chunk.before, chunk.after = before, after
        return chunk


@dataclass(frozen=True)
class Reply:
    """A decoded position reply: the board's channel, its raw value and that as an angle (deg)."""

    channel: int
    value: int
    angle_deg: float


@dataclass(frozen=True)
class WrittenFrame:
    """A position frame found in written bytes: it acts ``end`` bytes after the chunk began."""

    end: int
    channel: int
    target_deg: float
    speed_deg_s: float


@dataclass(frozen=True)
class MoveGoal:
    """One joint's part of a move, board-neutral (deg, deg/s; ``start_at`` as in sync.JointGoal)."""

    name: str
    target_deg: float
    start_deg: float | None
    speed_deg_s: float | None
    start_at: Callable[[float], float] | None


class Board(Protocol):
    """A servo board on a byte stream: encoders, reply decoding and move planning."""

    name: str            # the /diagnostics task name
    request_bytes: int   # bytes of one position request (the most the core lets queue)
    reply_bytes: int     # bytes of one position reply

    def check_joint(self, name: str, limit_deg: float) -> None:
        """Error (a SafetyError) if ``name`` cannot be driven within ±``limit_deg``."""

    def check_target(self, name: str, angle_deg: float) -> None:
        """Error (a CalibrationError) if ``angle_deg`` cannot be commanded to joint ``name``."""

    def max_speed_deg_s(self, name: str) -> float:
        """Fastest speed joint ``name`` can be commanded (deg/s)."""

    def request(self, channel: int) -> bytes:
        """The bytes asking for ``channel``'s position."""

    def replies(self, data: bytes) -> list[Reply]:
        """Decode received bytes (any chunking) into complete, valid replies."""

    def errors(self) -> tuple[int, int, int]:
        """Decoder counters so far: (resyncs, garbage bytes, invalid replies)."""

    def reset(self) -> None:
        """Forget any partial reply (after a reconnect)."""

    def requests_in(self, data: bytes) -> Iterator[tuple[int, int]]:
        """(byte offset, channel) of each position request in written ``data``."""

    def frames_in(self, data: bytes) -> Iterator[WrittenFrame]:
        """Each position frame in written ``data``."""

    def plan(self, goals: Sequence[MoveGoal], mode: str, request_channels: Iterator[int],
             max_stretch: float, max_filler_bytes: int) -> MovePlan:
        """The bytes (burst and timed follow-ups) and predicted timing of one move."""
