"""The virtual chassis (base_link), its twist and its drift covariance, without ROS."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from snake_kinematics import body, chassis, world
from snake_kinematics.errors import GeometryError

TABLE1_DEG = np.loadtxt(Path(__file__).with_name('table1_deg.csv'), delimiter=',')

L = 0.05


def test_a_straight_body_has_its_chassis_at_the_mean_pointing_to_the_head():
    poses = body.link_poses([0.0] * 4, L)
    x, y, yaw = chassis.chassis_poses(poses)
    # Link 1 at the origin, the others behind it along −x: the middle link is the centre.
    assert (x, y) == pytest.approx((-4 * L, 0.0))
    assert yaw == pytest.approx(0.0)


@pytest.mark.parametrize('pose', [(0.3, -0.2, 2.5), (-1.0, 4.0, -3.0), (0.0, 0.0, math.pi - 1e-9)])
@pytest.mark.parametrize('theta_deg', [(0, 0, 0, 0), (-45, 45, -45, 45), (35, -25, 13, 3),
                                       (30, 30, 30, 30)])
def test_a_moved_body_gives_the_moved_frame(pose, theta_deg):
    theta = np.radians(theta_deg)
    local = chassis.chassis_poses(body.link_poses(theta, L))
    moved = chassis.chassis_poses(body.link_poses(theta, L, pose))
    expected = body.compose(pose, local[None, :])[0]
    assert moved[:2] == pytest.approx(expected[:2], abs=1e-12)
    assert float(body.wrap_angle(moved[2] - expected[2])) == pytest.approx(0.0, abs=1e-9)


def test_origin_is_the_mean_and_x_the_direction_of_largest_spread():
    theta = np.radians([35, -25, 13, 3])
    poses = body.link_poses(theta, L, (0.1, 0.2, 0.7))
    x, y, yaw = chassis.chassis_poses(poses)
    centred = poses[:, :2] - poses[:, :2].mean(axis=0)
    assert (x, y) == pytest.approx(tuple(poses[:, :2].mean(axis=0)))
    # The first right singular vector of the centred positions, up to sign.
    axis = np.linalg.svd(centred)[2][0]
    assert abs(axis @ (math.cos(yaw), math.sin(yaw))) == pytest.approx(1.0, abs=1e-12)
    # And the sign: x from the tail towards the head.
    assert (poses[0, :2] - poses[-1, :2]) @ (math.cos(yaw), math.sin(yaw)) > 0.0


def test_batches_give_what_single_bodies_give():
    # A single body goes through the plain-Python path, a batch through numpy: they agree.
    rng = np.random.default_rng(3)
    theta = rng.uniform(-0.9, 0.9, (200, 4))
    origin = rng.uniform(-2.0, 2.0, (200, 3))
    poses = body.link_poses(theta, L, origin)
    batch = chassis.chassis_poses(poses)
    single = np.array([chassis.chassis_poses(p) for p in poses])
    assert batch == pytest.approx(single, abs=1e-12)
    previous = rng.uniform(-math.pi, math.pi, 200)
    batch = chassis.chassis_poses(poses, previous)
    single = np.array([chassis.chassis_poses(p, y) for p, y in zip(poses, previous)])
    assert batch == pytest.approx(single, abs=1e-12)


def test_within_the_joint_limits_the_axis_is_well_defined_and_points_to_the_head():
    # The claims of the module docstring, over a grid of the ±50° box the node accepts.
    grid = np.radians(np.linspace(-50.0, 50.0, 11))
    theta = np.array(list(itertools.product(grid, repeat=4)))
    poses = body.link_poses(theta, L)
    _, phi, anisotropy = chassis.principal_axis(poses[..., :2])
    assert anisotropy.min() > 0.46
    head = poses[:, 0, :2] - poses[:, -1, :2]
    cos = np.abs(np.cos(phi) * head[:, 0] + np.sin(phi) * head[:, 1]) / np.linalg.norm(head, axis=1)
    assert cos.min() > math.cos(math.radians(6.0))


def _gait_poses(cycles: int = 2, step_deg: float = 0.5) -> np.ndarray:
    """Link poses of the world model along Table 1, every small joint step (k, 5, 3)."""
    rows = np.radians(TABLE1_DEG)
    model = world.WorldModel(4, body.CrossGeometry(L), max_step_rad=math.radians(2.0))
    model.reset(rows[0])
    out = [model.state.poses.copy()]
    for _ in range(cycles):
        for a, b in zip(rows[:-1], rows[1:]):
            n = int(math.ceil(np.max(np.abs(b - a)) / math.radians(step_deg)))
            for k in range(1, n + 1):
                out.append(model.track(a + (b - a) * k / n).copy())
    return np.array(out)


def test_the_frame_is_continuous_along_the_gait():
    poses = _gait_poses()
    seq = chassis.chassis_sequence(poses)
    dyaw = np.abs(body.wrap_angle(np.diff(seq[:, 2])))
    step = np.hypot(*np.diff(seq[:, :2], axis=0).T)
    # Joint steps of 0.5°: the chassis turns by a fraction of that and moves by a small
    # fraction of l (a solve, every 2°, moves it most); a flip or swap would turn it by 90° or 180°.
    assert dyaw.max() < math.radians(2.0)
    assert step.max() < 0.2 * L
    # Its heading swings much less than the head link's (±45° per row): the point of it.
    head_swing = np.ptp(np.unwrap(poses[:, 0, 2]))
    assert np.ptp(np.unwrap(seq[:, 2])) < 0.2 * head_swing
    # The tracker gives the same as the sequence, and x points to the head throughout.
    tracker = chassis.ChassisTracker()
    tracked = np.array([tracker.update(p) for p in poses])
    assert tracked == pytest.approx(seq)
    head = poses[:, 0, :2] - poses[:, -1, :2]
    assert np.all(np.cos(seq[:, 2]) * head[:, 0] + np.sin(seq[:, 2]) * head[:, 1] > 0.0)


def test_the_sign_follows_the_previous_axis_and_a_degenerate_body_keeps_it():
    straight = body.link_poses([0.0] * 4, L)
    # Given a previous axis pointing backwards, continuity wins over the head rule.
    assert chassis.chassis_poses(straight, previous_yaw=math.pi - 0.1)[2] == pytest.approx(-math.pi)
    # Four points on a square: equal principal moments, no principal axis; the previous kept.
    square = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    _, _, anisotropy = chassis.principal_axis(square[:, :2])
    assert anisotropy < chassis.DEGENERATE_ANISOTROPY
    assert chassis.chassis_poses(square, previous_yaw=0.3)[2] == pytest.approx(0.3)
    # Without a previous axis: from the tail (last point) to the head (first).
    assert chassis.chassis_poses(square)[2] == pytest.approx(math.pi / 4)


def test_bad_shapes_raise_a_geometry_error():
    with pytest.raises(GeometryError, match='expected'):
        chassis.chassis_poses(np.zeros((5, 2)))
    with pytest.raises(GeometryError, match='expected'):
        chassis.TwistEstimator(-1.0)


def test_twist_is_in_the_body_frame():
    est = chassis.TwistEstimator(window_s=0.0)
    yaw = 0.8
    assert est.update(0.0, (1.0, 2.0, yaw)) == (0.0, 0.0, 0.0)
    # 0.1 m forward along the heading and a turn of 0.02 rad in 0.5 s.
    forward = (1.0 + 0.1 * math.cos(yaw), 2.0 + 0.1 * math.sin(yaw), yaw + 0.02)
    vx, vy, wz = est.update(0.5, forward)
    assert vx == pytest.approx(0.2, rel=1e-3)
    assert abs(vy) < 0.002
    assert wz == pytest.approx(0.04)
    # Sideways to the left is +y.
    est.reset()
    est.update(0.0, (0.0, 0.0, math.pi / 2))
    vx, vy, _ = est.update(1.0, (-0.3, 0.0, math.pi / 2))
    assert (vx, vy) == pytest.approx((0.0, 0.3))


def test_twist_averages_over_its_window_and_unwraps_yaw():
    est = chassis.TwistEstimator(window_s=0.25)
    # Steps of 1 cm every 0.25 s, in the pattern of the solver: move, rest, move, rest.
    xs = [0.0, 0.01, 0.01, 0.02, 0.02, 0.03]
    twists = [est.update(0.125 * k, (x, 0.0, 0.0)) for k, x in enumerate(xs)]
    # Each difference spans the 0.25 s window: always 1 cm per 0.25 s, never 0 or twice it.
    assert [t[0] for t in twists[2:]] == pytest.approx([0.04] * 4)
    est = chassis.TwistEstimator(window_s=0.0)
    est.update(0.0, (0.0, 0.0, math.pi - 0.01))
    assert est.update(0.1, (0.0, 0.0, -math.pi + 0.01))[2] == pytest.approx(0.2)


def test_a_stamp_that_does_not_advance_gives_no_division_by_zero():
    est = chassis.TwistEstimator(window_s=0.0)
    est.update(1.0, (0.0, 0.0, 0.0))
    est.update(2.0, (0.1, 0.0, 0.0))
    assert est.update(2.0, (0.2, 0.0, 0.0)) == pytest.approx((0.2, 0.0, 0.0))
    assert est.update(1.5, (0.2, 0.0, 0.0)) == (0.0, 0.0, 0.0)


RATES = chassis.DriftRates(position_m2_per_m=0.003, yaw_rad2_per_m=4e-4, yaw_rad2_per_rad=0.01,
                           twist_relative_error=0.2)


def test_variance_grows_monotonically_with_distance_and_turn():
    drift = chassis.DriftModel(RATES)
    seq = chassis.chassis_sequence(_gait_poses(cycles=1, step_deg=2.0))
    variances = []
    for pose in seq:
        drift.update(tuple(pose))
        cov = np.reshape(drift.pose_covariance(), (6, 6))
        variances.append((cov[0, 0], cov[1, 1], cov[5, 5]))
    v = np.array(variances)
    assert np.all(np.diff(v, axis=0) >= 0.0)
    assert v[-1, 0] > v[0, 0] and v[-1, 2] > v[0, 2]
    # After travelling d metres, the variance is the rate times d (the path, not the net move).
    path = np.hypot(*np.diff(seq[:, :2], axis=0).T).sum()
    assert drift.distance_m == pytest.approx(path)
    assert v[-1, 0] == pytest.approx(chassis.POSE_FLOOR_VARIANCE + RATES.position_m2_per_m * path)
    drift.reset()
    drift.update((5.0, 5.0, 0.0))
    assert drift.pose_covariance()[0] == pytest.approx(chassis.POSE_FLOOR_VARIANCE)


def test_covariances_are_diagonal_with_the_unobservable_components_large():
    drift = chassis.DriftModel(RATES)
    drift.update((0.0, 0.0, 0.0))
    drift.update((1.0, 0.0, 0.5))
    pose = np.reshape(drift.pose_covariance(), (6, 6))
    twist = np.reshape(drift.twist_covariance((0.1, 0.0, 0.05)), (6, 6))
    for cov in (pose, twist):
        assert np.count_nonzero(cov - np.diag(np.diag(cov))) == 0
        assert np.all(np.diag(cov)[2:5] == chassis.UNOBSERVED_VARIANCE)
        assert np.all(np.diag(cov) > 0.0)
    assert pose[0, 0] == pytest.approx(0.003, rel=1e-5)
    assert pose[5, 5] == pytest.approx(4e-4 + 0.005, rel=1e-5)
    assert twist[0, 0] == pytest.approx((0.2 * 0.1) ** 2 + chassis.TWIST_FLOOR_VARIANCE)
    assert twist[5, 5] == pytest.approx((0.2 * 0.05) ** 2 + chassis.TWIST_FLOOR_VARIANCE)
    with pytest.raises(GeometryError, match='position_m2_per_m'):
        chassis.DriftRates(position_m2_per_m=-1.0, yaw_rad2_per_m=0.0)
