"""One gait cycle in the world model: turn, advance and curvature; the corridor and its follower."""

import math
from pathlib import Path

import numpy as np
import pytest

from snake_kinematics import body, course, steering
from snake_kinematics.errors import GeometryError

ROWS = np.loadtxt(Path(__file__).with_name('table1_deg.csv'), delimiter=',')[:-1]
L = body.DEFAULT_HALF_LENGTH_M
LIMIT_DEG = 45.0


def biased(bias_deg: float) -> np.ndarray:
    """Table 1 with the joint offset −bias_deg, clipped (+ bias turns left)."""
    return np.clip(ROWS - bias_deg, -LIMIT_DEG, LIMIT_DEG)


@pytest.fixture(scope='module')
def straight() -> steering.CycleMotion:
    return steering.evaluate_cycle(ROWS)


def test_zero_bias_goes_straight_about_two_link_half_lengths(straight):
    assert abs(math.degrees(straight.turn_rad)) < 0.2
    assert straight.advance_m == pytest.approx(2.0 * L, rel=0.05)
    assert straight.turning_radius_m > 100 * L
    # The outline sweeps about 2.46 l, a little more than the body's own width (2.06 l).
    assert 2.1 * L < straight.swept_width_m < 2.8 * L


def test_a_negative_joint_offset_turns_left_and_a_positive_one_right(straight):
    left = steering.evaluate_cycle(biased(10.0))
    right = steering.evaluate_cycle(biased(-10.0))
    assert math.degrees(left.turn_rad) > 5.0 and left.curvature_per_m > 0.0
    assert math.degrees(right.turn_rad) < -5.0 and right.curvature_per_m < 0.0
    # Mirror images within 5 %.
    assert left.curvature_per_m == pytest.approx(-right.curvature_per_m, rel=0.05)
    assert left.advance_m == pytest.approx(right.advance_m, rel=0.05)
    # Turning left, the band the outline sweeps lies outside (right of) the centroid's path.
    assert left.band_offset_m < straight.band_offset_m < right.band_offset_m


def test_motion_between_recovers_a_known_rigid_motion():
    # A body moved by a rotation of 0.3 rad about (0, 2 m): a left turn of radius 2 m for
    # every point the same distance from the centre; the reference point is at the origin.
    poses = np.zeros((3, 3))
    poses[:, 0] = [0.1, 0.0, -0.1]
    turn, centre = 0.3, np.array([0.0, 2.0])
    c, s = math.cos(turn), math.sin(turn)
    rot = np.array([[c, -s], [s, c]])
    after = poses.copy()
    after[:, :2] = (poses[:, :2] - centre) @ rot.T + centre
    after[:, 2] += turn
    motion = steering.motion_between(poses, after, poses[None, :, :])
    assert motion.turn_rad == pytest.approx(turn)
    assert motion.curvature_per_m == pytest.approx(0.5)
    assert motion.advance_m == pytest.approx(2.0 * turn)
    assert steering.arc_of_motion(2.0, 0.0) == 2.0


def test_bad_rows_are_refused():
    with pytest.raises(GeometryError, match='expected'):
        steering.evaluate_cycle([[0.0, 0.0, 0.0, 0.0]])
    with pytest.raises(GeometryError, match='finite'):
        steering.evaluate_cycle([[0.0, 0.0], [math.nan, 1.0]])


def test_corridor_clearance_and_arc_length():
    cor = course.Corridor(width_m=3.0, entry_m=4.0, bend_rad=math.pi / 2, bend_radius_m=2.0, exit_m=5.0)
    assert cor.length_m == pytest.approx(4.0 + math.pi + 5.0)
    pts = np.array([[0.0, 0.0], [0.0, 1.0], [-10.0, -1.5], [6.0, 2.0], [6.0, 10.0], [20.0, 0.0]])
    dist, s = cor.locate(pts)
    np.testing.assert_allclose(dist[:4], [0.0, 1.0, 1.5, 0.0], atol=1e-12)
    assert s[3] == pytest.approx(4.0 + math.pi)           # the arc's end
    assert s[4] == pytest.approx(4.0 + math.pi + 8.0)     # on the exit straight
    assert cor.clearance(pts)[5] < 0.0                    # far outside
    x, y, h = cor.point_at(4.0 + math.pi / 2)
    assert (x, y, h) == pytest.approx((4.0 + 2.0 * math.sin(math.pi / 4), 2.0 - 2.0 * math.cos(math.pi / 4),
                                       math.pi / 4))
    with pytest.raises(GeometryError, match='width'):
        course.Corridor(0.0, 1.0, 0.1, 1.0, 1.0)


def test_pure_pursuit_curvature_sign():
    assert course.pure_pursuit_curvature(np.zeros(2), 0.0, (1.0, 1.0)) == pytest.approx(1.0)
    assert course.pure_pursuit_curvature(np.zeros(2), 0.0, (1.0, -1.0)) == pytest.approx(-1.0)
    assert course.pure_pursuit_curvature(np.zeros(2), 0.0, (2.0, 0.0)) == 0.0


def test_straight_corridor_is_crawled_through_with_the_straight_gait_clearance():
    # Steering that ignores the command: the follower runs, the body crawls straight, and
    # the outline keeps (3 − 2.46)/2 ≈ 0.27 l from either wall.
    cor = course.Corridor(3.0 * L, 4.0 * L, 0.0, 0.0, 0.0)
    run = course.run_course(cor, ROWS, lambda kappa: ROWS, 4.0 * L, max_cycles=3)
    assert run.reached_end and run.passed
    assert 0.2 * L < run.min_clearance_m < 0.35 * L
    assert run.cycles == pytest.approx(2.0, abs=0.5)
    assert all(abs(k) < 0.05 / L for k in run.curvatures)
