"""Gait files (YAML, CSV), built-in names, the shipped default, and the serpenoid gait."""

import math
from pathlib import Path

import pytest

from snake_gait.errors import GaitTableError
from snake_gait.files import load_gait_file, parse_csv_gait, parse_yaml_gait
from snake_gait.gaits import DEFAULT_GAIT, KHAN_FILE, find_gait_file, load_gait
from snake_gait.serpenoid import SerpenoidParams, serpenoid_angles_deg, serpenoid_gait
from snake_gait.tables import KHAN_TABLE_1_DEG, khan_gait

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def test_shipped_yaml_and_csv_equal_the_built_in_table_1():
    built_in = khan_gait()
    for name in ('khan_table1.yaml', 'khan_table1.csv'):
        gait = load_gait_file(CONFIG / name)
        assert gait.poses_deg == built_in.poses_deg
        assert gait.closed_rows_deg() == list(KHAN_TABLE_1_DEG)


def test_default_gait_is_the_shipped_file_found_without_share():
    assert DEFAULT_GAIT == KHAN_FILE
    assert find_gait_file(KHAN_FILE).is_file()
    gait = load_gait(DEFAULT_GAIT)
    assert gait.name == 'khan' and gait.source.endswith(KHAN_FILE)
    assert load_gait('khan').poses_deg == gait.poses_deg


def test_yaml_list_form_and_min_move_time(tmp_path):
    path = tmp_path / 'two.yml'
    path.write_text('[[10, -10], [-10, 10]]\n')
    gait = load_gait(str(path))
    assert gait.name == 'two' and gait.rows_per_cycle == 2
    gait = parse_yaml_gait('name: slow\nmin_move_time_s: 2\nrows: [[1, 2], [3, 4]]', 's.yaml', 's')
    assert gait.min_move_time_s == 2.0 and gait.cycle_time_s() == pytest.approx(4.0)


@pytest.mark.parametrize('text, words', [
    ('rows:\n  - [0, 0]\n  - [10, 50]\n', r'bad\.yaml: row 2, column 2: 50° is outside'),
    ('rows:\n  - [0, 0]\n  - [10, 10, 10]\n', 'bad.yaml: row 2 has 3 joints'),
    ('rows:\n  - [0, 0]\n', 'at least two rows'),
    ('rows:\n  - [0, 0]\n  - [1, abc]\n', 'row 2, column 2'),
    ('rows:\n  - [0, 0]\n  - 5\n', 'row 2 is 5'),
    ('rows: 7\n', 'expected a list of rows'),
    ('rows: [[0, 0], [1, 1]]\nspeed: 3\n', r"unknown keys \['speed'\]"),
    ('rows: [[0, 0], [1, 1]]\nunits: rad\n', 'units'),
    ('rows: [[0, 0], [1, 1]\n', 'not valid YAML'),
])
def test_bad_yaml_names_file_row_and_column(text, words):
    with pytest.raises(GaitTableError, match=words):
        parse_yaml_gait(text, 'bad.yaml', 'bad')


@pytest.mark.parametrize('text, words', [
    ('a,b\n0,0\n\n# comment\n10,46\n', r'bad\.csv: row 2 \(line 5\), column 2: 46°'),
    ('0,0\n1,\n', r'row 2 \(line 2\) has 1 joints'),
    ('0,0\n1,,2\n', r"row 2 \(line 2\), column 2: '' is not a number"),
    ('0,0\n', 'at least two rows'),
])
def test_bad_csv_names_file_row_line_and_column(text, words):
    with pytest.raises(GaitTableError, match=words):
        parse_csv_gait(text, 'bad.csv', 'bad')


def test_missing_and_unknown_gaits_say_what_was_expected(tmp_path):
    with pytest.raises(GaitTableError, match='not found'):
        load_gait('nowhere.yaml')
    with pytest.raises(GaitTableError, match='expected one of'):
        load_gait('zigzag')


def test_tighter_limit_rejects_the_paper_gait():
    with pytest.raises(GaitTableError, match='outside the joint limit ±40°'):
        load_gait('khan', limit_deg=40.0)
    with pytest.raises(GaitTableError, match='column 1'):
        load_gait(KHAN_FILE, limit_deg=40.0)


def test_six_and_eight_joint_files(tmp_path):
    for n in (6, 8):
        rows = [[(-1) ** (i + k) * 20 for i in range(n)] for k in range(2)]
        path = tmp_path / f'g{n}.yaml'
        path.write_text('rows:\n' + ''.join(f'  - {r}\n' for r in rows))
        gait = load_gait(str(path))
        assert gait.joint_count == n and len(gait.speeds_deg_s()) == 2


def test_serpenoid_rows_follow_the_formula():
    p = SerpenoidParams(amplitude_deg=30, phase_lag_deg=60, frequency_hz=0.5, offset_deg=5,
                        rows_per_cycle=10, joints=6)
    gait = serpenoid_gait(p)
    assert gait.joint_count == 6 and gait.rows_per_cycle == 10
    for k, row in enumerate(gait.poses_deg):
        t = k / (p.frequency_hz * p.rows_per_cycle)
        expect = [30 * math.sin(2 * math.pi * 0.5 * t + i * math.radians(60)) + 5 for i in range(6)]
        assert row == pytest.approx(expect)
        assert serpenoid_angles_deg(p, t) == pytest.approx(expect)
        assert all(abs(v) <= 45 for v in row)
    # Sampled at f: every move lasts 1/(f·N) = 0.2 s unless the speed limit needs longer.
    assert gait.min_move_time_s == pytest.approx(0.2)
    for delta, speeds in zip(gait.displacements_deg(), gait.speeds_deg_s(95.0)):
        duration = max(0.2, max(abs(d) for d in delta) / 95.0)
        assert speeds == pytest.approx(tuple(abs(d) / duration for d in delta))


def test_serpenoid_frequency_zero_runs_at_the_speed_limit():
    gait = serpenoid_gait(SerpenoidParams(frequency_hz=0.0))
    assert gait.min_move_time_s == 0.0
    assert all(max(s) == pytest.approx(95.0) for s in gait.speeds_deg_s(95.0))


@pytest.mark.parametrize('params, words', [
    (SerpenoidParams(amplitude_deg=40, offset_deg=10), 'exceeds the joint limit'),
    (SerpenoidParams(amplitude_deg=0), 'amplitude'),
    (SerpenoidParams(rows_per_cycle=2), 'rows per cycle'),
    (SerpenoidParams(frequency_hz=-1), 'frequency'),
    (SerpenoidParams(frequency_hz=1e-300), 'frequency 1e-300 Hz; expected 0 .* or at least 0.01'),
    (SerpenoidParams(joints=0), 'joints'),
])
def test_serpenoid_outside_limits_is_rejected(params, words):
    with pytest.raises(GaitTableError, match=words):
        serpenoid_gait(params)
