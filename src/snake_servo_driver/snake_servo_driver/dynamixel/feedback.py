"""Dynamixel feedback: judging status packets (faults), decoding the Sync Read block into
SI joint samples, and how often the bus carries a poll round (no I/O, no rclpy).

Units come from dxl_table: position 4096 per turn, velocity 0.229 rpm, effort from Present
Load (XL430) or Present Current (XM430) through the model's N·m per unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from snake_servo_driver.common.counters import Counters
from snake_servo_driver.common.interface import JointSample
from snake_servo_driver.dynamixel import table as T
from snake_servo_driver.dynamixel.joint import DxlJoint, Reading
from snake_servo_driver.dynamixel.link import COMM_RX_CORRUPT, COMM_RX_TIMEOUT, COMM_SUCCESS, Status, comm_text
from snake_servo_driver.errors import DxlError

# The feedback block of one Sync Read: Moving(122) .. Present Temperature(146).
FEEDBACK_ADDRESS = T.MOVING.address
FEEDBACK_SIZE = T.PRESENT_TEMPERATURE.end - T.MOVING.address
# Share of the bus the poll may take at most; the rest is for moves and error reads.
POLL_BUS_SHARE = 0.7
# Consecutive reads a servo must miss (no or corrupt status) before it is a fault: one lost
# packet on a loaded host or a noisy bus only costs one joint_states round.
MISSES_FOR_FAULT = 2


@dataclass
class DxlCounters(Counters):
    """The shared counters plus the Dynamixel bus's own."""

    sync_reads: int = 0
    no_answer: int = 0
    corrupt_status: int = 0
    status_errors: int = 0
    hardware_error_reads: int = 0
    torque_writes: int = 0
    reboots: int = 0
    targets_held_fault: int = 0


def judge_status(j: DxlJoint, st: Status, size: int, counters: DxlCounters) -> bool:
    """Record a failed, erroneous or not ``size``-byte status of ``j``; True if its data cannot be used."""
    # A status of the wrong length is as unusable as a corrupt one (checked before any decoding).
    comm = COMM_RX_CORRUPT if st.comm == COMM_SUCCESS and (st.data is None or len(st.data) != size) else st.comm
    if comm != COMM_SUCCESS:
        if comm == COMM_RX_TIMEOUT:
            counters.no_answer += 1
        elif comm == COMM_RX_CORRUPT:
            counters.corrupt_status += 1
        counters.timeouts += 1
        j.misses += 1
        if j.misses >= MISSES_FOR_FAULT:
            j.comm_fault = comm_text(comm)
        return True
    j.misses = 0
    j.alert = bool(st.error & T.STATUS_ALERT)
    if st.error & T.STATUS_ERROR_MASK:
        counters.status_errors += 1
        j.comm_fault = 'status error: ' + T.decode_status_error(st.error & T.STATUS_ERROR_MASK)
        return True
    return False


def decode_reading(j: DxlJoint, data: bytes, t: float) -> Reading:
    """The feedback block ``data`` (FEEDBACK_SIZE bytes from FEEDBACK_ADDRESS) of ``j``, read at ``t`` (s)."""
    if len(data) != FEEDBACK_SIZE:
        raise DxlError(f'ID {j.dxl_id}: feedback block of {len(data)} bytes; expected {FEEDBACK_SIZE}')

    def field(reg: T.Register) -> int:
        off = reg.address - FEEDBACK_ADDRESS
        return T.decode_value(data[off:off + reg.size], reg.signed)
    effort_reg = j.model.effort if j.model is not None else T.PRESENT_LOAD
    return Reading(t, field(T.MOVING), field(effort_reg), field(T.PRESENT_VELOCITY),
                   field(T.PRESENT_POSITION), field(T.PRESENT_INPUT_VOLTAGE), field(T.PRESENT_TEMPERATURE))


def sample_of(joints: Sequence[DxlJoint], t: float) -> JointSample:
    """The joint vector (rad, rad/s, N·m) of every joint's reading, stamped ``t`` (s)."""
    pos, vel, eff = [], [], []
    for j in joints:
        r = j.reading
        if r is None:
            raise DxlError(f'ID {j.dxl_id} ({j.name}): no reading yet; expected one for every joint')
        pos.append(math.radians(j.to_angle_deg(r.position)))
        vel.append(j.direction * T.velocity_to_rad_s(r.velocity))
        eff.append(j.direction * T.effort_to_nm(j.model, r.effort) if j.model is not None else 0.0)
    return JointSample(t, tuple(pos), tuple(vel), tuple(eff))


def poll_rate_fit_hz(round_wire_s: float, servos: int, return_delay_us: int) -> float:
    """Most poll rounds per second (Hz) within POLL_BUS_SHARE of the bus, given one round's wire time (s)."""
    # Each servo waits its Return Delay Time before answering.
    return POLL_BUS_SHARE / (round_wire_s + servos * return_delay_us * 1e-6)
