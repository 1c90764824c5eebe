"""Dynamixel start-up set-up of one servo through the bus adapter: Ping, model, torque off,
Return Delay Time, Drive Mode, Operating Mode, Min/Max Position Limit, Hardware Error Status.

Each step is one SDK call bounded by its reply timeout; a step that fails returns the reason
(the core retries later). No rclpy.
"""

from __future__ import annotations

from typing import Sequence

from snake_msgs_py import contract

from snake_servo_driver.dynamixel import table as T
from snake_servo_driver.dynamixel.joint import DxlJoint
from snake_servo_driver.dynamixel.link import COMM_SUCCESS, DxlLink, comm_text
from snake_servo_driver.errors import DxlError

# Retry period (s) of a start-up check step that failed (a servo that does not answer).
CHECK_RETRY_S = 0.5


def write_register(bus: DxlLink, j: DxlJoint, reg: T.Register, value: int) -> str:
    """Write one register of joint ``j``'s servo ('' or why it failed)."""
    comm, error = bus.write(j.dxl_id, reg.address, reg.size, value)
    if comm != COMM_SUCCESS:
        return f'{reg.name}: {comm_text(comm)}'
    if error & T.STATUS_ERROR_MASK:
        return f'{reg.name} = {value}: {T.decode_status_error(error)}'
    return ''


def drive_mode(present: int, time_based: bool) -> int:
    """Drive Mode(10) value from the servo's ``present`` one: reverse bit cleared, profile bit set."""
    # Direction is the driver's ``dxl_directions``, so the servo's own reverse bit is cleared.
    mode = present & ~(T.DRIVE_MODE_REVERSE | T.DRIVE_MODE_TIME_BASED)
    return mode | T.DRIVE_MODE_TIME_BASED if time_based else mode


def setup_servo(bus: DxlLink, j: DxlJoint, time_based: bool, return_delay_units: int) -> str:
    """Ping, model, and the EEPROM set-up of one servo (torque off first): '' if all went well."""
    number, comm, _error = bus.ping(j.dxl_id)
    if comm != COMM_SUCCESS:
        return f'ping: {comm_text(comm)}'
    try:
        j.model = T.model(number)
    except DxlError as err:
        return str(err)
    present, comm, _error = bus.read(j.dxl_id, T.DRIVE_MODE.address, T.DRIVE_MODE.size)
    if comm != COMM_SUCCESS:
        return f'{T.DRIVE_MODE.name}: {comm_text(comm)}'
    lo, hi = j.limits
    for reg, value in ((T.TORQUE_ENABLE, 0), (T.RETURN_DELAY_TIME, return_delay_units),
                       (T.DRIVE_MODE, drive_mode(present, time_based)),
                       (T.OPERATING_MODE, T.OPERATING_MODE_POSITION),
                       (T.MIN_POSITION_LIMIT, lo), (T.MAX_POSITION_LIMIT, hi)):
        reason = write_register(bus, j, reg, value)
        if reason:
            return reason
    hw, comm, _error = bus.read(j.dxl_id, T.HARDWARE_ERROR_STATUS.address, T.HARDWARE_ERROR_STATUS.size)
    if comm == COMM_SUCCESS:
        j.hardware_error = hw
    j.comm_fault = ''
    return ''


class StartupCheck:
    """Where the start-up check of one connection stands: one servo set up per step, the
    whole check again from the first servo after a failure, retried every CHECK_RETRY_S."""

    def __init__(self) -> None:
        self.passed = False
        self.check_s: float | None = None   # how long the last passed check took (s)
        self.reset('not checked yet')

    def reset(self, reason: str) -> None:
        """Start over: nothing is set up on this connection; ``reason`` says why."""
        self.passed = False
        self.index = 0
        self.started: float | None = None
        self.retry_at = float('-inf')
        self.reason = reason

    def due(self, now: float) -> bool:
        """True when the next step may run (not waiting out a retry), ``now`` in s."""
        return now >= self.retry_at

    def step(self, bus: DxlLink, joints: Sequence[DxlJoint], now: float, time_based: bool,
             return_delay_units: int) -> bool:
        """Set up the next servo; True once the last one is set up (the feedback read is next)."""
        if self.started is None:
            self.started = now
        j = joints[self.index]
        reason = setup_servo(bus, j, time_based, return_delay_units)
        if reason:
            self.fail(j, reason, now, from_start=False)
            return False
        self.index += 1
        return self.index >= len(joints)

    def fail(self, j: DxlJoint, reason: str, now: float, from_start: bool = True) -> None:
        """Record why servo ``j`` failed the check; retry after CHECK_RETRY_S (from the first servo)."""
        if from_start:
            self.index = 0
        self.reason = contract.cap_reason(f'ID {j.dxl_id} ({j.name}): {reason}')
        self.retry_at = now + CHECK_RETRY_S

    def succeed(self, now: float) -> None:
        """Every servo set up and read: goals may be written."""
        self.passed = True
        self.check_s = None if self.started is None else now - self.started
        self.reason = ''
