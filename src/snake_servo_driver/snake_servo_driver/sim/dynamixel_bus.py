"""A Dynamixel Protocol 2.0 bus of simulated X servos in explicit time (no I/O): dxl_sim's core.

Bytes fed in take their wire time (line.ByteLine: 10 bits each at the bus baud rate); an instruction acts
when its last byte has arrived. Replies follow docs/en/dxl/protocol2.md: Ping always answers
(a broadcast Ping from every servo, in ID order); Read and Sync Read answer at Status Return
Level 1 or 2, Write and Reboot at 2; nothing else on the broadcast ID; Sync Read answers in the
order of its ID list. A status packet leaves the servo's Return Delay Time after the line is
free (after the instruction, or after the previous servo's status packet in a Sync Read) and
then takes its wire time. A servo answers only if its Baud Rate(8) code is the bus rate's.
After Reboot a servo is deaf for ``boot_s``. A Write of Status Return Level answers at the
new level. Faults are switches per ID: silent (never answers), bad_crc (its status packets
carry a wrong CRC); hardware errors go through DxlServo.inject_hardware_error. Not modelled:
half-duplex collisions (a host talking over a status packet), Fast Sync Read, Bulk Read/Write,
Reg Write/Action, Factory Reset (unicast: instruction error; broadcast: ignored).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable

from snake_servo_driver.dynamixel import packet as pkt
from snake_servo_driver.dynamixel import table as tbl
from snake_servo_driver.errors import DxlError
from snake_servo_driver.sim.line import ByteLine, Listener
from snake_servo_driver.sim.dynamixel_servo import DxlMove, DxlServo

BOOT_S = 0.05   # a rebooting servo is deaf this long (the e-manual gives no figure)

# What the bus tells its listener (line.Listener): ('arrival', DxlMove) once a move is over,
# ('status', (t, id, error)) per status packet queued.


@dataclass
class DxlFaults:
    """Fault switches by servo ID."""

    silent: set[int] = field(default_factory=set)
    bad_crc: set[int] = field(default_factory=set)


class DxlBus:
    """Servos on one bus: byte timing both ways, instruction dispatch, faults."""

    def __init__(self, ids: Iterable[int] = (1, 2, 3, 4), baud: int = tbl.DEFAULT_BAUD,
                 model: tbl.Model = tbl.XL430_W250, faults: DxlFaults | None = None,
                 boot_s: float = BOOT_S, position: int = tbl.POSITION_CENTER,
                 listener: Listener | None = None) -> None:
        ids = list(ids)
        if not ids or len(set(ids)) != len(ids) or not all(0 <= i <= tbl.MAX_ID for i in ids):
            raise DxlError(f'servo IDs {ids} must be distinct, within 0–{tbl.MAX_ID}, at least one')
        self.baud = baud
        self.baud_code = tbl.baud_code(baud)
        self._rx = ByteLine(baud)   # host -> servos
        self._tx = ByteLine(baud)   # servos -> host
        self.byte_s = self._rx.byte_s
        self.faults = faults if faults is not None else DxlFaults()
        self.boot_s = boot_s
        self.listener = listener
        self.servos = [DxlServo(i, model, position, listener=self._arrived) for i in ids]
        for s in self.servos:
            s.table[tbl.BAUD_RATE.address] = self.baud_code
        self.decoder = pkt.PacketDecoder()
        self.counts = {'packets': 0, 'crc_errors': 0, 'status': 0, 'arrivals': 0, 'superseded': 0}
        self._deaf_until: dict[int, float] = {}   # index in servos -> end of its reboot

    # ---- line ----------------------------------------------------------------------------
    def feed(self, data: bytes, t: float) -> None:
        """Bytes that reached the bus at ``t`` (each then takes its wire time)."""
        self._rx.send(data, t)

    def advance(self, t: float) -> bytes:
        """Act on every byte complete by ``t``; returns status bytes whose wire time ended by ``t``."""
        for t_byte, b in self._rx.due(t):
            packet = self.decoder.feed_byte(b, t_byte)
            if packet is not None:
                self._handle(packet, t_byte)
        for s in self.servos:
            s.update(t)
        return self._tx.take(t)

    def next_event_time(self) -> float | None:
        """Time of the next byte completion or arrival (None if idle)."""
        times = [x for x in (self._rx.next_time(), self._tx.next_time()) if x is not None]
        times += [s.move.t_arrival for s in self.servos if s.move is not None]
        return min(times) if times else None

    def rx_backlog_s(self, t: float) -> float:
        """Wire time (s) still needed at ``t`` for the bytes received so far."""
        return self._rx.backlog_s(t)

    def reset_line(self) -> None:
        """Drop bytes in flight both ways (the port went away)."""
        self._rx.clear()
        self._tx.clear()
        self.decoder.reset()

    # ---- servos --------------------------------------------------------------------------
    def servo(self, dxl_id: int) -> DxlServo:
        """The servo whose ID register is ``dxl_id``."""
        for s in self.servos:
            if s.dxl_id == dxl_id:
                return s
        raise DxlError(f'no servo with ID {dxl_id} on the bus; IDs are {[s.dxl_id for s in self.servos]}')

    def _listening(self, t: float, dxl_id: int) -> list[tuple[int, DxlServo]]:
        """(index, servo) of the servos that take a packet for ``dxl_id`` at ``t``."""
        return [(i, s) for i, s in enumerate(self.servos)
                if (dxl_id == tbl.BROADCAST_ID or s.dxl_id == dxl_id)
                and s.table[tbl.BAUD_RATE.address] == self.baud_code
                and self._deaf_until.get(i, float('-inf')) <= t]

    def _arrived(self, move: DxlMove) -> None:
        self.counts['superseded' if move.superseded else 'arrivals'] += 1
        if self.listener is not None:
            self.listener('arrival', move)

    # ---- instructions --------------------------------------------------------------------
    def _handle(self, p: pkt.Packet, t: float) -> None:
        self.counts['packets'] += 1
        targets = self._listening(t, p.dxl_id)
        broadcast = p.dxl_id == tbl.BROADCAST_ID
        if not p.crc_ok:
            self.counts['crc_errors'] += 1
            if not broadcast:
                for _, s in targets:
                    self._status(s, tbl.ERR_CRC, b'', t, level=0)
            return
        n = len(p.params)
        if p.instruction == pkt.INST_PING:
            for _, s in sorted(targets, key=lambda item: item[1].dxl_id):
                model = tbl.encode_value(s.get('Model Number'), 2)
                self._status(s, 0, model + bytes((s.get('Firmware Version'),)), t, level=0)
        elif p.instruction == pkt.INST_READ:
            for _, s in targets if not broadcast else []:
                if n != 4:
                    self._status(s, tbl.ERR_DATA_LENGTH, b'', t, level=1)
                    continue
                error, data = s.read(p.params[0] | p.params[1] << 8, p.params[2] | p.params[3] << 8, t)
                self._status(s, error, data, t, level=1)
        elif p.instruction == pkt.INST_WRITE:
            for _, s in targets:
                error = tbl.ERR_DATA_LENGTH if n < 3 else s.write(p.params[0] | p.params[1] << 8, p.params[2:], t)
                if not broadcast:
                    self._status(s, error, b'', t, level=2)
        elif p.instruction == pkt.INST_REBOOT:
            for i, s in targets:
                if not broadcast:
                    self._status(s, 0, b'', t, level=2)
                s.reboot(t)
                self._deaf_until[i] = max(t, self._tx.free_at) + self.boot_s
        elif p.instruction == pkt.INST_SYNC_READ and broadcast:
            self._sync_read(p.params, t)
        elif p.instruction == pkt.INST_SYNC_WRITE and broadcast:
            self._sync_write(p.params, t)
        elif not broadcast:
            for _, s in targets:
                self._status(s, tbl.ERR_INSTRUCTION, b'', t, level=2)

    def _sync_read(self, params: bytes, t: float) -> None:
        if len(params) < 5:
            return
        address, length = params[0] | params[1] << 8, params[2] | params[3] << 8
        listening = {s.dxl_id: s for _, s in self._listening(t, tbl.BROADCAST_ID)}
        for dxl_id in params[4:]:
            s = listening.get(dxl_id)
            if s is not None:
                error, data = s.read(address, length, t)
                self._status(s, error, data, t, level=1)

    def _sync_write(self, params: bytes, t: float) -> None:
        parsed = pkt.sync_write_blocks(params)
        if parsed is None:
            return
        address, _, blocks = parsed
        listening = {s.dxl_id: s for _, s in self._listening(t, tbl.BROADCAST_ID)}
        for dxl_id, data in blocks:
            s = listening.get(dxl_id)
            if s is not None:
                s.write(address, data, t)

    def _status(self, s: DxlServo, error: int, params: bytes, t: float, level: int) -> None:
        """Queue a status packet from ``s`` if its Status Return Level and faults allow."""
        if s.get('Status Return Level') < level or s.dxl_id in self.faults.silent:
            return
        packet = bytearray(pkt.build_status(s.dxl_id, s.status_error(error), params))
        if s.dxl_id in self.faults.bad_crc:
            packet[-1] ^= 0x5A
        self._tx.send(bytes(packet), t, tbl.return_delay_s(s.get('Return Delay Time')))
        self.counts['status'] += 1
        if self.listener is not None:
            self.listener('status', (t, s.dxl_id, error))
