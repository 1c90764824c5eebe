"""The Dynamixel core's parts on their own: configuration check, status judgement, decoding."""

import dataclasses

import pytest

from snake_servo_driver.dynamixel import table as T
from snake_servo_driver.dynamixel.config import DynamixelConfig
from snake_servo_driver.dynamixel.feedback import (FEEDBACK_SIZE, MISSES_FOR_FAULT, DxlCounters, decode_reading,
                                            judge_status)
from snake_servo_driver.dynamixel.joint import DxlJoint
from snake_servo_driver.dynamixel.link import COMM_RX_TIMEOUT, COMM_SUCCESS, Status
from snake_servo_driver.errors import DxlError
from snake_servo_driver.testing.cores import NAMES


def config(**kw):
    base = dict(port='/dev/null', joint_names=NAMES, ids=(1, 2, 3, 4), directions=(1,) * 4,
                zero_offsets_deg=(0.0,) * 4)
    base.update(kw)
    return DynamixelConfig(**base)


@pytest.mark.parametrize('change, field, value', [
    (dict(ids=(1, 1, 2, 3)), 'ids', '[1, 1, 2, 3]'), (dict(ids=(1, 2, 3)), 'ids', '3 entries'),
    (dict(directions=(1, 0, 1, 1)), 'directions', '[1, 0, 1, 1]'),
    (dict(zero_offsets_deg=(0.0, 181.0, 0.0, 0.0)), 'zero_offsets_deg', '181.0'),
    (dict(profile='fast'), 'profile', 'fast'), (dict(ramp_fraction=0.6), 'ramp_fraction', '0.6'),
    (dict(baudrate=12345), 'baudrate', '12345'), (dict(return_delay_us=3), 'return_delay_us', '3')])
def test_the_config_check_names_the_field_and_the_value(change, field, value):
    cfg = config(**change)
    got, reason = cfg.problem()
    assert got == field and value in reason and 'expected' in reason, reason
    with pytest.raises(DxlError):
        cfg.check()
    assert field in {f.name for f in dataclasses.fields(DynamixelConfig)}


def test_a_good_config_has_no_problem():
    assert config(return_delay_us=500, ramp_fraction=0.5).problem() == ('', '')


def test_every_checked_field_maps_to_a_node_parameter():
    from snake_servo_driver.dynamixel.params import PARAMETER_OF
    fields = {f.name for f in dataclasses.fields(DynamixelConfig)}
    assert set(PARAMETER_OF) <= fields
    for change, field in (({'ids': (1, 1, 2, 3)}, 'ids'), ({'baudrate': 1}, 'baudrate'),
                          ({'return_delay_us': 1}, 'return_delay_us')):
        assert PARAMETER_OF[config(**change).problem()[0]] == 'dynamixel.' + field


def test_a_status_of_the_wrong_length_is_corrupt_and_faults_after_the_misses():
    j, counters = DxlJoint('joint_1', 1, 1, 0.0), DxlCounters()
    short = Status(bytes(FEEDBACK_SIZE - 1), COMM_SUCCESS, 0)
    for k in range(MISSES_FOR_FAULT):
        assert j.fault() == ''
        assert judge_status(j, short, FEEDBACK_SIZE, counters)
    assert 'corrupt' in j.fault() and counters.corrupt_status == MISSES_FOR_FAULT
    assert not judge_status(j, Status(bytes(FEEDBACK_SIZE), COMM_SUCCESS, 0), FEEDBACK_SIZE, counters)
    assert j.misses == 0


def test_a_silent_servo_and_a_status_error_are_told_apart():
    j, counters = DxlJoint('joint_1', 1, 1, 0.0), DxlCounters()
    for _ in range(MISSES_FOR_FAULT):
        judge_status(j, Status(None, COMM_RX_TIMEOUT, 0), 1, counters)
    assert 'no answer' in j.fault() and counters.no_answer == MISSES_FOR_FAULT
    assert judge_status(j, Status(b'\x00', COMM_SUCCESS, T.ERR_DATA_LIMIT), 1, counters)
    assert j.fault().startswith('status error') and counters.status_errors == 1


def test_decoding_refuses_a_block_of_another_length_and_reads_signed_fields():
    j = DxlJoint('joint_1', 1, -1, 0.0)
    with pytest.raises(DxlError, match='expected'):
        decode_reading(j, bytes(FEEDBACK_SIZE + 1), 0.0)
    block = bytearray(FEEDBACK_SIZE)
    off = T.PRESENT_VELOCITY.address - T.MOVING.address
    block[off:off + 4] = T.encode_value(-5, 4)
    off = T.PRESENT_POSITION.address - T.MOVING.address
    block[off:off + 4] = T.encode_value(1024, 4)
    r = decode_reading(j, bytes(block), 2.5)
    assert (r.t, r.velocity, r.position) == (2.5, -5, 1024)
    assert j.to_angle_deg(r.position) == pytest.approx(90.0)   # direction -1: 1024 is +90°
