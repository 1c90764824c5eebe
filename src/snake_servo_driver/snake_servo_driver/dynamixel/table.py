"""Dynamixel X-series control table (Protocol 2.0): registers, model numbers, units, error codes.

Pure data, no I/O and no rclpy: the one place the driver (through ROBOTIS's dynamixel-sdk)
and the bus simulator take addresses, sizes, defaults and unit conversions from.

Source: ROBOTIS e-manual (github.com/ROBOTIS-GIT/emanual),
  - XL430-W250 control table: docs/en/dxl/x/xl430-w250.md (emanual.robotis.com/docs/en/dxl/x/xl430-w250/)
  - XM430-W350 / XM430-W210 control tables: docs/en/dxl/x/xm430-w350.md, docs/en/dxl/x/xm430-w210.md
  - Baud Rate(8) codes: _includes/en/dxl/control_table_baudrate_2.md
  - Drive Mode(10) bits: _includes/en/dxl/x/drive_mode.md
  - Hardware Error Status(70) / Shutdown(63) bits: _includes/en/dxl/control_table_shutdown.md
  - Profile Velocity(112), Profile Acceleration(108), profile types, t1 = 64 * PV / PA [ms]:
    _includes/en/dxl/control_table_profile_velocity.md, _includes/en/dxl/profile_description.md
  - Moving(122), Moving Status(123): _includes/en/dxl/control_table_moving_2.md,
    _includes/en/dxl/control_table_moving_status.md
  - Status packet error field (alert bit, error numbers 1..7): docs/en/dxl/protocol2.md
Multi-byte values are little-endian; signed registers are two's complement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

from snake_servo_driver.errors import DxlError

# ---- registers ---------------------------------------------------------------------------

EEPROM_END = 64   # addresses below are EEPROM: writable only while Torque Enable(64) is 0


@dataclass(frozen=True)
class Register:
    """One control-table item: address, size in bytes, access, signedness, valid write range."""

    name: str
    address: int
    size: int
    writable: bool = False
    signed: bool = False
    minimum: int = 0
    maximum: int = 0

    @property
    def eeprom(self) -> bool:
        """True for the EEPROM area (written only with torque off)."""
        return self.address < EEPROM_END

    @property
    def end(self) -> int:
        """First address after this register."""
        return self.address + self.size


def _rw(name: str, address: int, size: int, minimum: int, maximum: int, signed: bool = False) -> Register:
    return Register(name, address, size, True, signed, minimum, maximum)


def _ro(name: str, address: int, size: int, signed: bool = False) -> Register:
    return Register(name, address, size, False, signed)


# EEPROM area.
MODEL_NUMBER = _ro('Model Number', 0, 2)
FIRMWARE_VERSION = _ro('Firmware Version', 6, 1)
ID = _rw('ID', 7, 1, 0, 252)
BAUD_RATE = _rw('Baud Rate', 8, 1, 0, 7)
RETURN_DELAY_TIME = _rw('Return Delay Time', 9, 1, 0, 254)          # 2 µs per unit
DRIVE_MODE = _rw('Drive Mode', 10, 1, 0, 13)
OPERATING_MODE = _rw('Operating Mode', 11, 1, 0, 16)
HOMING_OFFSET = _rw('Homing Offset', 20, 4, -1_044_479, 1_044_479, signed=True)
MOVING_THRESHOLD = _rw('Moving Threshold', 24, 4, 0, 1023)            # 0.229 rpm per unit
TEMPERATURE_LIMIT = _rw('Temperature Limit', 31, 1, 0, 100)           # 1 °C per unit
MAX_VOLTAGE_LIMIT = _rw('Max Voltage Limit', 32, 2, 60, 140)          # 0.1 V per unit (XL430 range)
MIN_VOLTAGE_LIMIT = _rw('Min Voltage Limit', 34, 2, 60, 140)
VELOCITY_LIMIT = _rw('Velocity Limit', 44, 4, 0, 1023)                # 0.229 rpm per unit
MAX_POSITION_LIMIT = _rw('Max Position Limit', 48, 4, 0, 4095)
MIN_POSITION_LIMIT = _rw('Min Position Limit', 52, 4, 0, 4095)
SHUTDOWN = _rw('Shutdown', 63, 1, 0, 0x3F)                            # hardware errors that cut torque
# RAM area.
TORQUE_ENABLE = _rw('Torque Enable', 64, 1, 0, 1)
LED = _rw('LED', 65, 1, 0, 1)
STATUS_RETURN_LEVEL = _rw('Status Return Level', 68, 1, 0, 2)
HARDWARE_ERROR_STATUS = _ro('Hardware Error Status', 70, 1)
PROFILE_ACCELERATION = _rw('Profile Acceleration', 108, 4, 0, 32767)  # 214.577 rev/min² or 1 ms
PROFILE_VELOCITY = _rw('Profile Velocity', 112, 4, 0, 32767)          # 0.229 rpm or 1 ms
# Goal Position: extended-mode range; in Position Control Mode Min..Max Position Limit (a Data
# Limit Error outside it, the goal refused).
GOAL_POSITION = _rw('Goal Position', 116, 4, -1_048_575, 1_048_575, signed=True)
REALTIME_TICK = _ro('Realtime Tick', 120, 2)                          # 1 ms, wraps at 32767
MOVING = _ro('Moving', 122, 1)
MOVING_STATUS = _ro('Moving Status', 123, 1)
PRESENT_PWM = _ro('Present PWM', 124, 2, signed=True)                 # 0.113 % per unit
PRESENT_LOAD = _ro('Present Load', 126, 2, signed=True)               # XL430: 0.1 % per unit
PRESENT_CURRENT = _ro('Present Current', 126, 2, signed=True)         # XM430: 2.69 mA per unit
PRESENT_VELOCITY = _ro('Present Velocity', 128, 4, signed=True)       # 0.229 rpm per unit
PRESENT_POSITION = _ro('Present Position', 132, 4, signed=True)       # 1 pulse
PRESENT_INPUT_VOLTAGE = _ro('Present Input Voltage', 144, 2)          # 0.1 V per unit
PRESENT_TEMPERATURE = _ro('Present Temperature', 146, 1)              # 1 °C per unit

# Indirect Address k (168 + 2(k-1), 2 bytes) maps Indirect Data k (224 + k-1, 1 byte) onto any
# table byte, so scattered registers read and write as one block; 1..28 modelled (29..56 not).
INDIRECT_COUNT = 28
INDIRECT_ADDRESS = tuple(_rw(f'Indirect Address {k}', 168 + 2 * (k - 1), 2, 64, 661)
                         for k in range(1, INDIRECT_COUNT + 1))
INDIRECT_DATA = tuple(_rw(f'Indirect Data {k}', 224 + k - 1, 1, 0, 255) for k in range(1, INDIRECT_COUNT + 1))

# Bytes a Read may span (higher addresses are not modelled).
TABLE_SIZE = INDIRECT_DATA[-1].end

# Profile Acceleration(108), Profile Velocity(112), Goal Position(116): one contiguous block,
# so one Group Sync Write carries the whole move.
MOVE_BLOCK_ADDRESS = PROFILE_ACCELERATION.address
MOVE_BLOCK_SIZE = GOAL_POSITION.end - PROFILE_ACCELERATION.address   # 12 bytes

# Drive Mode(10) bits.
DRIVE_MODE_REVERSE = 0x01       # bit 0: CCW negative (Goal/Present Position inverted)
DRIVE_MODE_TIME_BASED = 0x04    # bit 2: Profile Velocity = move time ms, Profile Acceleration = ramp ms
OPERATING_MODE_POSITION = 3     # Position Control Mode (the factory default, single turn)

# Status Return Level(68).
STATUS_RETURN_PING_ONLY = 0
STATUS_RETURN_PING_READ = 1
STATUS_RETURN_ALL = 2

# Moving Status(123) bits.
MOVING_STATUS_IN_POSITION = 0x01
MOVING_STATUS_PROFILE_ONGOING = 0x02
MOVING_STATUS_FOLLOWING_ERROR = 0x08
MOVING_STATUS_PROFILE_MASK = 0x30
PROFILE_TYPE_STEP = 0x00
PROFILE_TYPE_RECTANGULAR = 0x10
PROFILE_TYPE_TRIANGULAR = 0x20
PROFILE_TYPE_TRAPEZOIDAL = 0x30

# Hardware Error Status(70) bits (the same bits select the Shutdown(63) conditions).
HW_ERROR_INPUT_VOLTAGE = 0x01
HW_ERROR_OVERHEATING = 0x04
HW_ERROR_MOTOR_ENCODER = 0x08
HW_ERROR_ELECTRICAL_SHOCK = 0x10
HW_ERROR_OVERLOAD = 0x20
HW_ERROR_BITS: Mapping[int, str] = MappingProxyType({
    HW_ERROR_INPUT_VOLTAGE: 'input voltage error',
    HW_ERROR_OVERHEATING: 'overheating error',
    HW_ERROR_MOTOR_ENCODER: 'motor encoder error',
    HW_ERROR_ELECTRICAL_SHOCK: 'electrical shock error',
    HW_ERROR_OVERLOAD: 'overload error',
})

# Status packet error field: bit 7 alert (see Hardware Error Status), bits 0..6 error number.
STATUS_ALERT = 0x80
STATUS_ERROR_MASK = 0x7F
ERR_RESULT_FAIL = 1
ERR_INSTRUCTION = 2
ERR_CRC = 3
ERR_DATA_RANGE = 4
ERR_DATA_LENGTH = 5
ERR_DATA_LIMIT = 6
ERR_ACCESS = 7
STATUS_ERRORS: Mapping[int, str] = MappingProxyType({
    ERR_RESULT_FAIL: 'result fail',
    ERR_INSTRUCTION: 'instruction error',
    ERR_CRC: 'CRC error',
    ERR_DATA_RANGE: 'data range error',
    ERR_DATA_LENGTH: 'data length error',
    ERR_DATA_LIMIT: 'data limit error',
    ERR_ACCESS: 'access error',
})

# Baud Rate(8) codes of the X series (XL430/XM430/XH430).
BAUD_RATES: Mapping[int, int] = MappingProxyType({
    0: 9_600, 1: 57_600, 2: 115_200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000,
    6: 4_000_000, 7: 4_500_000})
DEFAULT_BAUD = 57_600

BROADCAST_ID = 0xFE
MAX_ID = 252

# ---- models ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Model:
    """One servo model: its number, load/current register and factory EEPROM defaults."""

    name: str
    number: int
    effort: Register                    # PRESENT_LOAD (0.1 %) or PRESENT_CURRENT (2.69 mA)
    defaults: Mapping[str, int] = field(default_factory=dict)
    ranges: Mapping[str, tuple[int, int]] = field(default_factory=dict)   # per-model write ranges
    # Effort in N·m per unit of ``effort``, a linear approximation from the e-manual's
    # specifications at 12 V: XL430, stall torque 1.5 N·m at 100 % load; XM430, stall torque
    # over stall current (W350: 4.1 N·m / 2.3 A, W210: 3.0 N·m / 2.3 A) times 2.69 mA.
    effort_nm_per_unit: float = 0.0


_COMMON_DEFAULTS = {
    'ID': 1, 'Baud Rate': 1, 'Return Delay Time': 250, 'Drive Mode': 0, 'Operating Mode': 3,
    'Homing Offset': 0, 'Moving Threshold': 10, 'Max Position Limit': 4095,
    'Min Position Limit': 0, 'Shutdown': 52, 'Torque Enable': 0, 'LED': 0,
    'Status Return Level': 2, 'Hardware Error Status': 0, 'Profile Acceleration': 0,
    'Profile Velocity': 0,
    **{r.name: d.address for r, d in zip(INDIRECT_ADDRESS, INDIRECT_DATA)},   # each to its own data byte
}

XL430_W250 = Model('XL430-W250', 1060, PRESENT_LOAD, MappingProxyType({
    **_COMMON_DEFAULTS, 'Model Number': 1060, 'Temperature Limit': 72, 'Max Voltage Limit': 140,
    'Min Voltage Limit': 60, 'Velocity Limit': 265}), effort_nm_per_unit=1.5 * 0.1 / 100.0)
XM430_W350 = Model('XM430-W350', 1020, PRESENT_CURRENT, MappingProxyType({
    **_COMMON_DEFAULTS, 'Model Number': 1020, 'Temperature Limit': 80, 'Max Voltage Limit': 160,
    'Min Voltage Limit': 95, 'Velocity Limit': 350}),
    MappingProxyType({'Max Voltage Limit': (95, 160), 'Min Voltage Limit': (95, 160)}),
    effort_nm_per_unit=4.1 / 2.3 * 2.69e-3)
# XM430-W210 (docs/en/dxl/x/xm430-w210.md): as XM430-W350 but for its model number and Velocity Limit.
XM430_W210 = Model('XM430-W210', 1030, PRESENT_CURRENT, MappingProxyType({
    **XM430_W350.defaults, 'Model Number': 1030, 'Velocity Limit': 330}), XM430_W350.ranges,
    effort_nm_per_unit=3.0 / 2.3 * 2.69e-3)

MODELS: Mapping[str, Model] = MappingProxyType({m.name: m for m in (XL430_W250, XM430_W350, XM430_W210)})
MODELS_BY_NUMBER: Mapping[int, Model] = MappingProxyType({m.number: m for m in MODELS.values()})

# ---- lookups -----------------------------------------------------------------------------


_REGISTERS: dict[tuple[str, int], tuple[Register, ...]] = {}


def registers(model: Model = XL430_W250) -> tuple[Register, ...]:
    """Every modelled register of ``model``, by address (its effort register at 126)."""
    key = (model.name, id(model))
    if key not in _REGISTERS:
        regs = [r for r in _ALL if r not in (PRESENT_LOAD, PRESENT_CURRENT)] + [model.effort]
        out = []
        for r in regs:
            low_high = model.ranges.get(r.name)
            out.append(Register(r.name, r.address, r.size, r.writable, r.signed, *low_high) if low_high else r)
        _REGISTERS[key] = tuple(sorted(out, key=lambda r: r.address))
    return _REGISTERS[key]


def register(name: str, model: Model = XL430_W250) -> Register:
    """The register called ``name`` (e-manual spelling, e.g. 'Goal Position')."""
    for r in registers(model):
        if r.name == name:
            return r
    raise DxlError(f'no register named {name!r} on {model.name}')


def model(name_or_number: str | int) -> Model:
    """A model by name ('XL430-W250') or model number (1060)."""
    found = MODELS_BY_NUMBER.get(name_or_number) if isinstance(name_or_number, int) \
        else MODELS.get(name_or_number)
    if found is None:
        raise DxlError(f'unknown Dynamixel model {name_or_number!r}; expected one of '
                       + ', '.join(f'{m.name} ({m.number})' for m in MODELS.values()))
    return found


def baud_code(baud: int) -> int:
    """The Baud Rate(8) code of ``baud`` bps."""
    for code, rate in BAUD_RATES.items():
        if rate == baud:
            return code
    raise DxlError(f'baud rate {baud} is not an X-series rate; expected one of '
                   + ', '.join(str(b) for b in BAUD_RATES.values()))


def decode_hardware_error(status: int) -> tuple[str, ...]:
    """Names of the bits set in Hardware Error Status(70) (unknown bits as 'bit N')."""
    return tuple(HW_ERROR_BITS.get(1 << b, f'bit {b}') for b in range(8) if status & (1 << b))


def decode_status_error(error: int) -> str:
    """The status packet's error byte in words ('' when 0; '+alert' for bit 7)."""
    number = error & STATUS_ERROR_MASK
    text = STATUS_ERRORS.get(number, f'error number {number}') if number else ''
    if error & STATUS_ALERT:
        text = (text + ', ' if text else '') + 'alert (see Hardware Error Status)'
    return text


