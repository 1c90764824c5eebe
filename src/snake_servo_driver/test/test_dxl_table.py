"""dxl_table: addresses and defaults as in ROBOTIS's e-manual, lookups, unit conversions."""

import math

import pytest

from snake_servo_driver.dynamixel import table as t
from snake_servo_driver.errors import DxlError


def test_addresses_and_sizes_match_the_xl430_e_manual():
    expected = {
        'Model Number': (0, 2), 'ID': (7, 1), 'Baud Rate': (8, 1), 'Return Delay Time': (9, 1),
        'Drive Mode': (10, 1), 'Operating Mode': (11, 1), 'Homing Offset': (20, 4),
        'Moving Threshold': (24, 4), 'Temperature Limit': (31, 1), 'Max Voltage Limit': (32, 2),
        'Min Voltage Limit': (34, 2), 'Velocity Limit': (44, 4), 'Max Position Limit': (48, 4),
        'Min Position Limit': (52, 4), 'Torque Enable': (64, 1), 'LED': (65, 1),
        'Status Return Level': (68, 1), 'Hardware Error Status': (70, 1),
        'Profile Acceleration': (108, 4), 'Profile Velocity': (112, 4), 'Goal Position': (116, 4),
        'Moving': (122, 1), 'Moving Status': (123, 1), 'Present PWM': (124, 2),
        'Present Load': (126, 2), 'Present Velocity': (128, 4), 'Present Position': (132, 4),
        'Present Input Voltage': (144, 2), 'Present Temperature': (146, 1)}
    for name, (address, size) in expected.items():
        r = t.register(name)
        assert (r.address, r.size) == (address, size), name
    assert t.register('Present Current', t.XM430_W350).address == 126
    with pytest.raises(DxlError, match='Present Current'):
        t.register('Present Current', t.XL430_W250)


def test_registers_do_not_overlap_and_fit_the_table():
    for m in t.MODELS.values():
        regs = t.registers(m)
        for a, b in zip(regs, regs[1:]):
            assert a.end <= b.address, (a, b)
        assert regs[-1].end <= t.TABLE_SIZE
        assert all(name in {r.name for r in regs} for name in m.defaults)


def test_move_block_is_one_contiguous_sync_write():
    assert (t.MOVE_BLOCK_ADDRESS, t.MOVE_BLOCK_SIZE) == (108, 12)
    assert t.PROFILE_VELOCITY.address == t.PROFILE_ACCELERATION.end
    assert t.GOAL_POSITION.address == t.PROFILE_VELOCITY.end


def test_eeprom_area_and_access():
    assert t.ID.eeprom and t.MIN_POSITION_LIMIT.eeprom and not t.TORQUE_ENABLE.eeprom
    assert not t.PRESENT_POSITION.writable and t.GOAL_POSITION.writable


def test_models_and_defaults():
    assert t.model('XL430-W250').number == 1060 and t.model(1060) is t.XL430_W250
    assert t.model(1020) is t.XM430_W350
    xl = t.XL430_W250.defaults
    assert (xl['Baud Rate'], xl['Return Delay Time'], xl['Operating Mode'], xl['Temperature Limit'],
            xl['Max Voltage Limit'], xl['Min Voltage Limit'], xl['Velocity Limit'],
            xl['Max Position Limit'], xl['Status Return Level'], xl['Shutdown']) == \
        (1, 250, 3, 72, 140, 60, 265, 4095, 2, 52)
    with pytest.raises(DxlError, match='XL430-W250'):
        t.model('XL999')
    assert t.register('Max Voltage Limit', t.XM430_W350).maximum == 160


def test_baud_codes():
    assert [t.BAUD_RATES[c] for c in range(5)] == [9600, 57600, 115200, 1_000_000, 2_000_000]
    assert t.baud_code(57600) == 1 and t.baud_code(1_000_000) == 3
    with pytest.raises(DxlError, match='12345'):
        t.baud_code(12345)


def test_error_decoding():
    assert t.decode_hardware_error(0) == ()
    assert t.decode_hardware_error(t.HW_ERROR_OVERLOAD | t.HW_ERROR_INPUT_VOLTAGE) == \
        ('input voltage error', 'overload error')
    assert t.decode_hardware_error(0x02) == ('bit 1',)
    assert t.decode_status_error(0) == ''
    assert t.decode_status_error(t.ERR_DATA_LIMIT) == 'data limit error'
    assert t.decode_status_error(0x80 | t.ERR_ACCESS).startswith('access error, alert')
    assert t.decode_status_error(0x80).startswith('alert')


def test_signed_encoding_round_trip():
    for size in (1, 2, 4):
        for v in (0, 1, -1, (1 << (8 * size - 1)) - 1, -(1 << (8 * size - 1))):
            data = t.encode_value(v, size)
            assert len(data) == size
            assert t.decode_value(data, signed=True) == v
            assert t.to_signed(t.to_unsigned(v, size), size) == v
    assert t.encode_value(512, 4) == bytes([0x00, 0x02, 0x00, 0x00])


def test_unit_conversions():
    assert t.position_to_rad(2048) == 0.0
    assert t.position_to_rad(3072) == pytest.approx(math.pi / 2)
    assert t.position_from_rad(-math.pi / 4) == 1536
    assert t.velocity_to_rad_s(1) == pytest.approx(0.229 * 2 * math.pi / 60)
    assert t.velocity_units(t.velocity_to_rad_s(123)) == pytest.approx(123)
    assert t.acceleration_to_rad_s2(1) == pytest.approx(214.577 * 2 * math.pi / 3600)
    assert t.acceleration_units(t.acceleration_to_rad_s2(7)) == pytest.approx(7)
    assert t.load_to_fraction(-500) == pytest.approx(-0.5)
    assert t.current_to_a(100) == pytest.approx(0.269)
    assert t.voltage_to_v(120) == pytest.approx(12.0)
    assert t.temperature_to_c(40) == 40.0
    assert t.return_delay_s(250) == pytest.approx(500e-6)
    # t1 = 64 * PV / PA ms; the units agree: 0.229 rpm / 214.577 rev/min² = 64.03 ms.
    assert t.accel_time_ms(100, 64) == pytest.approx(100.0)
    assert 60_000 * t.VELOCITY_UNIT_RPM / t.ACCELERATION_UNIT_RPM2 == pytest.approx(64.0, rel=1e-3)
    assert t.accel_time_ms(100, 0) == 0.0
