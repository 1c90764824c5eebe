"""Dynamixel move encoding: a joint target -> the 12-byte Profile Acceleration, Profile
Velocity, Goal Position block (108..119) of every servo, for one Group Sync Write (no I/O).

Time-based profile (Drive Mode bit 2): every joint of a target gets the same move time
T = max_j |Δθ_j| / v_j (the planner's synchronised speeds), never shorter than
max_j |Δθ_j| / max_speed_deg_s, so they arrive together by construction. Velocity-based
profile: Profile Velocity per joint, v_j rounded to 0.229 rpm units (the usual driver).
"""

from __future__ import annotations

import math
from typing import Sequence

from snake_msgs_py import contract

from snake_servo_driver.dynamixel import table as T
from snake_servo_driver.dynamixel.joint import DxlJoint

# The hold move after start-up or an e-stop, back into the limits: slow and safe.
HOLD_MOVE_MS = 1000
HOLD_SPEED_RPM = 10.0


def move_block(acceleration: int, velocity: int, goal: int) -> bytes:
    """Profile Acceleration, Profile Velocity, Goal Position as the block at MOVE_BLOCK_ADDRESS."""
    return T.encode_value(acceleration, 4) + T.encode_value(velocity, 4) + T.encode_value(goal, 4)


def hold_blocks(joints: Sequence[DxlJoint], profile: str) -> dict[int, bytes]:
    """ID -> move block that holds each read joint where it is (clamped into its limits)."""
    velocity = HOLD_MOVE_MS if profile == 'time' else round(HOLD_SPEED_RPM / T.VELOCITY_UNIT_RPM)
    data = {}
    for j in joints:
        present = j.present_in_limits()
        if present is not None:
            data[j.dxl_id] = move_block(0, velocity, present)
    return data


def plan_move(joints: Sequence[DxlJoint], cmd: contract.JointCommand, profile: str, max_speed_deg_s: float,
              ramp_fraction: float) -> tuple[dict[int, bytes], dict[str, object]]:
    """The Sync Write data (ID -> 12 bytes at 108) of ``cmd`` and a summary of the move (s, ms)."""
    top = max_speed_deg_s
    deltas, speeds = [], []
    for k, j in enumerate(joints):
        target = math.degrees(cmd.positions[k])
        start = target if j.reading is None else j.to_angle_deg(j.reading.position)
        deltas.append(abs(target - start))
        v = math.degrees(cmd.velocities[k]) if cmd.velocities else top
        speeds.append(min(v, top) if math.isfinite(v) else top)
    # The planner synchronises the speeds (|Δθ|/v equal for every joint); the move time
    # honours every joint's speed and never beats the top speed.
    move_s = max([d / top for d in deltas] + [d / v for d, v in zip(deltas, speeds) if v > 1e-9])
    goals = [j.to_register(math.degrees(cmd.positions[k])) for k, j in enumerate(joints)]
    data: dict[int, bytes] = {}
    info: dict[str, object] = {'profile': profile, 'ideal_move_s': move_s}
    if profile == 'time':
        move_ms = min(max(1, round(move_s * 1e3)), T.MAX_PROFILE_TIME_MS)
        ramp_ms = round(ramp_fraction * move_ms)
        info['move_ms'] = move_ms
        for j, goal in zip(joints, goals):
            data[j.dxl_id] = move_block(ramp_ms, move_ms, goal)
    else:
        top_units = max(1, math.floor(T.velocity_units(math.radians(top))))
        for k, (j, goal) in enumerate(zip(joints, goals)):
            # The speed that moves the joint |Δθ| in the move time, in 0.229 rpm steps.
            v = deltas[k] / move_s if move_s > 0 else top
            units = min(top_units, max(1, round(T.velocity_units(math.radians(v)))))
            info[f'{j.name}.profile_velocity'] = units
            data[j.dxl_id] = move_block(0, units, goal)
    return data, info
