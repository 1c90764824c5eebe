"""Body shape: the chain of crosses for given joint angles."""

import math

import numpy as np
import pytest

from snake_kinematics import body
from snake_kinematics.errors import GeometryError

L = 0.05


def test_straight_chain_lies_on_the_negative_x_axis_two_l_apart():
    poses = body.link_poses([0.0] * 4, L)
    assert poses.shape == (5, 3)
    np.testing.assert_allclose(poses[:, 0], [0.0, -2 * L, -4 * L, -6 * L, -8 * L], atol=1e-15)
    np.testing.assert_allclose(poses[:, 1:], 0.0, atol=1e-15)


def test_straight_chain_joints_and_tips():
    shape = body.body_shape([0.0] * 4, body.CrossGeometry(L))
    np.testing.assert_allclose(shape.joints, [[-(2 * i + 1) * L, 0.0] for i in range(4)], atol=1e-15)
    np.testing.assert_allclose(shape.tips[2, body.LEFT], [-4 * L, L], atol=1e-15)
    np.testing.assert_allclose(shape.tips[2, body.RIGHT], [-4 * L, -L], atol=1e-15)


def test_single_right_angle_folds_the_tail_up():
    # θ1 = +90°: link 2 points along +y (counter-clockwise), so it hangs below joint 1.
    poses = body.link_poses([math.pi / 2], L)
    np.testing.assert_allclose(poses[1], [-L, -L, math.pi / 2], atol=1e-15)


def test_table1_row1_is_a_staircase_of_45_degree_links():
    theta = np.radians([-45, 45, -45, 45])
    poses = body.link_poses(theta, L)
    np.testing.assert_allclose(np.degrees(poses[:, 2]), [0, -45, 0, -45, 0], atol=1e-12)
    s = math.sqrt(0.5)
    np.testing.assert_allclose(poses[1, :2], [-L - s * L, s * L], atol=1e-15)
    np.testing.assert_allclose(poses[2, :2], [-2 * L - 2 * s * L, 2 * s * L], atol=1e-15)
    # The right tip of link 1, joint 1 and joint 2 are collinear: eq. 12's toggle (r ∥ 2l).
    shape = body.body_shape(theta, body.CrossGeometry(L))
    a = shape.tips[0, body.RIGHT]
    v1, v2 = shape.joints[0] - a, shape.joints[1] - a
    assert abs(v1[0] * v2[1] - v1[1] * v2[0]) < 1e-15
    assert np.linalg.norm(v1) == pytest.approx(math.sqrt(2) * L)


def test_neighbouring_links_share_their_joint_for_any_angles():
    rng = np.random.default_rng(1)
    theta = rng.uniform(-1.0, 1.0, size=(7, 11))
    poses = body.link_poses(theta, L, origin=(0.3, -0.2, 0.7))
    assert poses.shape == (7, 12, 3)
    ends = body.member_ends(poses, L)
    np.testing.assert_allclose(ends[:, :-1, 1], ends[:, 1:, 0], atol=1e-14)
    np.testing.assert_allclose(np.diff(poses[..., 2], axis=-1), theta, atol=1e-14)
    np.testing.assert_allclose(poses[:, 0], np.tile([0.3, -0.2, 0.7], (7, 1)))


def test_batched_equals_one_at_a_time():
    rng = np.random.default_rng(2)
    theta = rng.uniform(-0.8, 0.8, size=(5, 4))
    batched = body.link_poses(theta, L)
    for row, expected in zip(theta, batched):
        np.testing.assert_allclose(body.link_poses(row, L), expected, atol=1e-15)


def test_compose_moves_a_shape_rigidly():
    theta = np.radians([10, -20, 30, -40])
    local = body.link_poses(theta, L)
    moved = body.compose((1.0, 2.0, 0.5), local)
    np.testing.assert_allclose(moved, body.link_poses(theta, L, origin=(1.0, 2.0, 0.5)), atol=1e-14)


def test_one_link_and_many_links():
    assert body.link_poses([], L).shape == (1, 3)
    assert body.link_poses(np.zeros(49), L).shape == (50, 3)


@pytest.mark.parametrize('bad', [[0.0, math.nan], [math.inf], 3.0])
def test_bad_theta_is_rejected(bad):
    with pytest.raises(GeometryError):
        body.link_poses(bad, L)


def test_bad_geometry_is_rejected():
    with pytest.raises(GeometryError, match='l = -1'):
        body.CrossGeometry(-1.0)
    with pytest.raises(GeometryError):
        body.link_poses([0.0], 0.0)
    assert body.CrossGeometry(0.05).r == pytest.approx(math.sqrt(2) * 0.05)
