"""The Cytron SC16A board behind the SC16A core (no rclpy, no I/O): SC16A frames, Table 3
speed values, 3-byte replies, and the arrival planner (arrival.py).

``Board`` is what the core (core.py with replies.py, tracking.py, report.py) needs from the
board's wire format: how a move becomes bytes, how a position is asked for and answered, what
a speed value means. ``SC16ABoard`` is its implementation; a test may hand the core another.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator, Protocol, Sequence

from snake_servo_driver.errors import SafetyError
from snake_servo_driver.sc16a import arrival, protocol
from snake_servo_driver.sc16a.calibration import Calibration
from snake_servo_driver.sc16a.plan_types import MovePlan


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
    """One joint's part of a move, board-neutral (deg, deg/s; ``start_at`` as in plan_types.JointGoal)."""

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

    @property
    def partial_bytes(self) -> int:
        """Bytes of a reply received so far whose rest has not come yet."""

    def requests_in(self, data: bytes) -> Iterator[tuple[int, int]]:
        """(byte offset, channel) of each position request in written ``data``."""

    def frames_in(self, data: bytes) -> Iterator[WrittenFrame]:
        """Each position frame in written ``data``."""

    def plan(self, goals: Sequence[MoveGoal], mode: str, request_channels: Iterator[int],
             max_stretch: float, max_filler_bytes: int) -> MovePlan:
        """The bytes (burst and timed follow-ups) and predicted timing of one move."""


class SC16ABoard:
    """The SC16A: one channel (1–32) per joint, calibration per joint (Tables 2 and 3)."""

    name = 'SC16A servo board'
    request_bytes = protocol.REQUEST_BYTES
    reply_bytes = protocol.REPLY_BYTES

    def __init__(self, joint_names: Sequence[str], channels: Sequence[int], calibration: Calibration,
                 baudrate: int) -> None:
        if len(channels) != len(joint_names):
            raise SafetyError(f'{len(channels)} channels for {len(joint_names)} joints; expected one per joint')
        for name, ch in zip(joint_names, channels):
            if not protocol.CHANNEL_MIN <= ch <= protocol.CHANNEL_MAX:
                raise SafetyError(f'{name} channel {ch} is outside {protocol.CHANNEL_MIN}–{protocol.CHANNEL_MAX}')
        if len(set(channels)) != len(channels):
            raise SafetyError(f'channels {list(channels)} repeat a channel; expected one servo per joint')
        self.calibration = calibration
        self.baudrate = baudrate
        self._channels = dict(zip(joint_names, channels))
        self._names = dict(zip(channels, joint_names))
        self._decoder = protocol.ReplyDecoder()

    def check_joint(self, name: str, limit_deg: float) -> None:
        """SafetyError if ±``limit_deg`` reaches beyond joint ``name``'s calibrated range."""
        lo, hi = self.calibration[name].angle_range_deg
        if -limit_deg < lo - 1e-9 or limit_deg > hi + 1e-9:
            raise SafetyError(f'{name}: limit ±{limit_deg}° is outside its calibrated range {lo}…{hi}°')

    def check_target(self, name: str, angle_deg: float) -> None:
        """CalibrationError if ``angle_deg`` maps outside the position values 0–1463."""
        self.calibration[name].position_value(angle_deg)

    def max_speed_deg_s(self, name: str) -> float:
        """Top of joint ``name``'s speed table (deg/s)."""
        return self.calibration[name].max_speed_deg_s

    def request(self, channel: int) -> bytes:
        """The 2-byte position request."""
        return protocol.encode_request(channel)

    def replies(self, data: bytes) -> list[Reply]:
        """3-byte replies of driven channels, with their calibrated angle."""
        out = []
        for r in self._decoder.feed(data):
            name = self._names.get(r.channel)
            angle = self.calibration[name].angle_deg(r.position) if name is not None else float('nan')
            out.append(Reply(r.channel, r.position, angle))
        return out

    def errors(self) -> tuple[int, int, int]:
        """(resyncs, garbage bytes, invalid replies) of the reply decoder."""
        d = self._decoder
        return d.resyncs, d.garbage_bytes, d.invalid

    def reset(self) -> None:
        """Forget a partial reply."""
        self._decoder.reset()

    @property
    def partial_bytes(self) -> int:
        """Bytes of a reply received so far whose rest has not come yet."""
        return self._decoder.pending

    def requests_in(self, data: bytes) -> Iterator[tuple[int, int]]:
        """(offset, channel) of the position requests in written ``data``."""
        for end, item in protocol.commands_in(data):
            if isinstance(item, protocol.PositionRequest):
                yield end - protocol.REQUEST_BYTES, item.channel

    def frames_in(self, data: bytes) -> Iterator[WrittenFrame]:
        """The position frames of driven channels in written ``data``."""
        for end, item in protocol.commands_in(data):
            if isinstance(item, protocol.PositionFrame):
                name = self._names.get(item.channel)
                if name is not None:
                    cal = self.calibration[name]
                    yield WrittenFrame(end, item.channel, cal.angle_deg(item.position),
                                       cal.speed_deg_s(item.speed))

    def plan(self, goals: Sequence[MoveGoal], mode: str, request_channels: Iterator[int],
             max_stretch: float, max_filler_bytes: int) -> MovePlan:
        """The SC16A frames of one move: synchronised (arrival.plan_synchronised) or the paper's way."""
        joint_goals = [arrival.JointGoal(g.name, self._channels[g.name], self.calibration[g.name], g.target_deg,
                                      g.start_deg, g.speed_deg_s, g.start_at) for g in goals]
        if mode == 'paper':
            return arrival.plan_paper(joint_goals, self.baudrate)
        return arrival.plan_synchronised(joint_goals, self.baudrate, request_channels, max_stretch,
                                      max_filler_bytes)

