"""Tables 2 and 3: interpolation both ways, YAML loading, validation naming the entry."""

from pathlib import Path

import pytest
import yaml

from snake_servo_driver.sc16a.calibration import (PAPER_POSITION_TABLE, PAPER_SPEED_TABLE,
                                            calibration_from_dict, default_calibration,
                                            interpolate, joint_calibration, load_calibration)
from snake_servo_driver.errors import CalibrationError

NAMES = ('joint_1', 'joint_2', 'joint_3', 'joint_4')
CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'calibration.yaml'


def test_position_table_2():
    cal = joint_calibration('j')
    assert cal.position_value(0.0) == 811
    assert cal.position_value(-45.0) == 420
    assert cal.position_value(45.0) == 1202
    assert cal.position_value(22.5) == round((811 + 1202) / 2)
    assert cal.position_value(-10.0) == round(811 - 391 / 45 * 10)
    assert cal.angle_deg(811) == 0.0
    assert cal.angle_deg(1202) == 45.0
    assert cal.angle_deg(1006.5) == pytest.approx(22.5)
    # Beyond the table the end segment extends (the servo reaches 0-1463).
    assert cal.angle_deg(1463) == pytest.approx(45 + (1463 - 1202) * 45 / 391)


def test_position_outside_servo_range_is_an_error():
    with pytest.raises(CalibrationError, match='outside 0–1463'):
        joint_calibration('j').position_value(100.0)


def test_speed_table_3_both_ways():
    cal = joint_calibration('j')
    for speed_deg_s, value in PAPER_SPEED_TABLE:
        assert cal.speed_value(speed_deg_s) == value
        assert cal.speed_deg_s(value) == speed_deg_s
    assert cal.speed_value(95) == 63
    assert cal.speed_value(59) == round(40 + 10 * 9 / 14)   # 46.4 -> 46
    assert cal.speed_deg_s(61) == pytest.approx(82 + 13 / 3)
    assert cal.speed_value(200) == 63      # clamped, never extrapolated
    assert cal.speed_value(0.0) == 1       # never 0
    assert cal.speed_value(-5.0) == 1


def test_interpolate_helper():
    assert interpolate(5, [0, 10], [0, 100], extrapolate=False) == 50
    assert interpolate(15, [0, 10], [0, 100], extrapolate=False) == 100
    assert interpolate(15, [0, 10], [0, 100], extrapolate=True) == 150
    assert interpolate(-5, [0, 10, 20], [0, 100, 120], extrapolate=True) == -50


def test_shipped_yaml_equals_builtin_default():
    shipped = load_calibration(CONFIG, NAMES)
    builtin = default_calibration(NAMES)
    for n in NAMES:
        assert shipped[n].position.as_pairs() == builtin[n].position.as_pairs()
        assert shipped[n].speed.as_pairs() == builtin[n].speed.as_pairs()
    assert builtin['joint_1'].position.as_pairs() == [list(p) for p in PAPER_POSITION_TABLE]


def test_per_joint_override_and_reversed_servo():
    data = {'default': yaml.safe_load(CONFIG.read_text())['default'],
            'joints': {'joint_3': {'position': [[-45, 1202], [0, 811], [45, 420]]}}}
    cal = calibration_from_dict(data, NAMES)
    assert cal['joint_3'].position_value(45) == 420
    assert cal['joint_3'].angle_deg(420) == 45
    assert cal['joint_1'].position_value(45) == 1202


@pytest.mark.parametrize('patch, match', [
    ({'position': [[-45, 420], [0, 420], [45, 1202]]}, r'joint_2.position\[1\].*monotonic'),
    ({'position': [[-45, 420], [0, 811], [45, 1500]]}, r'joint_2.position\[2\].*1500.*outside 0–1463'),
    ({'position': [[0, 420], [-45, 811]]}, r'joint_2.position\[1\].*not greater'),
    ({'speed': [[2, 0], [95, 63]]}, r'joint_2.speed\[0\].*value 0 is outside 1–63'),
    ({'speed': [[2, 1], [50, 70]]}, r'joint_2.speed\[1\].*70.*outside 1–63'),
    ({'speed': [[2, 1]]}, r'joint_2.speed: expected a list of at least 2'),
    ({'speed': [[2, 1], ['x', 3]]}, r'joint_2.speed\[1\].*not a pair of numbers'),
    ({'speed': [[2, 1], [float('nan'), 3]]}, r'joint_2.speed\[1\].*not finite'),
    ({'sped': [[2, 1], [3, 3]]}, r"joint_2: unknown keys \['sped'\]"),
])
def test_validation_names_the_entry(patch, match):
    with pytest.raises(CalibrationError, match=match):
        calibration_from_dict({'joints': {'joint_2': patch}}, NAMES)


def test_unknown_joint_and_bad_file(tmp_path):
    with pytest.raises(CalibrationError, match='joint_9'):
        calibration_from_dict({'joints': {'joint_9': {}}}, NAMES)
    bad = tmp_path / 'bad.yaml'
    bad.write_text('default: [unclosed')
    with pytest.raises(CalibrationError, match='not valid YAML'):
        load_calibration(bad, NAMES)
    with pytest.raises(CalibrationError, match='cannot read'):
        load_calibration(tmp_path / 'missing.yaml', NAMES)
