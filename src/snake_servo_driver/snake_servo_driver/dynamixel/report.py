"""The Dynamixel core's /diagnostics content (no rclpy): one level and message, and the
counters, bus figures, per-joint ID/feedback/fault and the last move as key/values."""

from __future__ import annotations

import math
from typing import Protocol

from snake_msgs_py import contract

from snake_servo_driver.common.report import ERROR, OK, WARN, common_values, reject_status, reject_values
from snake_servo_driver.common.targets import TargetQueue
from snake_servo_driver.dynamixel import table as T
from snake_servo_driver.dynamixel.config import DynamixelConfig
from snake_servo_driver.dynamixel.feedback import DxlCounters
from snake_servo_driver.dynamixel.joint import DxlJoint


class Reported(Protocol):
    """What the report reads of the Dynamixel core: its config, joints, counters and state."""

    config: DynamixelConfig
    counters: DxlCounters
    targets: TargetQueue
    joints: list[DxlJoint]
    last_move: dict[str, object]
    last_target_t: float | None
    poll_rate_fit_hz: float

    @property
    def is_open(self) -> bool:
        """True while the bus is open."""

    @property
    def device(self) -> str:
        """What the port resolved to at the last open."""

    @property
    def link_state(self) -> str:
        """What the bus connection is doing ('open', or why not)."""

    @property
    def checked(self) -> bool:
        """True once every servo passed the start-up check."""

    @property
    def check_s(self) -> float | None:
        """How long the last passed start-up check took (s)."""

    @property
    def torque_on(self) -> bool:
        """True once torque is on on every servo."""

    def check_state(self) -> str:
        """Why goals are held back ('' once the check passed)."""

    def faults(self) -> list[tuple[DxlJoint, str]]:
        """(joint, reason) of every faulted joint."""


def status(core: Reported, now: float) -> tuple[int, str]:
    """Overall diagnostic level and message."""
    cfg = core.config
    if not core.is_open:
        return ERROR, contract.cap_reason(f'port {cfg.port}: {core.link_state}')
    faults = core.faults()
    if faults:
        text = '; '.join(f'ID {j.dxl_id} ({j.name}): {f}' for j, f in faults)
        return ERROR, contract.cap_reason(f'{text}; gait held')
    if not core.checked:
        return ERROR, contract.cap_reason(f'port {cfg.port}: {core.check_state()}')
    ages = [now - j.reading.t if j.reading else math.inf for j in core.joints]
    if max(ages) > cfg.stale_after_s:
        return ERROR, (f'no fresh status from every servo within {cfg.stale_after_s} s:'
                       ' joint_states stopped')
    if not core.targets.enabled:
        return WARN, 'disabled (emergency stop): torque off, no goal is written'
    return reject_status(core.targets, now) or (OK, 'running')


def values(core: Reported, now: float) -> dict[str, object]:
    """Counters, bus figures, per-joint ID/feedback/fault and the last move."""
    cfg = core.config
    out = common_values(cfg.port, cfg.baudrate, core.link_state, core.targets)
    out['device'] = core.device
    out['profile'] = cfg.profile
    out['torque'] = 'on' if core.torque_on else 'off'
    out['start_check'] = 'passed' if core.checked else core.check_state()
    out['start_check_ms'] = '' if core.check_s is None else core.check_s * 1e3
    out['poll_rate_target_hz'] = cfg.poll_rate_hz
    out['poll_rate_fit_hz'] = core.poll_rate_fit_hz
    out.update(vars(core.counters))
    out['last_target_age_s'] = '' if core.last_target_t is None else now - core.last_target_t
    out.update(reject_values(core.targets, now))
    for j in core.joints:
        p = j.name
        out[f'{p}.id'] = j.dxl_id
        out[f'{p}.model'] = '' if j.model is None else j.model.name
        out[f'{p}.fault'] = j.fault()
        out[f'{p}.hardware_error_status'] = j.hardware_error
        r = j.reading
        out[f'{p}.position_deg'] = '' if r is None else j.to_angle_deg(r.position)
        out[f'{p}.temperature_c'] = '' if r is None else T.temperature_to_c(r.temperature)
        out[f'{p}.input_voltage_v'] = '' if r is None else T.voltage_to_v(r.voltage)
        out[f'{p}.moving'] = '' if r is None else r.moving
    for k, v in core.last_move.items():
        out[f'move.{k}'] = v
    return out