# ---- byte encoding -----------------------------------------------------------------------


def to_signed(value: int, size: int) -> int:
    """An unsigned ``size``-byte register value as two's complement."""
    bits = 8 * size
    value &= (1 << bits) - 1
    return value - (1 << bits) if value >= 1 << (bits - 1) else value


def to_unsigned(value: int, size: int) -> int:
    """A signed value as the unsigned ``size``-byte register content."""
    return value & ((1 << (8 * size)) - 1)


def encode_value(value: int, size: int) -> bytes:
    """``value`` (signed or unsigned) as ``size`` little-endian bytes."""
    return to_unsigned(value, size).to_bytes(size, 'little')


def decode_value(data: bytes, signed: bool = False) -> int:
    """Little-endian ``data`` as an int (two's complement if ``signed``)."""
    return int.from_bytes(data, 'little', signed=signed)


# ---- units -------------------------------------------------------------------------------

POSITION_PER_TURN = 4096            # pulses per revolution
POSITION_CENTER = 2048              # pulse value of 0 rad
VELOCITY_UNIT_RPM = 0.229           # Present Velocity / Profile Velocity (velocity-based)
ACCELERATION_UNIT_RPM2 = 214.577    # Profile Acceleration (velocity-based), rev/min²
PROFILE_TIME_UNIT_S = 0.001         # Profile Velocity / Acceleration (time-based)
MAX_PROFILE_TIME_MS = 32737         # time-based Profile Velocity range
LOAD_UNIT_PERCENT = 0.1             # XL430 Present Load, % of maximum torque
CURRENT_UNIT_A = 2.69e-3            # XM430 Present Current
VOLTAGE_UNIT_V = 0.1                # Present Input Voltage, voltage limits
TEMPERATURE_UNIT_C = 1.0            # Present Temperature, Temperature Limit
RETURN_DELAY_UNIT_S = 2e-6          # Return Delay Time

