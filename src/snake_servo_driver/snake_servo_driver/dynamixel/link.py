"""A thin adapter over ROBOTIS's dynamixel-sdk (Protocol 2.0): the calls the Dynamixel core
makes, each bounded in time, with every SDK result turned into plain values. No rclpy.

The SDK owns the host side of the protocol (packets, byte stuffing, CRC, timeouts); this
module only adds what the driver needs around it:

* every byte written is recorded (``take_written``) for ``servo_commands``;
* serial exceptions (a bus unplugged) become LinkError and close the port;
* a Sync Read keeps each status packet's error byte and survives a silent or corrupt
  servo. The SDK's GroupSyncRead.rxPacket drops the error byte (``readRx``'s third value)
  and stops at the first servo that fails; worse, ``readRx(id)`` discards packets of other
  IDs while it waits, so one silent servo loses the answers of every servo after it. So
  the adapter sends with GroupSyncRead.txPacket and collects the status packets with the
  packet handler's own ``rxPacket``, matching each by its ID.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import serial
import dynamixel_sdk as sdk

from snake_servo_driver.common import wire
from snake_servo_driver.common.interface import Written
from snake_servo_driver.errors import DxlError, LinkError

# The SDK's status packet layout (protocol2_packet_handler: PKT_ID, PKT_LENGTH_L, PKT_ERROR,
# PKT_PARAMETER0 + 1); the length field counts instruction, error, data and CRC.
_PKT_ID, _PKT_LEN, _PKT_ERROR, _PKT_DATA = 4, 5, 8, 9
# Bytes of a status packet around its data: header 4, ID, length 2, instruction, error, CRC 2.
STATUS_OVERHEAD_BYTES = 11
# Bytes of a Sync Read/Write instruction packet besides its parameters: header 4, ID,
# length 2, instruction, address 2, data length 2, CRC 2.
SYNC_OVERHEAD_BYTES = 14
# The SDK's own reply margin on top of the wire time: twice the USB latency timer (FTDI's
# default 16 ms on the U2D2) plus 2 ms (port_handler.setPacketTimeout).
SDK_MARGIN_MS = sdk.port_handler.LATENCY_TIMER * 2.0 + 2.0
# A read waits for bytes at most this long per call (s): the SDK polls readPort in a loop,
# and a short blocking read keeps that loop from spinning a core while a reply is on the wire.
_READ_SLICE_S = 0.0005

# Longest a write may wait for the OS to take the bytes (s); then the port counts as lost.
_WRITE_TIMEOUT_S = 0.5

COMM_SUCCESS = sdk.COMM_SUCCESS
COMM_RX_TIMEOUT = sdk.COMM_RX_TIMEOUT
COMM_RX_CORRUPT = sdk.COMM_RX_CORRUPT


def comm_text(result: int) -> str:
    """The SDK's communication result as a short reason ('no answer', 'CRC or framing error')."""
    if result == sdk.COMM_RX_TIMEOUT:
        return 'no answer (status packet timed out)'
    if result == sdk.COMM_RX_CORRUPT:
        return 'corrupt status packet (CRC or framing error)'
    if result == sdk.COMM_SUCCESS:
        return 'ok'
    text = sdk.Protocol2PacketHandler().getTxRxResult(result).replace('[TxRxResult] ', '')
    return text or f'communication result {result}'


@dataclass(frozen=True)
class Status:
    """One servo's answer: ``data`` (None without a valid status packet), the SDK's
    communication result and the status packet's error byte."""

    data: bytes | None
    comm: int
    error: int


class _RecordingPort(sdk.PortHandler):
    """The SDK's PortHandler, recording the bytes it writes and reading in short blocking slices."""

    def __init__(self, port_name: str) -> None:
        super().__init__(port_name)
        self.written: list[bytes] = []

    def writePort(self, packet: Sequence[int]) -> int:  # noqa: N802 (the SDK's name)
        data = bytes(packet)
        before = time.monotonic()
        n = self.ser.write(data)
        self.written.append(Written(data, before, time.monotonic()))
        return int(n or 0)

    def setupPort(self, cflag_baud: int) -> bool:  # noqa: N802 (the SDK's name)
        ok = super().setupPort(cflag_baud)
        self.ser.timeout = _READ_SLICE_S
        # The SDK opens with blocking writes: a device that stops reading would hang the node.
        self.ser.write_timeout = _WRITE_TIMEOUT_S
        return bool(ok)


