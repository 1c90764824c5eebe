"""The Dynamixel core against a fake of its SDK adapter: set-up, moves, limits, faults, e-stop."""

import math

import pytest

from snake_msgs_py.testing import wait_until

from snake_servo_driver.dynamixel import table as T
from snake_servo_driver.dynamixel.core import DynamixelConfig, DynamixelCore
from snake_servo_driver.errors import DxlError, SafetyError
from snake_servo_driver.testing.cores import FakeDxlLink, NAMES


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def make(profile='time', directions=(1, 1, 1, 1), offsets=(0.0, 0.0, 0.0, 0.0), limit=45.0, **kw):
    clock = Clock()
    bus = FakeDxlLink(**kw)
    cfg = DynamixelConfig(port='/dev/fake', joint_names=NAMES, ids=(1, 2, 3, 4), directions=directions,
                          zero_offsets_deg=offsets, limit_deg=limit, profile=profile, poll_rate_hz=20.0)
    core = DynamixelCore(cfg, clock, bus_factory=lambda port, baud: bus)
    return core, bus, clock


def run(core, clock, seconds=1.0, step=0.01):
    end = clock.t + seconds
    while clock.t < end:
        core.service()
        clock.t += step


def started(core, bus, clock):
    """Run the start-up check, then forget its writes (the hold at torque-on among them)."""
    run(core, clock, 0.2)
    assert core.checked, core.check_state()
    bus.sync_writes.clear()


def moves(bus):
    return [d for a, n, d in bus.sync_writes if a == T.MOVE_BLOCK_ADDRESS and n == T.MOVE_BLOCK_SIZE]


def decode_move(chunk):
    return (T.decode_value(chunk[0:4]), T.decode_value(chunk[4:8]), T.decode_value(chunk[8:12], True))


def test_start_up_writes_limits_drive_mode_and_torque():
    core, bus, clock = make()
    run(core, clock, 0.2)
    assert core.checked, core.check_state()
    for i in (1, 2, 3, 4):
        assert bus.reg(i, T.MIN_POSITION_LIMIT) == 2048 - 512
        assert bus.reg(i, T.MAX_POSITION_LIMIT) == 2048 + 512
        assert bus.reg(i, T.DRIVE_MODE) & T.DRIVE_MODE_TIME_BASED
        assert bus.reg(i, T.OPERATING_MODE) == T.OPERATING_MODE_POSITION
        assert bus.reg(i, T.RETURN_DELAY_TIME) == 0
        assert bus.reg(i, T.TORQUE_ENABLE) == 1
    assert core.status(clock.t)[0] == 0


def test_velocity_profile_clears_the_time_bit_and_direction_bit():
    core, bus, clock = make(profile='velocity')
    for i in (1, 2, 3, 4):
        bus.set_reg(i, T.DRIVE_MODE, T.DRIVE_MODE_TIME_BASED | T.DRIVE_MODE_REVERSE)
    run(core, clock, 0.2)
    assert all(bus.reg(i, T.DRIVE_MODE) == 0 for i in (1, 2, 3, 4))


def test_one_sync_write_per_target_with_one_move_time():
    core, bus, clock = make()
    started(core, bus, clock)
    target = [-45.0, 45.0, -45.0, 45.0]
    speeds = [95.0, 95.0, 95.0, 95.0]
    assert core.submit_target(NAMES, [math.radians(a) for a in target],
                              [math.radians(v) for v in speeds], clock.t) == ''
    run(core, clock, 0.1)
    (m,) = moves(bus)
    assert sorted(m) == [1, 2, 3, 4]
    decoded = [decode_move(m[i]) for i in (1, 2, 3, 4)]
    assert {d[1] for d in decoded} == {round(45.0 / 95.0 * 1e3)}   # one move time, ms
    assert [d[2] for d in decoded] == [1536, 2560, 1536, 2560]
    # Then a synchronised row (Table 5's first: 95, 59, 34, 16 °/s for Δθ 42, 26, 15, 7).
    row2 = [-3.0, 19.0, -30.0, 38.0]
    v = [95.0 * abs(b - a) / 42.0 for a, b in zip(target, row2)]
    core.submit_target(NAMES, [math.radians(a) for a in row2], [math.radians(x) for x in v], clock.t)
    run(core, clock, 0.1)
    m2 = moves(bus)[-1]
    times = {decode_move(m2[i])[1] for i in (1, 2, 3, 4)}
    assert len(times) == 1 and abs(times.pop() - 42.0 / 95.0 * 1e3) <= 2   # present positions are ±0.09°


