"""The simulated X servo on an injected clock: profiles (time-based, velocity-based, trapezoid),
live registers, control-table write rules, hardware errors and Reboot."""

import math

import pytest

from snake_servo_driver.dynamixel import table as tbl
from snake_servo_driver.sim.dynamixel_servo import DxlServo, PULSES_PER_S_PER_VELOCITY


def servo(dxl_id=1, position=2048, drive_mode=0, **kw):
    moves = []
    s = DxlServo(dxl_id, position=position, listener=moves.append, **kw)
    assert s.write(tbl.DRIVE_MODE.address, bytes([drive_mode]), 0.0) == 0
    assert s.write(tbl.TORQUE_ENABLE.address, b'\x01', 0.0) == 0
    return s, moves


def move_block(accel, velocity, goal):
    """Profile Acceleration, Profile Velocity, Goal Position: the 12 bytes at 108."""
    return b''.join(tbl.encode_value(v, 4) for v in (accel, velocity, goal))


def first_time_stopped(s, t0, t1, step=1e-4):
    """First sample time from t0 at which Moving(122) reads 0 (0.1 ms steps)."""
    n = 0
    while t0 + n * step <= t1:
        t = t0 + n * step
        s.refresh(t)
        if s.get('Moving') == 0:
            return t
        n += 1
    return None


def test_time_based_joints_arrive_together():
    starts = [2048, 1500, 3000, 2048]
    goals = [2600, 1400, 2100, 2049]
    servos = [servo(i + 1, p, tbl.DRIVE_MODE_TIME_BASED) for i, p in enumerate(starts)]
    # A first move, so that the second one starts with the servos at different velocities.
    for (s, _), g in zip(servos, goals):
        assert s.write(108, move_block(100, 400, g), 1.0) == 0
    t = 1.25
    for (s, _), g in zip(servos, starts):
        assert s.write(108, move_block(200, 800, g), t) == 0
    arrivals = [s.move.t_arrival for s, _ in servos]
    assert max(arrivals) - min(arrivals) < 1e-9
    assert arrivals[0] == pytest.approx(t + 0.8, abs=1e-9)
    # Sampled as the host would see it: Moving drops within 1 ms on all, on the goal.
    seen = [first_time_stopped(s, t, t + 1.0) for s, _ in servos]
    assert None not in seen
    assert max(seen) - min(seen) <= 1e-3
    assert [s.get('Present Position') for s, _ in servos] == starts
    for (s, moves), g in zip(servos, starts):
        s.update(t + 0.8)
        assert [m.superseded for m in moves] == [True, False]
        assert moves[-1].goal_position == g and moves[-1].time_based


def test_time_based_trapezoid_shape():
    s, _ = servo(drive_mode=tbl.DRIVE_MODE_TIME_BASED)
    assert s.write(108, move_block(250, 1000, 3048), 0.0) == 0
    # 1000 pulses in 1 s with 0.25 s ramps: cruise at 1000 / 0.75 pulses/s.
    peak = 1000 / 0.75
    assert s.profile.velocity(0.5) == pytest.approx(peak)
    assert s.profile.velocity(0.125) == pytest.approx(peak / 2)
    assert s.position_at(0.25) == pytest.approx(2048 + peak * 0.25 / 2)
    assert s.position_at(1.0) == 3048
    s.refresh(0.5)
    assert s.get('Moving Status') & tbl.MOVING_STATUS_PROFILE_MASK == tbl.PROFILE_TYPE_TRAPEZOIDAL
    # Profile Acceleration is capped at half the move time: a triangle.
    assert s.write(108, move_block(900, 1000, 2048), 2.0) == 0
    assert s.move.t_arrival == pytest.approx(3.0)
    assert s.profile.velocity(2.5) == pytest.approx(-2 * 1000 / 1.0)


def test_velocity_based_rounding_spreads_arrivals():
    # The usual driver: one ideal move time, Profile Velocity rounded per joint (rectangular).
    distances = [37, 250, 611, 1023]
    move_s = 0.5
    arrivals = []
    for i, d in enumerate(distances):
        s, _ = servo(i + 1)
        units = round(d / move_s / PULSES_PER_S_PER_VELOCITY)
        assert s.write(108, move_block(0, units, 2048 + d), 0.0) == 0
        expected = d / (units * PULSES_PER_S_PER_VELOCITY)
        assert s.move.t_arrival == pytest.approx(expected, abs=1e-12)
        arrivals.append(s.move.t_arrival)
    # The rounding of a 0.229 rpm unit alone spreads these arrivals by more than 1 ms.
    assert max(arrivals) - min(arrivals) > 1e-3


