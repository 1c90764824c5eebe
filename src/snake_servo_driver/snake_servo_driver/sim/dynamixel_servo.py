"""One simulated Dynamixel X servo: its control table and its motion, in explicit time (no I/O).

The control table is a byte array laid out as dxl_table says, initialised with the model's
factory values. Reads see the live registers (Present Position, Velocity, Moving, ...) at the
time of the read. Writes follow the e-manual (docs/en/dxl/protocol2.md, error numbers): a write
must cover whole registers (else data length error), only writable registers (else access
error), EEPROM only with torque off (else access error), values in range (else data range
error), Goal Position within Min/Max Position Limit (else data limit error, the goal refused);
a refused write changes nothing. Goal Position starts a profile (dxl_profile) with the Profile
Velocity and Acceleration in the table at that moment, velocity-based or time-based by Drive
Mode bit 2; velocity-based Profile Velocity 0 (or above Velocity Limit) runs at Velocity Limit.
Torque on sets Goal Position to Present Position; torque off stops the servo where it is.
A hardware error sets Hardware Error Status, the alert bit in every status packet and, for the
bits selected by Shutdown(63), turns torque off until Reboot. Drive Mode bit 0 mirrors the
shaft (``shaft_position``): registers stay in the servo's own frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from snake_servo_driver.dynamixel import table as tbl
from snake_servo_driver.errors import DxlError
from snake_servo_driver.sim import dynamixel_profile as prof

PULSES_PER_S_PER_VELOCITY = tbl.VELOCITY_UNIT_RPM * tbl.POSITION_PER_TURN / 60.0
PULSES_PER_S2_PER_ACCELERATION = tbl.ACCELERATION_UNIT_RPM2 * tbl.POSITION_PER_TURN / 3600.0
FIRMWARE_VERSION = 46
# Effort stand-in (no dynamics): a friction share while moving plus one proportional to the
# profile's acceleration, as a fraction of stall torque.
_FRICTION_FRACTION = 0.05
_FULL_LOAD_ACCEL = 40.0 * tbl.POSITION_PER_TURN     # pulses/s² taken as 100 % load
_STALL_CURRENT_A = 2.3                              # XM430-W350 at 12 V (e-manual)


@dataclass(slots=True)
class DxlMove:
    """One Goal Position a servo moved to (times in the simulator's clock, s)."""

    dxl_id: int
    t_command: float
    start_position: float
    goal_position: int
    time_based: bool
    profile_velocity: int
    profile_acceleration: int
    t_arrival: float
    superseded: bool = False


class DxlServo:
    """Control table and motion of one servo; ``listener`` gets each finished DxlMove."""

    def __init__(self, dxl_id: int, model: tbl.Model = tbl.XL430_W250, position: int = tbl.POSITION_CENTER,
                 voltage_v: float = 12.0, temperature_c: float = 35.0,
                 listener: Callable[[DxlMove], None] | None = None) -> None:
        self.model = model
        self.registers = tbl.registers(model)
        self._by_name = {r.name: r for r in self.registers}
        self._owner: list[tbl.Register | None] = [None] * tbl.TABLE_SIZE
        for r in self.registers:
            for a in range(r.address, r.end):
                self._owner[a] = r
        self.table = bytearray(tbl.TABLE_SIZE)
        self.voltage_v = voltage_v
        self.temperature_c = temperature_c
        self.listener = listener
        self.move: DxlMove | None = None
        self.profile = prof.at_rest(0.0, float(position))
        for name, value in model.defaults.items():
            self._set(name, value)
        self._set('ID', dxl_id)
        self._set('Firmware Version', FIRMWARE_VERSION)
        self._set('Goal Position', position)

    # ---- table access --------------------------------------------------------------------
    def _set(self, name: str, value: int) -> None:
        r = self._by_name[name]
        self.table[r.address:r.end] = tbl.encode_value(value, r.size)

    def get(self, name: str) -> int:
        """Stored value of register ``name`` (live registers as of the last read or update)."""
        r = self._by_name.get(name)
        if r is None:
            raise DxlError(f'no register named {name!r} on {self.model.name}')
        return tbl.decode_value(bytes(self.table[r.address:r.end]), r.signed)

    @property
    def dxl_id(self) -> int:
        """The servo's ID (ID(7), which the host may change)."""
        return self.table[tbl.ID.address]

    @property
    def hardware_error(self) -> int:
        """Hardware Error Status(70) bits."""
        return self.table[tbl.HARDWARE_ERROR_STATUS.address]

    @property
    def torque_on(self) -> bool:
        """Torque Enable(64)."""
        return self.table[tbl.TORQUE_ENABLE.address] == 1

    def status_error(self, error_number: int = 0) -> int:
        """The error byte of a status packet: ``error_number`` plus the alert bit if a hardware error is set."""
        return error_number | (tbl.STATUS_ALERT if self.hardware_error else 0)

    # ---- motion --------------------------------------------------------------------------
    def position_at(self, t: float) -> float:
        """Exact position (pulses, register frame) at ``t``."""
        return self.profile.position(t)

    def shaft_position(self, t: float) -> float:
        """Shaft angle in pulses (2048 = centre) at ``t``: Homing Offset removed, reverse mode mirrored."""
        p = self.position_at(t) - self.get('Homing Offset')
        reverse = self.get('Drive Mode') & tbl.DRIVE_MODE_REVERSE
        return 2 * tbl.POSITION_CENTER - p if reverse else p

    def update(self, t: float) -> None:
        """Report the latest move once it has arrived by ``t``."""
        m = self.move
        if m is not None and m.t_arrival <= t:
            self.move = None
            if self.listener is not None:
                self.listener(m)

    def _stop(self, t: float) -> None:
        """Hold the present position from ``t`` (a running move is superseded)."""
        self._supersede(t)
        self.profile = prof.at_rest(t, float(round(self.position_at(t))))

    def _supersede(self, t: float) -> None:
        self.update(t)
        m, self.move = self.move, None
        if m is not None:
            m.superseded = True
            if self.listener is not None:
                self.listener(m)

    def _start_move(self, goal: int, t: float) -> None:
        p0, v0 = self.position_at(t), self.profile.velocity(t)
        pv, pa = self.get('Profile Velocity'), self.get('Profile Acceleration')
        time_based = bool(self.get('Drive Mode') & tbl.DRIVE_MODE_TIME_BASED)
        if time_based and pv > 0:
            profile = prof.time_profile(t, p0, v0, float(goal), pv * tbl.PROFILE_TIME_UNIT_S,
                                        pa * tbl.PROFILE_TIME_UNIT_S)
        else:
            limit = self.get('Velocity Limit')
            units = pv if 0 < pv <= limit else limit
            v_max = units * PULSES_PER_S_PER_VELOCITY if units > 0 else prof.INF
            a_max = pa * PULSES_PER_S2_PER_ACCELERATION if pa > 0 and not time_based else prof.INF
            profile = prof.velocity_profile(t, p0, v0, float(goal), v_max, a_max)
        self._supersede(t)
        self.profile = profile
        self.move = DxlMove(self.dxl_id, t, p0, goal, time_based, pv, pa, profile.t_end)

    # ---- host operations -----------------------------------------------------------------
    def read(self, address: int, length: int, t: float) -> tuple[int, bytes]:
        """(error number, data) of a Read of ``length`` bytes from ``address`` at ``t``."""
        if length <= 0:
            return tbl.ERR_DATA_LENGTH, b''
        if address < 0 or address + length > tbl.TABLE_SIZE:
            return tbl.ERR_ACCESS, b''
        self.refresh(t)
        data = bytearray(self.table[address:address + length])
        first = tbl.INDIRECT_DATA[0].address
        for a in range(max(address, first), min(address + length, first + tbl.INDIRECT_COUNT)):
            target = self._target(a)
            data[a - address] = self.table[target] if target < tbl.TABLE_SIZE else 0
        return 0, bytes(data)

    def _target(self, address: int) -> int:
        """The table address a byte at ``address`` stands for (Indirect Data k: its Indirect Address)."""
        k = address - tbl.INDIRECT_DATA[0].address
        if not 0 <= k < tbl.INDIRECT_COUNT:
            return address
        a = tbl.INDIRECT_ADDRESS[k].address
        return self.table[a] | self.table[a + 1] << 8

    def refresh(self, t: float) -> None:
        """Bring the live registers up to ``t``."""
        self.update(t)
        p = self.profile
        v = p.velocity(t)
        ongoing = t < p.t_end
        velocity_units = round(v / PULSES_PER_S_PER_VELOCITY)
        self._set('Present Position', round(p.position(t)))
        self._set('Present Velocity', velocity_units)
        moving = ongoing or abs(velocity_units) > self.get('Moving Threshold')
        self._set('Moving', int(moving))
        status = p.kind | (tbl.MOVING_STATUS_PROFILE_ONGOING if ongoing else tbl.MOVING_STATUS_IN_POSITION)
        self._set('Moving Status', status if self.torque_on else 0)
        fraction = 0.0
        if self.torque_on and ongoing:
            fraction = math.copysign(_FRICTION_FRACTION, v) + p.acceleration(t) / _FULL_LOAD_ACCEL
        fraction = max(-1.0, min(1.0, fraction))
        if self.model.effort is tbl.PRESENT_CURRENT:
            effort = round(fraction * _STALL_CURRENT_A / tbl.CURRENT_UNIT_A)
        else:
            effort = round(fraction * 100.0 / tbl.LOAD_UNIT_PERCENT)
        self._set(self.model.effort.name, effort)
        self._set('Present PWM', round(fraction * 885))
        self._set('Present Input Voltage', round(self.voltage_v / tbl.VOLTAGE_UNIT_V))
        self._set('Present Temperature', round(self.temperature_c))
        self._set('Realtime Tick', int(t * 1000) % 32768)

    def _check_write(self, address: int, data: bytes) -> tuple[int, list[tuple[tbl.Register, int]]]:
        """(error number, [(register, value)]) of writing ``data`` at ``address``; nothing applied."""
        if not data:
            return tbl.ERR_DATA_LENGTH, []
        if address < 0 or address + len(data) > tbl.TABLE_SIZE:
            return tbl.ERR_ACCESS, []
        items: list[tuple[tbl.Register, int]] = []
        a, end = address, address + len(data)
        while a < end:
            r = self._owner[a]
            if r is None:
                return tbl.ERR_ACCESS, []
            if r.address != a or r.end > end:
                return tbl.ERR_DATA_LENGTH, []
            if not r.writable or (r.eeprom and self.torque_on):
                return tbl.ERR_ACCESS, []
            value = tbl.decode_value(data[a - address:r.end - address], r.signed)
            if not r.minimum <= value <= r.maximum:
                return tbl.ERR_DATA_RANGE, []
            items.append((r, value))
            a = r.end
        for r, value in items:
            if r is tbl.GOAL_POSITION and self.get('Operating Mode') == tbl.OPERATING_MODE_POSITION:
                if not self.get('Min Position Limit') <= value <= self.get('Max Position Limit'):
                    return tbl.ERR_DATA_LIMIT, []
        return 0, items

    def write(self, address: int, data: bytes, t: float) -> int:
        """Write ``data`` at ``address`` at ``t``; returns the error number (0: done)."""
        if not data:
            return tbl.ERR_DATA_LENGTH
        if address < 0 or address + len(data) > tbl.TABLE_SIZE:
            return tbl.ERR_ACCESS
        # Indirect Data bytes land on their Indirect Address: check each run of consecutive
        # target addresses as one write, apply nothing unless all pass.
        items: list[tuple[tbl.Register, int]] = []
        run_start, run = self._target(address), bytearray(data[:1])
        for i in range(1, len(data) + 1):
            target = self._target(address + i) if i < len(data) else -1
            if target == run_start + len(run):
                run.append(data[i])
                continue
            error, run_items = self._check_write(run_start, bytes(run))
            if error:
                return error
            items += run_items
            if i < len(data):
                run_start, run = target, bytearray(data[i:i + 1])
        self.refresh(t)
        was_on = self.torque_on
        goal: int | None = None
        for r, value in items:
            if r is tbl.TORQUE_ENABLE and value == 1 and self.hardware_error & self.get('Shutdown'):
                continue   # after a shutdown only Reboot restores torque
            self.table[r.address:r.end] = tbl.encode_value(value, r.size)
            if r is tbl.GOAL_POSITION:
                goal = value
        if self.torque_on and not was_on:
            self._stop(t)
            if goal is None:
                self._set('Goal Position', round(self.position_at(t)))
        elif was_on and not self.torque_on:
            self._stop(t)
        if goal is not None and self.torque_on:
            self._start_move(goal, t)
        return 0

    def reboot(self, t: float) -> None:
        """Reboot at ``t``: RAM area back to factory values (torque off, errors cleared), EEPROM kept."""
        self._stop(t)
        eeprom = bytes(self.table[:tbl.EEPROM_END])
        for name, value in self.model.defaults.items():
            self._set(name, value)
        self.table[:tbl.EEPROM_END] = eeprom
        self._set('Goal Position', round(self.position_at(t)))

    def inject_hardware_error(self, bits: int, t: float) -> None:
        """A hardware fault at ``t``: set ``bits`` in Hardware Error Status; Shutdown bits cut torque."""
        self.refresh(t)
        self.table[tbl.HARDWARE_ERROR_STATUS.address] |= bits & 0xFF
        if bits & self.get('Shutdown') and self.torque_on:
            self._set('Torque Enable', 0)
            self._stop(t)
