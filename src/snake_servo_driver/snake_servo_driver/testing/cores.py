"""Driver cores for library tests (test support; not used at run time): an SC16A core factory
and a pump for tests against board_sim, the true angle of a simulated servo, and an
in-memory stand-in for the Dynamixel SDK adapter.
"""

from __future__ import annotations

import time
from typing import Any, Callable, Iterable

from snake_msgs_py.testing import wait_until

from snake_servo_driver.sc16a.calibration import default_calibration, joint_calibration
from snake_servo_driver.sc16a.config import SC16AConfig
from snake_servo_driver.sc16a.core import SC16ACore
from snake_servo_driver.sim.sc16a_board import Move, SimServo


def true_angle_deg(moves: Iterable[Move], channel: int, t: float, initial_deg: float = 0.0) -> float:
    """Where the simulated servo on ``channel`` was at clock time ``t`` (deg), from the board
    model's record of moves (SimServo.angle_at knows only its latest move)."""
    latest = None
    for mv in moves:
        if mv.channel == channel and mv.t_command <= t:
            latest = mv
    return SimServo(channel, joint_calibration('servo'), initial_deg, latest).angle_at(t)


NAMES = ('joint_1', 'joint_2', 'joint_3', 'joint_4')


def make_core(port: str, clock: Callable[[], float] = time.monotonic, **kw: Any) -> SC16ACore:
    """A driver core for joints 1-4 on channels 1-4 with the paper's calibration."""
    cfg = SC16AConfig(port=port, joint_names=NAMES, channels=(1, 2, 3, 4),
                       calibration=default_calibration(NAMES), **kw)
    return SC16ACore(cfg, clock)


def pump_until(core: SC16ACore, predicate: Callable[[], Any], timeout_s: float = 20.0,
               what: str = 'condition') -> Any:
    """Service the core until ``predicate()`` is truthy (its value), or fail after timeout_s."""
    def step() -> Any:
        core.service()
        return predicate()
    return wait_until(step, timeout_s, what, interval_s=0.002)