def test_velocity_based_trapezoid_follows_e_manual_t1():
    s, _ = servo()
    pv, pa = 100, 10                       # t1 = 64 * 100 / 10 = 640 ms by the e-manual
    assert s.write(108, move_block(pa, pv, 4000), 0.0) == 0
    v = pv * PULSES_PER_S_PER_VELOCITY
    a = pa * tbl.ACCELERATION_UNIT_RPM2 * tbl.POSITION_PER_TURN / 3600
    t1 = v / a
    assert t1 == pytest.approx(tbl.accel_time_ms(pv, pa) / 1000, rel=1e-3)
    assert s.move.t_arrival == pytest.approx(1952 / v + v / a)
    s.refresh(t1 + 0.1)
    assert s.get('Present Velocity') == pv
    assert s.get('Moving') == 1
    assert s.get('Moving Status') == tbl.PROFILE_TYPE_TRAPEZOIDAL | tbl.MOVING_STATUS_PROFILE_ONGOING
    s.refresh(s.move.t_arrival)
    assert (s.get('Present Position'), s.get('Present Velocity'), s.get('Moving')) == (4000, 0, 0)
    assert s.get('Moving Status') & tbl.MOVING_STATUS_IN_POSITION


def test_velocity_based_short_move_is_a_triangle_and_zero_is_velocity_limit():
    s, _ = servo()
    assert s.write(108, move_block(10, 100, 2148), 0.0) == 0
    s.refresh(0.01)
    assert s.get('Moving Status') & tbl.MOVING_STATUS_PROFILE_MASK == tbl.PROFILE_TYPE_TRIANGULAR
    a = 10 * tbl.ACCELERATION_UNIT_RPM2 * tbl.POSITION_PER_TURN / 3600
    assert s.move.t_arrival == pytest.approx(2 * math.sqrt(100 / a))
    t = s.move.t_arrival
    s2, _ = servo(2)
    assert s2.write(108, move_block(0, 0, 3048), t) == 0     # 0 = infinite: runs at Velocity Limit
    limit = s2.get('Velocity Limit') * PULSES_PER_S_PER_VELOCITY
    assert s2.move.t_arrival - t == pytest.approx(1000 / limit)


def test_new_goal_while_moving_keeps_position_and_velocity_continuous():
    s, moves = servo()
    assert s.write(108, move_block(20, 200, 4000), 0.0) == 0
    t = 0.4
    p, v = s.position_at(t), s.profile.velocity(t)
    assert v > 0
    assert s.write(tbl.GOAL_POSITION.address, tbl.encode_value(1000, 4), t) == 0
    eps = 1e-6
    assert s.position_at(t + eps) == pytest.approx(p, abs=0.01)
    assert s.profile.velocity(t + eps) == pytest.approx(v, rel=1e-3)
    assert moves[0].superseded
    assert s.position_at(s.move.t_arrival) == 1000


def test_write_rules_follow_the_e_manual():
    s, _ = servo()
    # EEPROM with torque on: access error, nothing changed.
    assert s.write(tbl.MIN_POSITION_LIMIT.address, tbl.encode_value(1000, 4), 0.0) == tbl.ERR_ACCESS
    assert s.get('Min Position Limit') == 0
    assert s.write(tbl.PRESENT_POSITION.address, tbl.encode_value(5, 4), 0.0) == tbl.ERR_ACCESS
    assert s.write(tbl.GOAL_POSITION.address, b'\x00\x08', 0.0) == tbl.ERR_DATA_LENGTH
    assert s.write(tbl.STATUS_RETURN_LEVEL.address, b'\x03', 0.0) == tbl.ERR_DATA_RANGE
    assert s.write(66, b'\x00', 0.0) == tbl.ERR_ACCESS            # no register at 66
    assert s.write(tbl.TORQUE_ENABLE.address, b'\x00', 0.0) == 0
    for r, v in ((tbl.MIN_POSITION_LIMIT, 1536), (tbl.MAX_POSITION_LIMIT, 2560)):
        assert s.write(r.address, tbl.encode_value(v, 4), 0.0) == 0
    assert s.write(tbl.TORQUE_ENABLE.address, b'\x01', 0.0) == 0
    # Goal outside Min/Max Position Limit: data limit error, the whole block refused.
    assert s.write(108, move_block(5, 50, 2600), 0.0) == tbl.ERR_DATA_LIMIT
    assert (s.get('Profile Velocity'), s.get('Goal Position'), s.move) == (0, 2048, None)
    assert s.write(108, move_block(5, 50, 2560), 0.0) == 0
    assert s.move is not None and s.move.goal_position == 2560


def test_torque_on_takes_goal_from_present_position_and_torque_off_stops():
    s, moves = servo()
    assert s.write(108, move_block(0, 100, 3000), 0.0) == 0
    assert s.write(tbl.TORQUE_ENABLE.address, b'\x00', 0.5) == 0
    stopped = s.position_at(0.5)
    assert moves[-1].superseded and s.position_at(2.0) == round(stopped)
    assert s.write(tbl.TORQUE_ENABLE.address, b'\x01', 3.0) == 0
    assert s.get('Goal Position') == round(stopped)


