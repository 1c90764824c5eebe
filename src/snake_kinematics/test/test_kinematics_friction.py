"""World motion: the quasi-static directional-friction model."""

import math
from pathlib import Path

import numpy as np
import pytest

from snake_kinematics import body, fourbar, friction, step_solver, world
from snake_kinematics.errors import GeometryError

TABLE1 = np.radians(np.loadtxt(Path(__file__).with_name('table1_deg.csv'), delimiter=','))

L = 0.05
GEOM = body.CrossGeometry(L)
HIGH_GRIP = friction.Friction(forward=0.1, backward=10.0, lateral=10.0, connector=0.1)


@pytest.mark.parametrize('start_row, side, end_deg', [(0, fourbar.RIGHT, 35.0), (3, fourbar.LEFT, -36.0)])
def test_high_grip_moves_like_the_fixed_pivot_four_bar(start_row, side, end_deg):
    chain = fourbar.ChainedFourBar(TABLE1[start_row], side, GEOM)
    # Each update is one step on the closure, so a rigid motion that pins all three grips exists.
    model = world.WorldModel(4, GEOM, HIGH_GRIP, max_step_rad=math.radians(10))
    model.reset(TABLE1[start_row])
    start_deg = math.degrees(TABLE1[start_row, 0])
    worst = 0.0
    for t1 in np.radians(np.linspace(start_deg, end_deg, 41)[1:]):
        expected = chain.solve(t1)
        state = model.update(expected.theta)
        worst = max(worst, float(np.abs(state.poses[:, :2] - expected.poses[:, :2]).max()),
                    float(np.abs(state.poses[:, 2] - expected.poses[:, 2]).max()) * L)
        gripping = state.gripping
        np.testing.assert_array_equal(gripping[:, side], [True, False, True, False, True])
        # Link 1 turns about its grip, so its other tip slides (forwards); links 3 and 5 turn
        # slowly near the rocker's limit, where both of their tips may stand still.
        assert not gripping[0, 1 - side]
    assert worst < 1e-5 * L


def test_the_paper_friction_also_gives_the_fixed_pivot_motion_on_the_closure():
    chain = fourbar.ChainedFourBar(TABLE1[0], fourbar.RIGHT, GEOM)
    model = world.WorldModel(4, GEOM, friction.Friction(), max_step_rad=math.radians(10))
    model.reset(TABLE1[0])
    for t1 in np.radians(np.linspace(-45, -3, 22)[1:]):
        expected = chain.solve(t1)
        state = model.update(expected.theta)
    np.testing.assert_allclose(state.poses[:, :2], expected.poses[:, :2], atol=1e-5 * L)


def test_no_shape_change_no_motion():
    model = world.WorldModel(4, GEOM)
    model.reset(TABLE1[1], pose=(0.1, 0.2, 0.3))
    before = model.state.poses.copy()
    model.update(TABLE1[1])
    np.testing.assert_array_equal(model.state.poses, before)


def test_motion_does_not_depend_on_where_the_body_starts():
    rows = TABLE1[[1, 2, 3]]
    a = world.WorldModel(4, GEOM)
    b = world.WorldModel(4, GEOM)
    a.reset(TABLE1[0])
    pose = (0.4, -0.3, 1.1)
    b.reset(TABLE1[0], pose=pose)
    for row in rows:
        a.update(row)
        b.update(row)
    np.testing.assert_allclose(b.state.poses, body.compose(pose, a.state.poses), atol=1e-7 * L)


def test_isotropic_friction_is_reversible():
    iso = friction.Friction(forward=0.5, backward=0.5, lateral=0.5, connector=0.5)
    model = world.WorldModel(4, GEOM, iso)
    model.reset(TABLE1[0])
    start = model.state.poses.copy()
    for row in (TABLE1[1], TABLE1[2], TABLE1[1], TABLE1[0]):
        model.update(row)
    moved = np.abs(model.state.poses[:, :2] - start[:, :2]).max()
    # Out and back along the same straight joint-space path: back where it started.
    assert moved < 1e-4 * L