class FakeDxlLink:
    """A stand-in for dxl_link.DxlLink (no serial port): servos as control tables in memory,
    each Goal Position reached at once; ``silent``, ``corrupt`` and ``hardware_error``
    inject faults; ``unplugged`` makes every call fail as a vanished device does."""

    def __init__(self, port: str = '/dev/fake', baud: int = 57_600, ids: Iterable[int] = (1, 2, 3, 4),
                 model_number: int = 1060) -> None:
        from snake_servo_driver.common import wire
        from snake_servo_driver.dynamixel import table as T
        self.T = T
        self.port, self.baud = port, baud
        self.byte_s = wire.byte_time_s(baud)
        self.device = port
        self.is_open = False
        self.unplugged = False
        self.silent: set[int] = set()
        self.corrupt: set[int] = set()
        self.tables: dict[int, bytearray] = {}
        for i in ids:
            t = bytearray(T.TABLE_SIZE)
            t[0:2] = model_number.to_bytes(2, 'little')
            t[T.PRESENT_POSITION.address:T.PRESENT_POSITION.address + 4] = T.encode_value(2048, 4)
            t[T.PRESENT_INPUT_VOLTAGE.address:T.PRESENT_INPUT_VOLTAGE.address + 2] = T.encode_value(120, 2)
            t[T.PRESENT_TEMPERATURE.address] = 30
            t[T.MAX_POSITION_LIMIT.address:T.MAX_POSITION_LIMIT.address + 4] = T.encode_value(4095, 4)
            self.tables[i] = t
        self.written: list[bytes] = []
        self.sync_writes: list[tuple[int, int, dict[int, bytes]]] = []
        self.reboots: list[int] = []

    def reg(self, dxl_id: int, reg: Any) -> int:
        """Register ``reg`` of servo ``dxl_id``."""
        t = self.tables[dxl_id]
        return self.T.decode_value(bytes(t[reg.address:reg.address + reg.size]), reg.signed)

    def set_reg(self, dxl_id: int, reg: Any, value: int) -> None:
        """Set register ``reg`` of servo ``dxl_id`` (the servo's own doing, e.g. an error)."""
        self.tables[dxl_id][reg.address:reg.address + reg.size] = self.T.encode_value(value, reg.size)

    def _check(self) -> None:
        from snake_servo_driver.errors import LinkError
        if self.unplugged:
            self.is_open = False
            raise LinkError(f'{self.port}: device unplugged')
        if not self.is_open:
            raise LinkError(f'{self.port} is not open')

    def open(self) -> None:
        from snake_servo_driver.errors import LinkError
        if self.unplugged:
            raise LinkError(f'cannot open {self.port}: no such device')
        self.is_open = True

    def close(self) -> None:
        self.is_open = False

    def take_written(self) -> list[bytes]:
        out, self.written = self.written, []
        return out

    def _status(self, dxl_id: int) -> tuple[int, int]:
        from snake_servo_driver.dynamixel.link import COMM_RX_CORRUPT, COMM_RX_TIMEOUT, COMM_SUCCESS
        if dxl_id not in self.tables or dxl_id in self.silent:
            return COMM_RX_TIMEOUT, 0
        if dxl_id in self.corrupt:
            return COMM_RX_CORRUPT, 0
        alert = self.T.STATUS_ALERT if self.reg(dxl_id, self.T.HARDWARE_ERROR_STATUS) else 0
        return COMM_SUCCESS, alert

    def _apply(self, dxl_id: int, address: int, data: bytes) -> None:
        T = self.T
        t = self.tables[dxl_id]
        if address < T.EEPROM_END and t[T.TORQUE_ENABLE.address]:
            return
        t[address:address + len(data)] = data
        if t[T.TORQUE_ENABLE.address] and not self.reg(dxl_id, T.HARDWARE_ERROR_STATUS):
            goal = self.reg(dxl_id, T.GOAL_POSITION)
            lo, hi = self.reg(dxl_id, T.MIN_POSITION_LIMIT), self.reg(dxl_id, T.MAX_POSITION_LIMIT)
            if lo <= goal <= hi:
                self.set_reg(dxl_id, T.PRESENT_POSITION, goal)

    def ping(self, dxl_id: int) -> tuple[int, int, int]:
        self._check()
        self.written.append(b'ping')
        comm, err = self._status(dxl_id)
        return (self.reg(dxl_id, self.T.MODEL_NUMBER) if comm == 0 else 0), comm, err

    def write(self, dxl_id: int, address: int, size: int, value: int) -> tuple[int, int]:
        self._check()
        self.written.append(b'write')
        comm, err = self._status(dxl_id)
        if comm == 0:
            self._apply(dxl_id, address, self.T.encode_value(value, size))
        return comm, err

    def read(self, dxl_id: int, address: int, size: int) -> tuple[int, int, int]:
        self._check()
        self.written.append(b'read')
        comm, err = self._status(dxl_id)
        t = self.tables.get(dxl_id)
        value = self.T.decode_value(bytes(t[address:address + size])) if comm == 0 and t else 0
        return value, comm, err

    def reboot(self, dxl_id: int) -> tuple[int, int]:
        self._check()
        self.written.append(b'reboot')
        comm, err = self._status(dxl_id)
        if comm == 0:
            self.reboots.append(dxl_id)
            self.set_reg(dxl_id, self.T.HARDWARE_ERROR_STATUS, 0)
            self.set_reg(dxl_id, self.T.TORQUE_ENABLE, 0)
        return comm, 0

    def sync_write(self, address: int, length: int, data: dict[int, bytes]) -> int:
        self._check()
        n = 14 + len(data) * (1 + length)
        self.written.append(bytes(n))
        self.sync_writes.append((address, length, dict(data)))
        for dxl_id, chunk in data.items():
            if dxl_id in self.tables and dxl_id not in self.silent:
                self._apply(dxl_id, address, chunk)
        return n

    def sync_read_wire_s(self, length: int, count: int) -> float:
        return (14 + count + count * (11 + length)) * self.byte_s

    def sync_read(self, address: int, length: int, ids: Iterable[int], margin_ms: float = 34.0) -> dict:
        from snake_servo_driver.dynamixel.link import Status
        self._check()
        self.written.append(b'sync read')
        out = {}
        for i in ids:
            comm, err = self._status(i)
            data = bytes(self.tables[i][address:address + length]) if comm == 0 else None
            out[i] = Status(data, comm, err)
        return out
