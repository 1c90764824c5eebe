"""Serial I/O to the SC16A board with pyserial: non-blocking open/read/write and the line's
busy time. No rclpy; every failure is a LinkError, and the link closes itself."""

from __future__ import annotations

import os
import time
from typing import Callable

import serial

from snake_servo_driver.common import wire
from snake_servo_driver.errors import LinkError


class SerialLink:
    """One serial port at a fixed baud rate, with a model of when the line is free again.

    write() never blocks: it hands the bytes to the OS and advances ``line_free_at`` by their
    wire time, so callers can refuse to queue more than the line carries.
    """

    def __init__(self, port: str, baud: int, clock: Callable[[], float] = time.monotonic) -> None:
        self.port = port
        self.baud = baud
        self.byte_s = wire.byte_time_s(baud)
        self.clock = clock
        self._serial: serial.Serial | None = None
        self.line_free_at = float('-inf')
        self.bytes_sent = 0
        self.bytes_received = 0
        self.last_error = ''
        self.device = ''   # what ``port`` resolved to at the last open

    @property
    def is_open(self) -> bool:
        """True while the port is open."""
        return self._serial is not None

    def open(self) -> None:
        """Open the port (8N1, non-blocking); LinkError naming the port if it cannot be opened."""
        if self._serial is not None:
            return
        # A /dev/serial/by-id/… name is a symlink udev moves with the board: resolve it at
        # every open, so a reconnect follows the board, and say which device was opened.
        device = os.path.realpath(self.port)
        try:
            self._serial = serial.Serial(device, self.baud, bytesize=serial.EIGHTBITS,
                                         parity=serial.PARITY_NONE, stopbits=serial.STOPBITS_ONE,
                                         timeout=0, write_timeout=0)
        except (serial.SerialException, OSError, ValueError) as err:
            shown = self.port if device == self.port else f'{self.port} (→ {device})'
            self.last_error = f'cannot open {shown} at {self.baud} baud: {err}'
            raise LinkError(self.last_error) from err
        self.device = device
        self.line_free_at = self.clock()
        self.last_error = ''

    def close(self) -> None:
        """Close the port (idempotent)."""
        ser, self._serial = self._serial, None
        if ser is not None:
            try:
                ser.close()
            except (serial.SerialException, OSError):
                pass

    def _fail(self, what: str, err: Exception) -> LinkError:
        self.close()
        self.last_error = f'{what} {self.port} failed: {err}'
        return LinkError(self.last_error)

    def busy_for(self, now: float) -> float:
        """Seconds until the bytes already written have left the wire (0 when idle)."""
        return max(0.0, self.line_free_at - now)

    def write(self, data: bytes) -> float:
        """Write all of ``data``; returns when its last byte leaves the wire (clock time)."""
        if self._serial is None:
            raise LinkError(f'{self.port} is not open')
        try:
            n = self._serial.write(data)
        except serial.SerialTimeoutException as err:
            raise self._fail('write to', err) from err
        except (serial.SerialException, OSError) as err:
            raise self._fail('write to', err) from err
        if n is not None and n != len(data):
            raise self._fail('write to', OSError(f'wrote {n} of {len(data)} bytes'))
        now = self.clock()
        self.line_free_at = max(now, self.line_free_at) + len(data) * self.byte_s
        self.bytes_sent += len(data)
        return self.line_free_at

    def fileno(self) -> int | None:
        """The open port's file descriptor (None while closed)."""
        return None if self._serial is None else self._serial.fileno()

    def read(self) -> bytes:
        """Every byte received so far (non-blocking; b'' if none)."""
        if self._serial is None:
            raise LinkError(f'{self.port} is not open')
        try:
            # read() (not in_waiting) so a vanished device raises instead of reading as idle.
            data: bytes = self._serial.read(4096)
        except (serial.SerialException, OSError) as err:
            raise self._fail('read from', err) from err
        self.bytes_received += len(data)
        return data
