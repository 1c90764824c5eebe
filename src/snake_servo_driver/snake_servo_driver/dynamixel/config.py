"""What the Dynamixel core is configured with, and the check of it (no I/O, no rclpy)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from snake_msgs_py import contract

from snake_servo_driver.common.targets import MAX_LIMIT_DEG
from snake_servo_driver.dynamixel import table as T
from snake_servo_driver.dynamixel.link import SDK_MARGIN_MS
from snake_servo_driver.errors import DxlError

PROFILES = ('time', 'velocity')
# Longest time-based ramp, as a fraction of the move (the e-manual caps it at half the move).
MAX_RAMP_FRACTION = 0.5
# Largest zero offset (deg from position 2048): the servo's half turn.
MAX_ZERO_OFFSET_DEG = 180.0
# Longest Return Delay Time (µs) the register holds.
MAX_RETURN_DELAY_US = round(T.RETURN_DELAY_TIME.maximum * T.RETURN_DELAY_UNIT_S * 1e6)


@dataclass
class DynamixelConfig:
    """Everything the Dynamixel core needs, in the units its names carry."""

    port: str
    joint_names: tuple[str, ...]
    ids: tuple[int, ...]
    directions: tuple[int, ...]
    zero_offsets_deg: tuple[float, ...]
    baudrate: int = T.DEFAULT_BAUD
    limit_deg: float = MAX_LIMIT_DEG
    poll_rate_hz: float = 30.0
    profile: str = 'time'
    ramp_fraction: float = 0.0             # time-based: Profile Acceleration = fraction × T
    max_speed_deg_s: float = contract.JOINT_SPEED_LIMIT_DEG_S
    read_margin_ms: float = SDK_MARGIN_MS  # reply wait beyond the wire time
    error_check_period_s: float = 1.0
    return_delay_us: int = 0               # Return Delay Time written at start-up (factory 500)
    target_max_age_s: float = 0.5
    stale_after_s: float = 0.5
    reconnect_min_s: float = 0.2
    reconnect_max_s: float = 2.0

    def problem(self) -> tuple[str, str]:
        """(field, reason) of the first unusable value, ('', '') if there is none."""
        n = len(self.joint_names)
        for what, seq in (('ids', self.ids), ('directions', self.directions),
                          ('zero_offsets_deg', self.zero_offsets_deg)):
            if len(seq) != n:
                return what, f'{what} has {len(seq)} entries for {n} joints; expected one per joint'
        if len(set(self.ids)) != n or any(not 0 <= i <= T.MAX_ID for i in self.ids):
            return 'ids', f'ids {list(self.ids)}: expected {n} different IDs in 0..{T.MAX_ID}'
        if any(d not in (1, -1) for d in self.directions):
            return 'directions', f'directions {list(self.directions)}: expected 1 or -1 each'
        if any(not math.isfinite(o) or abs(o) > MAX_ZERO_OFFSET_DEG for o in self.zero_offsets_deg):
            return ('zero_offsets_deg',
                    f'zero_offsets_deg {list(self.zero_offsets_deg)}: expected finite, within'
                    f' ±{MAX_ZERO_OFFSET_DEG:g}°')
        if self.profile not in PROFILES:
            return 'profile', f'profile {contract.quote(self.profile)}; expected one of {list(PROFILES)}'
        if not 0.0 <= self.ramp_fraction <= MAX_RAMP_FRACTION:
            return 'ramp_fraction', (f'ramp_fraction {self.ramp_fraction}: expected 0..{MAX_RAMP_FRACTION}'
                                     ' (the e-manual caps the ramp at half the move)')
        try:
            T.baud_code(self.baudrate)
        except DxlError as err:
            return 'baudrate', str(err)
        units = self.return_delay_us / (T.RETURN_DELAY_UNIT_S * 1e6)
        if not (units == int(units) and T.RETURN_DELAY_TIME.minimum <= units <= T.RETURN_DELAY_TIME.maximum):
            return 'return_delay_us', (
                f'return_delay_us {self.return_delay_us}: expected an even number of µs'
                f' within 0..{MAX_RETURN_DELAY_US}')
        return '', ''

    def check(self) -> None:
        """DxlError naming the first unusable value."""
        _field, reason = self.problem()
        if reason:
            raise DxlError(reason)

    @property
    def return_delay_units(self) -> int:
        """Return Delay Time register value of ``return_delay_us`` (2 µs units)."""
        return round(self.return_delay_us / (T.RETURN_DELAY_UNIT_S * 1e6))