_RAD_PER_PULSE = 2 * math.pi / POSITION_PER_TURN
_RAD_S_PER_VELOCITY = VELOCITY_UNIT_RPM * 2 * math.pi / 60
_RAD_S2_PER_ACCELERATION = ACCELERATION_UNIT_RPM2 * 2 * math.pi / 3600


def position_to_rad(pulses: int) -> float:
    """Position register value (pulses, 2048 = 0) in rad."""
    return (pulses - POSITION_CENTER) * _RAD_PER_PULSE


def position_from_rad(rad: float) -> int:
    """Nearest position register value (pulses) of ``rad``."""
    return POSITION_CENTER + round(rad / _RAD_PER_PULSE)


def velocity_to_rad_s(units: int | float) -> float:
    """Velocity register value (0.229 rpm units) in rad/s."""
    return units * _RAD_S_PER_VELOCITY


def velocity_units(rad_s: float) -> float:
    """``rad_s`` in 0.229 rpm units, unrounded (the caller picks the rounding)."""
    return rad_s / _RAD_S_PER_VELOCITY


def acceleration_to_rad_s2(units: int | float) -> float:
    """Velocity-based Profile Acceleration value (214.577 rev/min² units) in rad/s²."""
    return units * _RAD_S2_PER_ACCELERATION


