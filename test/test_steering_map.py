"""The shipped steering tables agree with the world model, and the follower passes a short bend.

snake_gait ships the maps as data (it may not import snake_kinematics); this test recomputes
a few of their points in snake_kinematics' friction model, the way
src/snake_kinematics/scripts/steering_map.py made them.
"""

from __future__ import annotations

import math

import pytest

from snake_gait.gaits import load_gait
from snake_gait.steering import steering_map_for
from snake_kinematics import body, course, steering

L = body.DEFAULT_HALF_LENGTH_M


@pytest.mark.parametrize('gait, bias_deg', [('khan', 0.0), ('khan', 20.0), ('khan', -30.0),
                                            ('serpenoid', 10.0)])
def test_shipped_points_match_the_model(gait, bias_deg):
    smap = steering_map_for(load_gait(gait))
    assert smap.link_half_length_m == L       # the table is in metres for the model's l
    point = smap.at_bias(bias_deg)
    assert any(p.bias_deg == bias_deg for p in smap.points), 'a measured point, not interpolated'
    motion = steering.evaluate_cycle(smap.steered_rows(bias_deg), body.CrossGeometry(L))
    assert point.turn_per_cycle_rad == pytest.approx(motion.turn_rad, abs=1e-4)
    assert point.advance_per_cycle_m == pytest.approx(motion.advance_m, rel=1e-3)
    assert point.curvature_per_m == pytest.approx(motion.curvature_per_m, abs=1e-3)


def test_table_1_meets_the_goal_of_issue_10():
    # Smallest turning radius ≤ 5 l while advancing ≥ 1.5 l per cycle.
    smap = steering_map_for(load_gait('khan'))
    ok = [p for p in smap.points if p.advance_per_cycle_m >= 1.5 * L and p.curvature_per_m != 0.0]
    assert min(p.turning_radius_m for p in ok) <= 5.0 * L


def test_a_short_gentle_bend_is_followed_through_the_map():
    # A short course (seconds): the follower steers left through the map and gets out.
    smap = steering_map_for(load_gait('khan'))
    corridor = course.Corridor(3.0 * L, 1.0 * L, math.radians(20.0), 10.0 * L, 1.0 * L)
    # Calibrated at two steering points only (a left bend needs no right turn).
    estimator = course.PoseEstimator([course.calibrate(smap.steered_rows(b)) for b in (0.0, 10.0)])

    def rows(kappa: float):
        return smap.steered_rows(smap.for_curvature(kappa)[0].bias_deg)

    run = course.run_course(corridor, smap.base.poses_deg, rows, 6.0 * L, estimator,
                            smap.curvature_range_per_m(), max_cycles=6)
    assert run.reached_end
    assert max(run.curvatures) > 0.0                   # it turned left
    heading = run.estimates[-1][2]
    assert heading == pytest.approx(math.radians(20.0), abs=math.radians(8.0))
    assert run.min_clearance_m > -0.5 * L
