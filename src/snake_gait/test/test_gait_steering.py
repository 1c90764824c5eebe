"""Steering maps: the shipped tables, the inverse, clamping, and rows that never leave the joint limits."""

import math

import numpy as np
import pytest

from snake_msgs_py.contract import JOINT_LIMIT_DEG

from snake_gait.errors import SteeringMapError
from snake_gait.gaits import load_gait
from snake_gait.serpenoid import SerpenoidParams, serpenoid_gait
from snake_gait.steering import (
    SteeringMap, SteeringPoint, load_map_file, parse_map, steer_rows, steering_map_for)
from snake_gait.tables import khan_gait, make_gait

BUILT_IN = ('khan', 'serpenoid')


@pytest.fixture(params=BUILT_IN)
def smap(request) -> SteeringMap:
    found = steering_map_for(load_gait(request.param))
    assert found is not None, request.param
    return found


def test_every_built_in_gait_has_a_map_and_other_gaits_none():
    assert steering_map_for(load_gait('khan')).family == 'bias_clipped'
    assert steering_map_for(load_gait('serpenoid')).gait_name == 'serpenoid'
    assert steering_map_for(serpenoid_gait(SerpenoidParams(amplitude_deg=20.0))) is None
    other = make_gait('other', [(-10, 10, -10, 10), (10, -10, 10, -10)])
    assert steering_map_for(other) is None


def test_points_sorted_and_curvature_monotone(smap):
    b = [p.bias_deg for p in smap.points]
    k = [p.curvature_per_m for p in smap.points]
    assert b == sorted(b) and len(set(b)) == len(b)
    assert all(k1 > k0 for k0, k1 in zip(k, k[1:]))
    lo, hi = smap.curvature_range_per_m()
    assert lo < 0.0 < hi
    # Positive bias turns left (CCW): positive curvature and positive turn.
    for p in smap.points:
        if abs(p.bias_deg) > 1e-9:
            assert math.copysign(1.0, p.curvature_per_m) == math.copysign(1.0, p.bias_deg)
            assert math.copysign(1.0, p.turn_per_cycle_rad) == math.copysign(1.0, p.bias_deg)


def test_map_is_left_right_symmetric_within_5_percent(smap):
    by_bias = {round(p.bias_deg, 6): p for p in smap.points}
    pairs = [(p, by_bias[round(-b, 6)]) for b, p in by_bias.items() if b > 0]
    assert len(pairs) >= 3
    for left, right in pairs:
        worst = max(abs(left.curvature_per_m), abs(right.curvature_per_m))
        assert abs(left.curvature_per_m + right.curvature_per_m) <= 0.05 * worst, left.bias_deg
        assert left.advance_per_cycle_m == pytest.approx(right.advance_per_cycle_m, rel=0.05)


def test_at_bias_interpolates_and_refuses_outside_the_range(smap):
    a, b = smap.points[3], smap.points[4]
    mid = smap.at_bias((a.bias_deg + b.bias_deg) / 2.0)
    assert mid.curvature_per_m == pytest.approx((a.curvature_per_m + b.curvature_per_m) / 2.0)
    assert mid.advance_per_cycle_m == pytest.approx((a.advance_per_cycle_m + b.advance_per_cycle_m) / 2.0)
    assert mid.turn_per_cycle_rad == pytest.approx(mid.curvature_per_m * mid.advance_per_cycle_m)
    assert smap.at_bias(a.bias_deg) == a
    lo, hi = (p.bias_deg for p in (smap.points[0], smap.points[-1]))
    for bad in (lo - 0.01, hi + 0.01, math.nan, math.inf):
        with pytest.raises(SteeringMapError, match='expected'):
            smap.at_bias(bad)
        with pytest.raises(SteeringMapError):
            smap.steered_gait(bad)


def test_for_curvature_inverts_at_bias(smap):
    lo, hi = (p.bias_deg for p in (smap.points[0], smap.points[-1]))
    for bias in np.linspace(lo, hi, 41):
        point = smap.at_bias(float(bias))
        back, clamped = smap.for_curvature(point.curvature_per_m)
        assert not clamped
        assert back.bias_deg == pytest.approx(bias, abs=1e-9)
    kmin, kmax = smap.curvature_range_per_m()
    for k in np.linspace(kmin, kmax, 41):
        point, clamped = smap.for_curvature(float(k))
        assert not clamped and point.curvature_per_m == pytest.approx(k, abs=1e-9)


def test_for_curvature_clamps_to_the_range_and_says_so(smap):
    kmin, kmax = smap.curvature_range_per_m()
    point, clamped = smap.for_curvature(kmax * 3.0)
    assert clamped and point == smap.points[-1]
    point, clamped = smap.for_curvature(kmin * 3.0)
    assert clamped and point == smap.points[0]
    assert smap.for_curvature(kmax) == (smap.points[-1], False)
    straight, clamped = smap.for_curvature(0.0)
    assert not clamped and abs(straight.bias_deg) < 1.0
    with pytest.raises(SteeringMapError, match='finite'):
        smap.for_curvature(math.nan)