def test_hardware_error_cuts_torque_until_reboot():
    s, moves = servo()
    assert s.write(tbl.TORQUE_ENABLE.address, b'\x00', 0.0) == 0
    assert s.write(tbl.MIN_POSITION_LIMIT.address, tbl.encode_value(1000, 4), 0.0) == 0
    assert s.write(tbl.TORQUE_ENABLE.address, b'\x01', 0.0) == 0
    assert s.write(108, move_block(0, 100, 3000), 0.0) == 0
    assert s.status_error() == 0
    s.inject_hardware_error(tbl.HW_ERROR_OVERLOAD, 0.3)
    assert s.hardware_error == tbl.HW_ERROR_OVERLOAD
    assert s.status_error() == tbl.STATUS_ALERT
    assert s.status_error(tbl.ERR_DATA_LIMIT) == tbl.STATUS_ALERT | tbl.ERR_DATA_LIMIT
    assert not s.torque_on and moves[-1].superseded
    held = s.position_at(0.3)
    # Only Reboot brings torque back: the write is taken but torque stays off, nothing moves.
    assert s.write(tbl.TORQUE_ENABLE.address, b'\x01', 0.4) == 0
    assert not s.torque_on
    assert s.write(tbl.GOAL_POSITION.address, tbl.encode_value(2000, 4), 0.4) == 0
    assert s.position_at(5.0) == round(held) and s.move is None
    s.reboot(1.0)
    assert (s.hardware_error, s.status_error(), s.torque_on) == (0, 0, False)
    assert s.get('Min Position Limit') == 1000          # EEPROM survives the reboot
    assert s.get('Goal Position') == round(held)
    assert s.write(tbl.TORQUE_ENABLE.address, b'\x01', 1.1) == 0 and s.torque_on


def test_hardware_error_outside_shutdown_keeps_torque():
    s, _ = servo()
    s.inject_hardware_error(tbl.HW_ERROR_INPUT_VOLTAGE, 0.0)    # not in the default Shutdown 0x34
    assert s.torque_on and s.status_error() == tbl.STATUS_ALERT


def test_reverse_mode_mirrors_the_shaft():
    normal, _ = servo(1)
    reverse, _ = servo(2, drive_mode=tbl.DRIVE_MODE_REVERSE)
    for s in (normal, reverse):
        assert s.write(108, move_block(0, 200, 3048), 0.0) == 0
    t = 2.0
    assert normal.shaft_position(t) == 3048 and reverse.shaft_position(t) == 1048
    reverse.refresh(t)
    assert reverse.get('Present Position') == 3048     # registers stay in the servo's frame


def test_live_registers_and_model_effort():
    s, _ = servo(model=tbl.XM430_W350, voltage_v=11.1, temperature_c=41.0)
    assert s.write(108, move_block(10, 100, 3000), 0.0) == 0
    s.refresh(0.1)
    assert s.get('Present Current') > 0             # accelerating forwards
    assert s.get('Present Input Voltage') == 111 and s.get('Present Temperature') == 41
    assert s.get('Model Number') == 1020
    err, data = s.read(tbl.PRESENT_POSITION.address, 4, 0.1)
    assert err == 0 and tbl.decode_value(data, True) == round(s.position_at(0.1))
    assert s.read(tbl.TABLE_SIZE - 1, 2, 0.1)[0] == tbl.ERR_ACCESS
    assert s.read(0, 0, 0.1)[0] == tbl.ERR_DATA_LENGTH


def test_indirect_addresses_read_and_write_scattered_registers_as_one_block():
    s, _ = servo()
    targets = [132, 133, 134, 135, tbl.HARDWARE_ERROR_STATUS.address, 116, 117, 118, 119]
    for k, a in enumerate(targets):
        assert s.write(tbl.INDIRECT_ADDRESS[k].address, tbl.encode_value(a, 2), 0.0) == 0
    first = tbl.INDIRECT_DATA[0].address
    assert s.write(first + 5, tbl.encode_value(3000, 4), 0.0) == 0       # Goal Position through 6..9
    assert s.move is not None and s.move.goal_position == 3000
    s.inject_hardware_error(tbl.HW_ERROR_OVERHEATING, 0.1)
    err, data = s.read(first, 5, 0.1)
    assert err == 0
    assert tbl.decode_value(data[:4], True) == round(s.position_at(0.1)) and data[4] == tbl.HW_ERROR_OVERHEATING
    # Half of a register through indirect data is a data length error, as a direct write.
    assert s.write(tbl.INDIRECT_ADDRESS[7].address, tbl.encode_value(200, 2), 0.2) == 0
    assert s.write(first + 5, b'\x00\x08\x00\x00', 0.2) == tbl.ERR_DATA_LENGTH
    # The factory mapping points each data byte at itself: plain storage.
    assert s.write(first + 20, b'\x2a', 0.2) == 0 and s.read(first + 20, 1, 0.2) == (0, b'\x2a')