def test_direction_and_zero_offset_map_angles_and_limits():
    core, bus, clock = make(directions=(1, -1, 1, 1), offsets=(0.0, 10.0, 0.0, 0.0))
    started(core, bus, clock)
    assert bus.reg(2, T.MIN_POSITION_LIMIT) == T.position_from_rad(math.radians(-45.0 + 10.0))
    assert bus.reg(2, T.MAX_POSITION_LIMIT) == T.position_from_rad(math.radians(45.0 + 10.0))
    core.submit_target(NAMES, [0.0, math.radians(20.0), 0.0, 0.0], [], clock.t)
    run(core, clock, 0.1)
    goal = decode_move(moves(bus)[-1][2])[2]
    assert goal == T.position_from_rad(math.radians(-20.0 + 10.0))
    sample = None
    while sample is None:
        run(core, clock, 0.06)
        sample = core.sample(clock.t)
    assert math.degrees(sample.positions_rad[1]) == pytest.approx(20.0, abs=0.1)
    assert len(sample.velocities_rad_s) == 4 and len(sample.efforts_nm) == 4


def test_velocity_profile_rounds_each_joint():
    core, bus, clock = make(profile='velocity')
    started(core, bus, clock)
    core.submit_target(NAMES, [math.radians(a) for a in (-45, 45, -45, 45)],
                       [math.radians(v) for v in (95, 95, 95, 95)], clock.t)
    run(core, clock, 0.1)
    m = moves(bus)[-1]
    units = round(T.velocity_units(math.radians(95.0)))
    assert [decode_move(m[i])[1] for i in (1, 2, 3, 4)] == [units] * 4
    assert [decode_move(m[i])[0] for i in (1, 2, 3, 4)] == [0] * 4


def test_targets_beyond_the_limit_never_reach_the_bus():
    core, bus, clock = make(limit=30.0)
    started(core, bus, clock)
    assert bus.reg(1, T.MAX_POSITION_LIMIT) == T.position_from_rad(math.radians(30.0))
    for bad in ([0.6, 0, 0, 0], [float('nan'), 0, 0, 0], [0, 0, 0, -math.inf]):
        assert 'rejected' in core.submit_target(NAMES, bad, [], clock.t)
    run(core, clock, 0.1)
    assert moves(bus) == []
    with pytest.raises(SafetyError):
        core.check_limit_change(40.0)
    core.set_limit_deg(20.0)
    run(core, clock, 0.3)
    assert core.checked and bus.reg(3, T.MAX_POSITION_LIMIT) == T.position_from_rad(math.radians(20.0))


def test_bad_configuration_is_refused():
    with pytest.raises(DxlError, match='ids'):
        DynamixelCore(DynamixelConfig('/dev/x', NAMES, (1, 1, 2, 3), (1,) * 4, (0.0,) * 4),
                      bus_factory=lambda p, b: FakeDxlLink())
    with pytest.raises(DxlError, match='directions'):
        DynamixelCore(DynamixelConfig('/dev/x', NAMES, (1, 2, 3, 4), (1, 0, 1, 1), (0.0,) * 4),
                      bus_factory=lambda p, b: FakeDxlLink())
    with pytest.raises(SafetyError):
        DynamixelCore(DynamixelConfig('/dev/x', NAMES, (1, 2, 3, 4), (1,) * 4, (170.0, 0, 0, 0)),
                      bus_factory=lambda p, b: FakeDxlLink())


def test_silent_servo_is_reported_by_id_and_holds_the_gait():
    core, bus, clock = make()
    started(core, bus, clock)
    bus.silent.add(3)
    run(core, clock, 0.2)
    level, message = core.status(clock.t)
    assert level == 2 and 'ID 3' in message and 'no answer' in message and 'gait held' in message
    core.submit_target(NAMES, [0.1, 0.1, 0.1, 0.1], [], clock.t)
    run(core, clock, 0.2)
    assert moves(bus) == [] and core.counters.targets_held_fault >= 1
    assert core.values(clock.t)['joint_3.fault'].startswith('no answer')
    bus.silent.clear()
    run(core, clock, 1.0)
    assert core.checked and core.status(clock.t)[0] == 0
    n = len(moves(bus))   # the hold when torque came back on
    core.submit_target(NAMES, [0.1, 0.1, 0.1, 0.1], [], clock.t)
    run(core, clock, 0.1)
    assert len(moves(bus)) == n + 1


def test_corrupt_status_is_a_fault():
    core, bus, clock = make()
    started(core, bus, clock)
    bus.corrupt.add(2)
    run(core, clock, 0.2)
    level, message = core.status(clock.t)
    assert level == 2 and 'ID 2' in message and 'corrupt' in message


def test_hardware_error_is_decoded_held_and_cleared_by_reboot():
    core, bus, clock = make()
    started(core, bus, clock)
    bus.set_reg(4, T.HARDWARE_ERROR_STATUS, T.HW_ERROR_OVERLOAD | T.HW_ERROR_OVERHEATING)
    run(core, clock, 0.2)
    level, message = core.status(clock.t)
    assert level == 2 and 'ID 4' in message and 'overload' in message and 'overheating' in message
    ok, text = core.reboot()
    assert ok and 'ID 4' in text and bus.reboots == [4]
    run(core, clock, 0.5)
    assert core.checked and core.status(clock.t)[0] == 0
    assert bus.reg(4, T.TORQUE_ENABLE) == 1
    assert core.reboot() == (True, 'no servo reports a hardware error: nothing rebooted')