def test_the_table1_gait_moves_the_body_towards_the_head():
    model = world.WorldModel(4, GEOM)
    model.reset(TABLE1[0])
    start = model.state.poses.copy()
    for row in TABLE1[1:]:
        model.update(row)
    shift = model.state.poses[:, :2].mean(axis=0) - start[:, :2].mean(axis=0)
    heading = np.array([1.0, 0.0])      # link 1's axis at the start
    assert shift @ heading > 1.0 * L
    # And directional friction matters: isotropic friction moves it far less.
    iso = world.WorldModel(4, GEOM, friction.Friction(1.0, 1.0, 1.0, 1.0))
    iso.reset(TABLE1[0])
    for row in TABLE1[1:]:
        iso.update(row)
    iso_shift = iso.state.poses[:, :2].mean(axis=0) - start[:, :2].mean(axis=0)
    assert abs(iso_shift @ heading) < 0.5 * abs(shift @ heading)


def test_each_step_minimises_the_dissipation():
    rng = np.random.default_rng(7)
    contacts = friction.Contacts(5, friction.Friction())
    for _ in range(20):
        theta0 = rng.uniform(-0.7, 0.7, 4)
        theta1 = theta0 + rng.uniform(-0.02, 0.02, 4)
        old = body.scale_tips(body.link_poses(theta0, L), L).reshape(-1, 2)
        poses1 = body.link_poses(theta1, L)
        new = body.scale_tips(poses1, L).reshape(-1, 2)
        axes = np.repeat(np.stack([np.cos(poses1[:, 2]), np.sin(poses1[:, 2])], -1), 2, axis=0)
        centre = new.mean(axis=0)
        scale = float(np.max(np.linalg.norm(new - old, axis=1)))
        q = step_solver.solve_rigid_motion(new - centre, centre, old, axes, contacts, scale).q
        prob = friction.StepProblem(new - centre, centre, old, axes, contacts)
        best = prob.cost(q)
        trials = q + rng.normal(size=(400, 3)) * np.array([scale, scale, scale / L]) * 0.05
        assert best <= min(prob.cost(t) for t in trials) * (1 + 1e-6)
        # Also better than not moving at all and than the tiny neighbourhood.
        assert best <= prob.cost(np.zeros(3))
        tiny = q + rng.normal(size=(200, 3)) * np.array([scale, scale, scale / L]) * 1e-4
        assert best <= min(prob.cost(t) for t in tiny) * (1 + 1e-6)


def test_big_jumps_are_split_into_small_steps():
    model = world.WorldModel(4, GEOM, max_step_rad=math.radians(1.0))
    model.reset(TABLE1[0])
    model.update(TABLE1[1])
    assert model.state.steps == 42          # θ1 moves 42°
    np.testing.assert_allclose(model.state.theta, TABLE1[1])


def test_first_update_places_the_body_and_bad_vectors_are_rejected():
    model = world.WorldModel(4, GEOM)
    state = model.update(TABLE1[0])
    np.testing.assert_allclose(state.poses[0], [0.0, 0.0, 0.0])
    with pytest.raises(GeometryError):
        model.update([0.0, 0.0, 0.0])
    with pytest.raises(GeometryError):
        model.update([0.0, math.nan, 0.0, 0.0])
    with pytest.raises(GeometryError):
        friction.Friction(forward=-1.0)
    # Every entry point refuses them, and the reason names the size, not the content.
    for call in (model.update, model.track, model.preview, model.pending):
        with pytest.raises(GeometryError, match=r'shape \(1000000,\); expected 4') as err:
            call(np.zeros(10 ** 6))
        assert len(str(err.value)) < 100
        with pytest.raises(GeometryError, match='finite'):
            call([0.0, 0.0, math.inf, 0.0])
    # A refused vector leaves the state as it was.
    assert model.state is state and model.pending(TABLE1[0]) == 0.0


