"""Cytron SC16A serial protocol (docs/design.md#sc16a-protocol): frame encoders and streaming decoders, no I/O.

Host -> board: position+speed frame ``0x40|ch, pos>>6, pos&0x3F, speed`` and position
request ``0x40, 0x40|ch``. Board -> host: reply ``0x40|ch, pos>>6, pos&0x3F``. Only the
first byte of a frame has bit 6 set (the request's channel byte is the one exception, and
it follows the ``0x40`` marker), so decoders resynchronise on bit 6 after garbage.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

from snake_servo_driver.errors import ProtocolError

CHANNEL_MIN = 1
CHANNEL_MAX = 32
POSITION_MIN = 0
POSITION_MAX = 1463
# 0 means "no speed control" (servo oscillates): never sent, so the encoder refuses it.
SPEED_MIN = 1
SPEED_MAX = 63

START_BIT = 0x40
DATA_MASK = 0x3F
REQUEST_MARKER = 0x40

FRAME_BYTES = 4
REQUEST_BYTES = 2
REPLY_BYTES = 3


def _check(name: str, value: int, low: int, high: int) -> int:
    if type(value) is int and low <= value <= high:
        return value   # the planner's case, several times per frame: no conversions
    if isinstance(value, bool) or int(value) != value:
        raise ProtocolError(f'{name} must be an integer, got {value!r}')
    value = int(value)
    if not low <= value <= high:
        raise ProtocolError(f'{name} {value} is outside {low}–{high}')
    return value


def encode_position(channel: int, position: int, speed: int) -> bytes:
    """The 4-byte position+speed frame (position 0–1463, speed value 1–63)."""
    channel = _check('channel', channel, CHANNEL_MIN, CHANNEL_MAX)
    position = _check('position', position, POSITION_MIN, POSITION_MAX)
    speed = _check('speed value', speed, SPEED_MIN, SPEED_MAX)
    return bytes((START_BIT | channel, position >> 6, position & DATA_MASK, speed))


def encode_request(channel: int) -> bytes:
    """The 2-byte position request for ``channel``."""
    channel = _check('channel', channel, CHANNEL_MIN, CHANNEL_MAX)
    return bytes((REQUEST_MARKER, START_BIT | channel))


def encode_reply(channel: int, position: int) -> bytes:
    """The board's 3-byte position reply (used by the board simulator)."""
    channel = _check('channel', channel, CHANNEL_MIN, CHANNEL_MAX)
    position = _check('position', position, POSITION_MIN, POSITION_MAX)
    return bytes((START_BIT | channel, position >> 6, position & DATA_MASK))


@dataclass(frozen=True)
class PositionFrame:
    """A decoded host->board position+speed frame (speed may be 0 if a host sent it)."""

    channel: int
    position: int
    speed: int


@dataclass(frozen=True)
class PositionRequest:
    """A decoded host->board position request."""

    channel: int


@dataclass(frozen=True)
class PositionReply:
    """A decoded board->host position reply."""

    channel: int
    position: int


class _StreamDecoder:
    """Byte-at-a-time decoder state shared by both directions, with error counters."""

    def __init__(self) -> None:
        self._buf: list[int] = []
        self.garbage_bytes = 0   # bytes dropped outside any frame
        self.resyncs = 0         # partial frames cut by a new start byte or bad byte
        self.invalid = 0         # complete frames with out-of-range fields

    def reset(self) -> None:
        """Forget any partial frame (after a reconnect)."""
        self._buf = []

    @property
    def pending(self) -> int:
        """Bytes of a partial frame held."""
        return len(self._buf)

    def _drop_partial(self) -> None:
        if self._buf:
            self.resyncs += 1
            self._buf = []


class ReplyDecoder(_StreamDecoder):
    """Streaming decoder of 3-byte replies; resynchronises on bit 6."""

    def __init__(self) -> None:
        super().__init__()
        self.replies = 0

    def feed(self, data: bytes) -> list[PositionReply]:
        """Decode ``data`` (any chunking); returns the complete valid replies in order."""
        out: list[PositionReply] = []
        for b in data:
            if b & 0x80:
                self._drop_partial()
                self.garbage_bytes += 1
            elif b & START_BIT:
                self._drop_partial()
                self._buf = [b]
            elif not self._buf:
                self.garbage_bytes += 1
            else:
                self._buf.append(b)
                if len(self._buf) == REPLY_BYTES:
                    first, high, low = self._buf
                    self._buf = []
                    channel = first & DATA_MASK
                    position = (high << 6) | low
                    if CHANNEL_MIN <= channel <= CHANNEL_MAX and position <= POSITION_MAX:
                        self.replies += 1
                        out.append(PositionReply(channel, position))
                    else:
                        self.invalid += 1
        return out


class CommandDecoder(_StreamDecoder):
    """Streaming decoder of host->board frames and requests (the board side)."""

    def __init__(self) -> None:
        super().__init__()
        self.frames = 0
        self.requests = 0

    def feed_byte(self, b: int) -> PositionFrame | PositionRequest | None:
        """Decode one byte; returns a frame or request when one completes."""
        buf = self._buf
        if b & 0x80:
            self._drop_partial()
            self.garbage_bytes += 1
            return None
        if b & START_BIT:
            if buf and buf[0] == REQUEST_MARKER and len(buf) == 1:
                self._buf = []
                channel = b & DATA_MASK
                if CHANNEL_MIN <= channel <= CHANNEL_MAX:
                    self.requests += 1
                    return PositionRequest(channel)
                self.invalid += 1
                return None
            self._drop_partial()
            self._buf = [b]
            return None
        if not buf:
            self.garbage_bytes += 1
            return None
        if buf[0] == REQUEST_MARKER:
            # A request marker followed by a data byte: neither frame nor request.
            self._drop_partial()
            self.garbage_bytes += 1
            return None
        buf.append(b)
        if len(buf) < FRAME_BYTES:
            return None
        first, high, low, speed = buf
        self._buf = []
        channel = first & DATA_MASK
        position = (high << 6) | low
        if CHANNEL_MIN <= channel <= CHANNEL_MAX and position <= POSITION_MAX:
            self.frames += 1
            return PositionFrame(channel, position, speed)
        self.invalid += 1
        return None

    def feed(self, data: bytes) -> list[PositionFrame | PositionRequest]:
        """Decode ``data`` (any chunking); returns complete frames and requests in order."""
        out = []
        for b in data:
            item = self.feed_byte(b)
            if item is not None:
                out.append(item)
        return out


def commands_in(data: bytes) -> Iterator[tuple[int, PositionFrame | PositionRequest]]:
    """(end, item) for every frame and request in host->board ``data``: the item completes
    with byte ``end`` - 1 (the board acts when that byte has arrived). The one parser of
    written bytes, for the driver, the simulator and the bag review alike."""
    decoder = CommandDecoder()
    for i, b in enumerate(data):
        item = decoder.feed_byte(b)
        if item is not None:
            yield i + 1, item
