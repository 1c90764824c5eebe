"""One Dynamixel joint as the core knows it: ID, direction, zero offset, limits, last reading,
fault; and the map between joint angle and position register (no I/O, no rclpy).

Joint angle θ (deg) and position register p: p = 2048 + (direction·θ + zero_offset)·4096/360.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from snake_servo_driver.dynamixel import table as T
from snake_servo_driver.errors import CalibrationError, SafetyError


@dataclass
class Reading:
    """One servo's feedback block, decoded (register units) and when it was read (clock s)."""

    t: float
    moving: int
    effort: int
    velocity: int
    position: int
    voltage: int
    temperature: int


@dataclass
class DxlJoint:
    """What the core knows about one joint's servo."""

    name: str
    dxl_id: int
    direction: int
    offset_deg: float
    model: T.Model | None = None
    reading: Reading | None = None
    comm_fault: str = ''          # no answer / corrupt / status error, cleared by a good read
    misses: int = 0               # consecutive reads without a valid status
    hardware_error: int = 0       # Hardware Error Status (70), cleared by a reboot
    alert: bool = False           # the last status packet raised the alert bit
    limits: tuple[int, int] = (T.MIN_POSITION_LIMIT.minimum, T.MAX_POSITION_LIMIT.maximum)

    def fault(self) -> str:
        """Why this joint holds the gait ('' if it does not)."""
        if self.hardware_error:
            return 'hardware error: ' + ', '.join(T.decode_hardware_error(self.hardware_error))
        return self.comm_fault

    def to_register(self, angle_deg: float) -> int:
        """Position register value (pulses) of joint angle ``angle_deg`` (deg)."""
        return T.position_from_rad(math.radians(self.direction * angle_deg + self.offset_deg))

    def to_angle_deg(self, position: int) -> float:
        """Joint angle (deg) of position register value ``position`` (pulses)."""
        return (math.degrees(T.position_to_rad(position)) - self.offset_deg) * self.direction

    def set_limit_deg(self, limit_deg: float) -> None:
        """Min/Max Position Limit (pulses) of ±``limit_deg``; SafetyError if outside the registers' range."""
        a, b = self.to_register(-limit_deg), self.to_register(limit_deg)
        lo, hi = min(a, b), max(a, b)
        if lo < T.MIN_POSITION_LIMIT.minimum or hi > T.MAX_POSITION_LIMIT.maximum:
            raise SafetyError(f'joint {self.name} (ID {self.dxl_id}): ±{limit_deg}° with zero offset'
                              f' {self.offset_deg}° needs positions {lo}..{hi}, outside'
                              f' {T.MIN_POSITION_LIMIT.minimum}..{T.MAX_POSITION_LIMIT.maximum}')
        self.limits = (lo, hi)

    def check_target(self, angle_deg: float) -> None:
        """CalibrationError if ``angle_deg`` (deg) maps outside this servo's position limits."""
        p = self.to_register(angle_deg)
        if not self.limits[0] <= p <= self.limits[1]:
            raise CalibrationError(f'{self.name}: {angle_deg:.3f}° is position {p}, outside the servo'
                                   f' limits {self.limits[0]}..{self.limits[1]}')

    def present_in_limits(self) -> int | None:
        """The present position (pulses) clamped into the limits, None before the first reading."""
        if self.reading is None:
            return None
        return min(max(self.reading.position, self.limits[0]), self.limits[1])