def _gait_at(rate_hz: float, speed_deg_s: float = 95.0) -> np.ndarray:
    """One Table 1 cycle sampled at rate_hz (rad), each row-to-row move a straight line at speed_deg_s."""
    out = []
    for a, b in zip(TABLE1[:-1], TABLE1[1:]):
        n = max(1, round(np.degrees(np.abs(b - a).max()) / speed_deg_s * rate_hz))
        out += [a + (b - a) * k / n for k in range(n)]
    return np.array(out + [TABLE1[-1]])


def test_tracking_only_the_newest_of_each_burst_agrees_with_every_message():
    # The node processes the newest joint_states at 200 Hz while they arrive at 1 kHz.
    samples = _gait_at(1000.0)
    ends = []
    for every in (1, 5):
        model = world.WorldModel(4, GEOM, friction.Friction(), max_step_rad=math.radians(2.0))
        for theta in samples[::every]:
            model.track(theta)
        model.track(samples[-1])
        ends.append((model.state.poses[0].copy(), model.state.steps))
    (per_message, steps_1), (coalesced, steps_5) = ends
    assert steps_1 == steps_5 > 100          # the same whole 2° steps get solved
    moved = np.hypot(*per_message[:2])
    assert moved > 1.5 * GEOM.l              # a cycle moves the body about 2 l
    # Only the corners of the joint path are cut (0.3% of the cycle's travel measured).
    assert np.hypot(*(coalesced[:2] - per_message[:2])) < 0.005 * moved
    assert abs(coalesced[2] - per_message[2]) < math.radians(0.05)
    # ...whereas a coarser world step changes the result by more than that.
    coarse = world.WorldModel(4, GEOM, friction.Friction(), max_step_rad=math.radians(4.0))
    for theta in samples:
        coarse.track(theta)
    coarse.track(samples[-1])
    assert np.hypot(*(coarse.state.poses[0, :2] - per_message[:2])) > 0.005 * moved


def test_the_cost_derivatives_are_those_of_the_cost():
    # Newton and the pinned rotation both rely on evaluate's gradient and Hessian.
    rng = np.random.default_rng(3)
    contacts = friction.Contacts(5, friction.Friction())
    theta0 = rng.uniform(-0.7, 0.7, 4)
    old = body.scale_tips(body.link_poses(theta0, L), L).reshape(-1, 2)
    poses1 = body.link_poses(theta0 + 0.02, L)
    new = body.scale_tips(poses1, L).reshape(-1, 2)
    axes = np.repeat(np.stack([np.cos(poses1[:, 2]), np.sin(poses1[:, 2])], -1), 2, axis=0)
    prob = friction.StepProblem(new - new.mean(axis=0), new.mean(axis=0), old, axes, contacts)
    eps2 = (1e-3 * L) ** 2
    q = np.array([1e-3, -2e-3, 0.01])
    for skip in (-1, 2):
        _, grad, hess = prob.evaluate(*q, eps2, skip=skip, derivatives=True)
        h = np.array([[hess[0], hess[1], hess[2]], [hess[1], hess[3], hess[4]], [hess[2], hess[4], hess[5]]])
        for k in range(3):
            d = np.zeros(3)
            d[k] = 1e-7
            up = prob.evaluate(*(q + d), eps2, skip=skip, derivatives=True)
            down = prob.evaluate(*(q - d), eps2, skip=skip, derivatives=True)
            assert grad[k] == pytest.approx((up[0] - down[0]) / 2e-7, rel=1e-5)
            np.testing.assert_allclose(h[k], (np.array(up[1]) - np.array(down[1])) / 2e-7, rtol=1e-4)
    # Leaving a contact out takes exactly its term away.
    whole = prob.cost(q, eps2)
    assert prob.cost(q, eps2, skip=2) < whole