class DxlLink:
    """One Dynamixel bus (Protocol 2.0) on a serial device at a fixed baud rate."""

    def __init__(self, port: str, baud: int) -> None:
        if sdk.PortHandler(port).getCFlagBaud(baud) <= 0:
            raise LinkError(f'baud rate {baud} is not one the Dynamixel SDK can open; expected'
                            ' one of 9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000, ...')
        self.port = port
        self.baud = baud
        self.byte_s = wire.byte_time_s(baud)
        self.ph = sdk.PacketHandler(2.0)
        self._port: _RecordingPort | None = None
        self.device = ''
        self.bytes_sent = 0

    @property
    def is_open(self) -> bool:
        """True while the port is open."""
        return self._port is not None

    def open(self) -> None:
        """Open the port at the bus baud rate; LinkError naming the device if it cannot."""
        if self._port is not None:
            return
        import os
        device = os.path.realpath(self.port)
        port = _RecordingPort(device)
        try:
            port.baudrate = self.baud
            ok = port.openPort()
        except (serial.SerialException, OSError, ValueError) as err:
            shown = self.port if device == self.port else f'{self.port} (→ {device})'
            raise LinkError(f'cannot open {shown} at {self.baud} baud: {err}') from err
        if not ok:
            raise LinkError(f'cannot open {self.port} at {self.baud} baud')
        self._port = port
        self.device = device

    def close(self) -> None:
        """Close the port (idempotent)."""
        port, self._port = self._port, None
        if port is not None and port.ser is not None:
            try:
                port.ser.close()
            except (serial.SerialException, OSError):
                pass

    def take_written(self) -> list[bytes]:
        """The packets written since the last call."""
        if self._port is None:
            return []
        out, self._port.written = self._port.written, []
        return out

    def _p(self) -> _RecordingPort:
        if self._port is None:
            raise LinkError(f'{self.port} is not open')
        # A previous call that raised may have left the SDK's busy flag set.
        self._port.is_using = False
        return self._port

    def _call(self, what: str, fn: Callable[..., Any], *args: Any) -> Any:
        port = self._p()
        try:
            return fn(port, *args)
        except (serial.SerialException, OSError) as err:
            self.close()
            raise LinkError(f'{what} on {self.port} failed: {err}') from err

    def ping(self, dxl_id: int) -> tuple[int, int, int]:
        """(model number, comm result, error byte) of servo ``dxl_id``."""
        model, comm, error = self._call('ping', self.ph.ping, dxl_id)
        return int(model), int(comm), int(error)

    def write(self, dxl_id: int, address: int, size: int, value: int) -> tuple[int, int]:
        """Write a 1, 2 or 4 byte register and wait for the status: (comm result, error byte)."""
        fns = {1: self.ph.write1ByteTxRx, 2: self.ph.write2ByteTxRx, 4: self.ph.write4ByteTxRx}
        if size not in fns:
            raise DxlError(f'register size {size} bytes; expected 1, 2 or 4')
        fn = fns[size]
        comm, error = self._call('write', fn, dxl_id, address, value & ((1 << (8 * size)) - 1))
        return int(comm), int(error)

    def read(self, dxl_id: int, address: int, size: int) -> tuple[int, int, int]:
        """Read a 1, 2 or 4 byte register (unsigned): (value, comm result, error byte).

        A Sync Read of one ID rather than the SDK's Read: its answer's length is checked, so
        a late status packet of an earlier request cannot pass for this one."""
        st = self.sync_read(address, size, [dxl_id])[dxl_id]
        value = int.from_bytes(st.data, 'little') if st.data is not None else 0
        return value, st.comm, st.error

    def reboot(self, dxl_id: int) -> tuple[int, int]:
        """Reboot servo ``dxl_id`` (clears a hardware error; torque comes back off): (comm, error)."""
        comm, error = self._call('reboot', self.ph.reboot, dxl_id)
        return int(comm), int(error)

    def sync_write(self, address: int, length: int, data: Mapping[int, bytes]) -> int:
        """One Sync Write of ``length`` bytes at ``address`` per ID (no status): the packet's bytes."""
        port = self._p()
        group = sdk.GroupSyncWrite(port, self.ph, address, length)
        for dxl_id, chunk in data.items():
            if len(chunk) != length or not group.addParam(dxl_id, list(chunk)):
                raise DxlError(f'sync write data for ID {dxl_id}: {len(chunk)} bytes, expected {length}')
        before = sum(len(w) for w in port.written)
        result = self._call('sync write', lambda _p: group.txPacket())
        if result != sdk.COMM_SUCCESS:
            raise LinkError(f'sync write on {self.port} failed: {comm_text(result)}')
        return sum(len(w) for w in port.written) - before

    def sync_read_wire_s(self, length: int, count: int) -> float:
        """Wire time (s) of a Sync Read of ``length`` bytes from ``count`` servos, both ways."""
        return (SYNC_OVERHEAD_BYTES + count + count * (STATUS_OVERHEAD_BYTES + length)) * self.byte_s

    def sync_read(self, address: int, length: int, ids: Sequence[int],
                  margin_ms: float = SDK_MARGIN_MS) -> dict[int, Status]:
        """One Sync Read of ``length`` bytes at ``address`` from ``ids``: each servo's Status.

        Waits at most the wire time plus ``margin_ms`` in all, however many servos are silent.
        """
        port = self._p()
        group = sdk.GroupSyncRead(port, self.ph, address, length)
        for dxl_id in ids:
            group.addParam(dxl_id)
        out: dict[int, Status] = {}
        result = self._call('sync read', lambda _p: group.txPacket())
        if result != sdk.COMM_SUCCESS:
            raise LinkError(f'sync read on {self.port} failed: {comm_text(result)}')
        port.setPacketTimeoutMillis(self.sync_read_wire_s(length, len(ids)) * 1e3 + margin_ms)
        deadline = time.monotonic() + self.sync_read_wire_s(length, len(ids)) + margin_ms * 1e-3
        pending = set(ids)
        corrupt = 0
        while pending and time.monotonic() < deadline:
            packet, comm = self._call('sync read', lambda p: self.ph.rxPacket(p, False))
            if comm == sdk.COMM_RX_TIMEOUT:
                break
            if comm != sdk.COMM_SUCCESS:
                if comm != sdk.COMM_RX_CORRUPT:
                    break
                # The SDK consumed the bad packet; the rest may follow. Its ID byte says
                # whose it was, unless the damage hit that byte too.
                bad_id = packet[_PKT_ID] if len(packet) > _PKT_ID else None
                if bad_id in pending:
                    pending.discard(bad_id)
                    out[bad_id] = Status(None, sdk.COMM_RX_CORRUPT, 0)
                else:
                    corrupt += 1
                continue
            dxl_id = packet[_PKT_ID]
            # A status packet of another length is a late answer to an earlier request
            # (the SDK clears the input only before it sends): never data for this one.
            if dxl_id not in pending or sdk.DXL_MAKEWORD(packet[_PKT_LEN], packet[_PKT_LEN + 1]) != length + 4:
                continue
            pending.discard(dxl_id)
            out[dxl_id] = Status(bytes(packet[_PKT_DATA:_PKT_DATA + length]), sdk.COMM_SUCCESS,
                                 packet[_PKT_ERROR])
        # Servos that did not answer: a corrupt packet with an unknown ID stands for one of
        # them (the first, as they answer in list order), the others were silent.
        for dxl_id in ids:
            if dxl_id in pending:
                if corrupt > 0:
                    corrupt -= 1
                    out[dxl_id] = Status(None, sdk.COMM_RX_CORRUPT, 0)
                else:
                    out[dxl_id] = Status(None, sdk.COMM_RX_TIMEOUT, 0)
        port.is_using = False
        return out