def test_steered_rows_never_leave_the_joint_limits(smap):
    lo, hi = (p.bias_deg for p in (smap.points[0], smap.points[-1]))
    for bias in np.linspace(lo, hi, 33):
        gait = smap.steered_gait(float(bias))
        assert gait.rows_per_cycle == smap.base.rows_per_cycle
        assert gait.min_move_time_s == smap.base.min_move_time_s
        assert max(abs(v) for row in gait.poses_deg for v in row) <= JOINT_LIMIT_DEG
    # The transforms themselves clip or scale whatever bias they get.
    rows = khan_gait().poses_deg
    for family in ('bias_clipped', 'bias_stroke_rows'):
        for bias in (-200.0, -45.0, 30.0, 90.0):
            out = steer_rows(rows, family, bias, stroke_rows=(2, 3, 5, 6))
            assert max(abs(v) for row in out for v in row) <= JOINT_LIMIT_DEG
    for bias in (-44.9, -20.0, 20.0, 44.9):
        out = steer_rows(rows, 'bias_scaled', bias)
        assert max(abs(v) for row in out for v in row) <= JOINT_LIMIT_DEG + 1e-12
    with pytest.raises(SteeringMapError, match='no room'):
        steer_rows(rows, 'bias_scaled', 45.0)


def test_zero_bias_plays_the_gait_itself(smap):
    np.testing.assert_allclose(smap.steered_gait(0.0).poses_deg, smap.base.poses_deg, atol=1e-12)


def test_serpenoid_bias_is_its_offset():
    smap = steering_map_for(load_gait('serpenoid'))
    for bias in (-15.0, -7.5, 4.0, 15.0):
        want = serpenoid_gait(SerpenoidParams(offset_deg=-bias))
        np.testing.assert_allclose(smap.steered_gait(bias).poses_deg, want.poses_deg, atol=1e-9)


def test_families_transform_rows_as_documented():
    rows = ((-45.0, 45.0, -45.0, 45.0), (-3.0, 19.0, -30.0, 38.0))
    assert steer_rows(rows, 'bias_clipped', 10.0) == [(-45.0, 35.0, -45.0, 35.0),
                                                       (-13.0, 9.0, -40.0, 28.0)]
    assert steer_rows(rows, 'bias_stroke_rows', 10.0, stroke_rows=(2,)) == [
        rows[0], (-13.0, 9.0, -40.0, 28.0)]
    scaled = steer_rows(rows, 'bias_scaled', 9.0)
    np.testing.assert_allclose(scaled[0], [-45.0, 27.0, -45.0, 27.0])
    with pytest.raises(SteeringMapError, match='family'):
        steer_rows(rows, 'sideways', 1.0)


GOOD = '''
gait: test
family: bias_clipped
link_half_length_m: 0.05
rows: [[-10, 10], [10, -10]]
points:
  - [-10, -2.0, -0.2, 0.1]
  - [0, 0.0, 0.0, 0.1]
  - [10, 2.0, 0.2, 0.1]
'''


def test_parse_map_reads_a_good_file_and_rejects_bad_ones():
    base = make_gait('test', [(-10, 10), (10, -10)])
    smap = parse_map(GOOD, 'good.yaml', base)
    assert smap.link_half_length_m == 0.05
    assert smap.points[2] == SteeringPoint(10.0, 2.0, 0.2, 0.1)
    bad = {
        'not monotone': GOOD.replace('[10, 2.0, 0.2, 0.1]', '[10, -3.0, 0.2, 0.1]'),
        'not sorted': GOOD.replace('[10, 2.0', '[-20, 2.0'),
        'nan': GOOD.replace('[0, 0.0, 0.0, 0.1]', '[0, .nan, 0.0, 0.1]'),
        'zero advance': GOOD.replace('[0, 0.0, 0.0, 0.1]', '[0, 0.0, 0.0, 0.0]'),
        'short row': GOOD.replace('[0, 0.0, 0.0, 0.1]', '[0, 0.0]'),
        'unknown key': GOOD + 'speed: 3\n',
        'family': GOOD.replace('bias_clipped', 'wiggle'),
        'link': GOOD.replace('0.05', '-1'),
        'not yaml': 'points: [',
        'huge': GOOD + '#' * 300_000,
    }
    for what, text in bad.items():
        with pytest.raises(SteeringMapError):
            parse_map(text, f'{what}.yaml', base)


def test_load_map_file_reads_and_names_a_missing_file(tmp_path):
    base = make_gait('test', [(-10, 10), (10, -10)])
    path = tmp_path / 'steering_test.yaml'
    path.write_text(GOOD)
    assert load_map_file(path, base).curvature_range_per_m() == (-2.0, 2.0)
    with pytest.raises(SteeringMapError, match='cannot read'):
        load_map_file(tmp_path / 'missing.yaml', base)