def acceleration_units(rad_s2: float) -> float:
    """``rad_s2`` in 214.577 rev/min² units, unrounded."""
    return rad_s2 / _RAD_S2_PER_ACCELERATION


def load_to_fraction(units: int) -> float:
    """XL430 Present Load (0.1 % units) as a fraction of maximum torque (1.0 = 100 %)."""
    return units * LOAD_UNIT_PERCENT / 100.0


def current_to_a(units: int) -> float:
    """XM430 Present Current (2.69 mA units) in A."""
    return units * CURRENT_UNIT_A


def effort_to_nm(model: Model, units: int) -> float:
    """Present Load/Current (126) of ``model`` as a torque in N·m (Model.effort_nm_per_unit)."""
    return units * model.effort_nm_per_unit


def voltage_to_v(units: int) -> float:
    """Voltage register value (0.1 V units) in V."""
    return units * VOLTAGE_UNIT_V


def temperature_to_c(units: int) -> float:
    """Temperature register value in °C."""
    return units * TEMPERATURE_UNIT_C


def return_delay_s(units: int) -> float:
    """Return Delay Time(9) value (2 µs units) in s."""
    return units * RETURN_DELAY_UNIT_S


def accel_time_ms(profile_velocity: int, profile_acceleration: int) -> float:
    """Velocity-based ramp time t1 in ms: 64 * Profile Velocity / Profile Acceleration (e-manual)."""
    if profile_acceleration <= 0:
        return 0.0
    return 64.0 * profile_velocity / profile_acceleration


_ALL: tuple[Register, ...] = (
    MODEL_NUMBER, FIRMWARE_VERSION, ID, BAUD_RATE, RETURN_DELAY_TIME, DRIVE_MODE, OPERATING_MODE,
    HOMING_OFFSET, MOVING_THRESHOLD, TEMPERATURE_LIMIT, MAX_VOLTAGE_LIMIT, MIN_VOLTAGE_LIMIT,
    VELOCITY_LIMIT, MAX_POSITION_LIMIT, MIN_POSITION_LIMIT, SHUTDOWN, TORQUE_ENABLE, LED,
    STATUS_RETURN_LEVEL, HARDWARE_ERROR_STATUS, PROFILE_ACCELERATION, PROFILE_VELOCITY,
    GOAL_POSITION, REALTIME_TICK, MOVING, MOVING_STATUS, PRESENT_PWM, PRESENT_LOAD,
    PRESENT_CURRENT, PRESENT_VELOCITY, PRESENT_POSITION, PRESENT_INPUT_VOLTAGE,
    PRESENT_TEMPERATURE, *INDIRECT_ADDRESS, *INDIRECT_DATA)
