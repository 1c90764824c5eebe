"""Dynamixel Protocol 2.0 framing (device side of the simulator): CRC-16, byte stuffing, packets.

Packet: ``FF FF FD 00 | ID | LEN_L LEN_H | INST | params... | CRC_L CRC_H`` with LEN counting
instruction, parameters and CRC; a status packet's first parameter is the error byte. In
instruction+parameters, every ``FF FF FD`` is sent as ``FF FF FD FD`` (stuffing); LEN and the
CRC cover the stuffed bytes. CRC-16 with polynomial 0x8005, initial value 0, no reflection.
Source: ROBOTIS e-manual, docs/en/dxl/protocol2.md and docs/en/dxl/crc.md.

The decoder is a byte-at-a-time state machine: constant work per byte, at most MAX_LENGTH
bytes buffered, a packet whose length field is impossible or whose CRC fails is dropped and
the search for the next header resumes, and a packet stalled for longer than ``gap_s`` is
abandoned (the host gave up on it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

from snake_servo_driver.errors import DxlError

HEADER = b'\xff\xff\xfd\x00'
INST_PING = 0x01
INST_READ = 0x02
INST_WRITE = 0x03
INST_REBOOT = 0x08
INST_STATUS = 0x55
INST_SYNC_READ = 0x82
INST_SYNC_WRITE = 0x83
# Packet bytes before the length field's payload: header(4) + ID + LEN(2).
PREFIX_BYTES = 7
MIN_LENGTH = 3        # instruction + CRC
MAX_LENGTH = 1017     # LEN of the SDK's largest packet (1024 bytes in all)
PACKET_GAP_S = 0.02   # a packet whose next byte is later than this is abandoned


def _crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x8005) if c & 0x8000 else (c << 1)
        table.append(c & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes | bytearray, crc: int = 0) -> int:
    """Protocol 2.0 CRC-16 (poly 0x8005) of ``data``, continuing from ``crc``."""
    for b in data:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes | bytearray) -> bytes:
    """``body`` (instruction and parameters) with FD appended after every FF FF FD."""
    out = bytearray()
    for b in body:
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes | bytearray) -> bytes:
    """Inverse of stuff(): drops the FD that follows each FF FF FD."""
    out = bytearray()
    i = 0
    n = len(body)
    while i < n:
        b = body[i]
        out.append(b)
        if b == 0xFD and i + 1 < n and body[i + 1] == 0xFD and len(out) >= 3 \
                and out[-3] == 0xFF and out[-2] == 0xFF:
            i += 1
        i += 1
    return bytes(out)


def build_packet(dxl_id: int, instruction: int, params: bytes = b'') -> bytes:
    """A whole packet (header, stuffing, length, CRC) for ``instruction`` with ``params``."""
    if not 0 <= dxl_id <= 0xFE or dxl_id == 0xFD:
        raise DxlError(f'packet ID {dxl_id} is outside 0–252 or the broadcast ID 254')
    body = stuff(bytes((instruction,)) + params)
    length = len(body) + 2
    if length > MAX_LENGTH:
        raise DxlError(f'packet length {length} exceeds {MAX_LENGTH}')
    head = HEADER + bytes((dxl_id, length & 0xFF, length >> 8))
    crc = crc16(head + body)
    return head + body + bytes((crc & 0xFF, crc >> 8))


def build_status(dxl_id: int, error: int, params: bytes = b'') -> bytes:
    """A status packet from ``dxl_id`` with ``error`` byte and ``params``."""
    return build_packet(dxl_id, INST_STATUS, bytes((error & 0xFF,)) + params)


@dataclass(frozen=True, slots=True)
class Packet:
    """One received packet, parameters unstuffed; crc_ok False if its CRC did not match."""

    dxl_id: int
    instruction: int
    params: bytes
    crc_ok: bool = True


class PacketDecoder:
    """Streaming decoder of Protocol 2.0 packets from a byte stream with garbage."""

    def __init__(self, gap_s: float = PACKET_GAP_S) -> None:
        self.gap_s = gap_s
        self.garbage_bytes = 0
        self.bad_length = 0
        self.crc_errors = 0
        self.abandoned = 0
        self.packets = 0
        self.reset()

    def reset(self) -> None:
        """Forget any partial packet (the line went away)."""
        self._buf = bytearray()     # current packet from the header on
        self._need = 0              # bytes still expected after the length field (0: in header/prefix)
        self._last_t = float('-inf')

    def feed_byte(self, b: int, t: float = 0.0) -> Packet | None:
        """One byte that completed at ``t``; returns a packet when its last byte arrives."""
        buf = self._buf
        if buf and t - self._last_t > self.gap_s:
            if len(buf) >= len(HEADER):
                self.abandoned += 1
            self.garbage_bytes += len(buf)
            buf.clear()
            self._need = 0
        self._last_t = t
        if len(buf) < len(HEADER):
            self._hunt(b)
            return None
        buf.append(b)
        if len(buf) < PREFIX_BYTES:
            return None
        if len(buf) == PREFIX_BYTES:
            length = buf[5] | (buf[6] << 8)
            if not MIN_LENGTH <= length <= MAX_LENGTH or buf[4] in (0xFD, 0xFF):
                self.bad_length += 1
                self.garbage_bytes += len(buf)
                buf.clear()
                return None
            self._need = length
            return None
        self._need -= 1
        if self._need:
            return None
        return self._finish()

    def feed(self, data: bytes | bytearray, t: float = 0.0) -> list[Packet]:
        """Every packet completed by ``data`` (all bytes taken as complete at ``t``)."""
        out = []
        for b in data:
            p = self.feed_byte(b, t)
            if p is not None:
                out.append(p)
        return out

    def _hunt(self, b: int) -> None:
        """Match HEADER byte by byte; on a mismatch keep only what can still start a header."""
        buf = self._buf
        buf.append(b)
        n = len(buf)
        if buf[n - 1] == HEADER[n - 1]:
            return
        # HEADER starts FF FF, so only trailing FFs (at most two) can begin the next one.
        keep = 0
        if b == 0xFF:
            keep = 2 if n >= 2 and buf[n - 2] == 0xFF else 1
        self.garbage_bytes += n - keep
        del buf[:n - keep]

    def _finish(self) -> Packet:
        raw = bytes(self._buf)
        self._buf.clear()
        crc = raw[-2] | (raw[-1] << 8)
        ok = crc16(raw[:-2]) == crc
        self.packets += 1
        if not ok:
            self.crc_errors += 1
        body = unstuff(raw[PREFIX_BYTES:-2])
        return Packet(raw[4], body[0], body[1:], ok)


def packets_in(data: bytes) -> Iterator[tuple[int, Packet]]:
    """(end, packet) for every packet in host->bus ``data`` (a packet completes with byte
    ``end`` - 1): the parser of written bytes for the simulator and the bag review."""
    decoder = PacketDecoder()
    for i, b in enumerate(data):
        p = decoder.feed_byte(b)
        if p is not None:
            yield i + 1, p


def sync_write_blocks(params: bytes) -> tuple[int, int, list[tuple[int, bytes]]] | None:
    """(address, length, [(ID, data), ...]) of a Sync Write's parameters; None if malformed
    (no servo could tell which bytes are its own)."""
    if len(params) < 4:
        return None
    address, length = params[0] | params[1] << 8, params[2] | params[3] << 8
    block = length + 1
    body = params[4:]
    if length == 0 or len(body) % block:
        return None
    return address, length, [(body[k], body[k + 1:k + block]) for k in range(0, len(body), block)]