def test_disable_turns_torque_off_and_writes_no_goal():
    core, bus, clock = make()
    started(core, bus, clock)
    core.set_enabled(False)
    assert all(bus.reg(i, T.TORQUE_ENABLE) == 0 for i in (1, 2, 3, 4))
    assert 'disabled' in core.submit_target(NAMES, [0.1] * 4, [], clock.t)
    run(core, clock, 0.3)
    assert moves(bus) == [] and core.status(clock.t)[0] == 1
    core.set_enabled(True)
    assert all(bus.reg(i, T.TORQUE_ENABLE) == 1 for i in (1, 2, 3, 4))
    core.submit_target(NAMES, [0.1] * 4, [], clock.t)
    run(core, clock, 0.1)
    assert len(moves(bus)) == 2   # the hold at enable, then the target


def test_unplugged_bus_reopens_with_backoff():
    core, bus, clock = make()
    started(core, bus, clock)
    bus.unplugged = True
    run(core, clock, 0.5)
    level, message = core.status(clock.t)
    assert not core.is_open and level == 2 and ('unplugged' in message or 'no such device' in message), message
    bus.unplugged = False
    run(core, clock, 3.0)
    assert core.is_open and core.checked and core.counters.reconnects == 1


def test_sample_once_per_round_in_si_units():
    core, bus, clock = make()
    started(core, bus, clock)
    core.sample(clock.t)
    bus.set_reg(1, T.PRESENT_VELOCITY, 100)
    bus.set_reg(1, T.PRESENT_LOAD, -500)
    run(core, clock, 0.1)
    s = core.sample(clock.t)
    assert s is not None and core.sample(clock.t) is None
    assert s.velocities_rad_s[0] == pytest.approx(100 * 0.229 * 2 * math.pi / 60)
    assert s.efforts_nm[0] == pytest.approx(-0.75)


def test_one_lost_status_is_no_fault_but_a_power_loss_is_set_up_again():
    core, bus, clock = make()
    started(core, bus, clock)
    bus.silent.add(1)
    core._next_poll_at = clock.t
    core.service()   # exactly one read missed
    bus.silent.clear()
    assert core.faults() == []
    bus.silent.add(1)
    run(core, clock, 0.3)
    assert core.faults() and core.status(clock.t)[0] == 2
    bus.set_reg(1, T.TORQUE_ENABLE, 0)   # it lost power while silent
    bus.silent.clear()
    run(core, clock, 0.5)
    assert core.checked and bus.reg(1, T.TORQUE_ENABLE) == 1 and core.counters.checks_passed == 2


def test_enable_on_a_lost_bus_is_no_crash():
    core, bus, clock = make()
    started(core, bus, clock)
    core.set_enabled(False)
    bus.unplugged = True
    core.set_enabled(True)   # the hold write fails: reported, reopened later
    assert not core.is_open and core.status(clock.t)[0] == 2
    bus.unplugged = False
    run(core, clock, 3.0)
    assert core.checked and bus.reg(1, T.TORQUE_ENABLE) == 1


@pytest.mark.parametrize('mode', ['silent', 'garbage'])
def test_a_device_that_is_no_dynamixel_bus_is_never_driven(mode):
    from snake_servo_driver.dynamixel.startup import CHECK_RETRY_S
    from snake_servo_driver.testing.serial import Impostor
    imp = Impostor(mode, seed=3)
    clock = Clock()
    try:
        cfg = DynamixelConfig(port=imp.path, joint_names=NAMES, ids=(1, 2, 3, 4), directions=(1,) * 4,
                              zero_offsets_deg=(0.0,) * 4, read_margin_ms=5.0)
        core = DynamixelCore(cfg, clock)
        # Each call past the retry period is one more start-up attempt (one Ping, bounded by
        # its reply timeout): the injected clock makes every call one, with no wall-time window.
        for _ in range(4):
            core.service()
            clock.t += CHECK_RETRY_S
        assert core.is_open and not core.checked
        assert core.counters.checks_passed == 0
        level, message = core.status(clock.t)
        assert level == 2 and 'ID 1' in message and 'ping' in message, message
        # Nothing but pings reached it (one per attempt): no torque, no goal.
        def packets():
            sent = imp.received()
            starts = [i for i in range(len(sent) - 7) if sent[i:i + 4] == b'\xff\xff\xfd\x00']
            return [sent[i + 7] for i in starts] if len(starts) >= 4 else None
        assert set(wait_until(packets, 10.0, 'four instruction packets at the impostor')) == {0x01}
    finally:
        core.close()
        imp.close()


def test_poll_resumes_at_once_when_a_tiny_rate_is_raised_again():
    core, bus, clock = make()
    started(core, bus, clock)
    core.config.poll_rate_hz = 1e-300
    run(core, clock, 0.2)
    reads = core.counters.sync_reads
    run(core, clock, 0.5)
    assert core.counters.sync_reads == reads                # polling stopped at 1e-300 Hz
    core.config.poll_rate_hz = 20.0
    run(core, clock, 0.5)
    assert core.counters.sync_reads >= reads + 8            # and resumes at once at 20 Hz
