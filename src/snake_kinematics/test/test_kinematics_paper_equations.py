"""Eqs. 1-12 of Khan et al. as functions of φ, and the numerical inverse θ → φ."""

import math

import numpy as np
import pytest

from snake_kinematics import paper_equations as pe
from snake_kinematics.errors import OutOfRangeError

SQRT2 = math.sqrt(2.0)


@pytest.fixture(params=[(0.05, SQRT2 * 0.05), (1.0, SQRT2)], ids=['l=5cm', 'l=1'])
def geometry(request):
    l, r = request.param
    return l, r, pe.start_ground(l, r)


def test_start_configuration_is_the_toggle_with_theta_quarter_pi(geometry):
    l, r, ground = geometry
    st = pe.solve(-math.pi / 4, l, r, ground)
    assert st.theta == pytest.approx(math.pi / 4, abs=1e-12)
    # Link 3 is parallel to link 1 in the start: its crank points the same way (eq. 11).
    assert st.phi2 == pytest.approx(-math.pi / 4, abs=1e-12)
    assert st.theta_next == pytest.approx(-math.pi / 4, abs=1e-12)
    # The toggle: (a, b), (h, k) and the 2-3 joint in line, so c closes a right angle at γ.
    assert st.gamma == pytest.approx(math.pi / 2, abs=1e-12)


def test_triangle_angles_sum_to_pi_and_close_the_linkage(geometry):
    l, r, ground = geometry
    for phi in np.linspace(-math.pi / 2 + 1e-3, -math.pi / 4, 50):
        st = pe.solve(phi, l, r, ground)
        assert st.rho + st.gamma + st.lam == pytest.approx(math.pi, abs=1e-12)
        # Rebuild the 2-3 joint from (h, k) along link 2 (direction φ + π/4 − θ) and check
        # that it lies on link 3's crank circle: an independent check of eq. 10.
        along = st.phi + math.pi / 4 - st.theta
        jx = st.h + 2 * l * math.cos(along)
        jy = st.k + 2 * l * math.sin(along)
        assert math.hypot(jx - ground.d, jy - ground.e) == pytest.approx(r, rel=1e-12)
        # Eq. 11: link 3's crank is perpendicular to its rocker arm (the symmetric cross).
        rocker = math.atan2(jy - ground.e, jx - ground.d)
        assert math.cos(st.phi2 - rocker) == pytest.approx(0.0, abs=1e-12)


def test_printed_atan_of_eq6_agrees_but_eq7_loses_the_quadrant(geometry):
    l, r, ground = geometry
    for phi in np.linspace(-math.pi / 2 + 1e-3, -math.pi / 4, 20):
        st = pe.solve(phi, l, r, ground)
        assert st.k > ground.e and st.h < ground.d
        assert math.atan((st.h - ground.d) / (st.k - ground.e)) == pytest.approx(st.xi, abs=1e-12)
        printed_psi = math.atan((st.k - ground.e) / (st.h - ground.d))
        assert printed_psi == pytest.approx(st.psi - math.pi, abs=1e-12)


def test_inverse_round_trip_within_1e9_rad_over_the_valid_range(geometry):
    l, r, ground = geometry
    worst = 0.0
    for theta in np.linspace(-math.pi / 4, math.pi / 4, 721):
        phi = pe.phi_of_theta(theta, l, r, ground)
        worst = max(worst, abs(pe.theta_of_phi(phi, l, r, ground) - theta))
        st = pe.solve(phi, l, r, ground)
        assert abs(pe.phi_of_theta(st.theta, l, r, ground) - phi) < 1e-9
    assert worst <= 1e-9


def test_theta_is_monotone_in_phi_and_the_range_ends_are_the_two_limits(geometry):
    l, r, ground = geometry
    rng = pe.valid_range(l, r, ground)
    assert rng.theta_max == pytest.approx(math.pi / 4, abs=1e-9)
    assert rng.theta_min == pytest.approx(-math.pi / 4, abs=1e-9)
    # At θ = −π/4 link 3's r lies along link 2 (eq. 12's toggle): the four-bar locks there.
    assert 'toggle' in rng.min_end
    assert rng.phi_at_min_theta == pytest.approx(-math.pi / 2, abs=1e-9)
    phis = np.linspace(rng.phi_at_min_theta, rng.phi_at_max_theta, 200)
    thetas = [pe.solve(p, l, r, ground).theta for p in phis]
    assert np.all(np.diff(thetas) > 0)


def test_eq12_is_enforced(geometry):
    l, r, ground = geometry
    with pytest.raises(OutOfRangeError, match='eq. 12'):
        pe.phi_of_theta(math.radians(45.5), l, r, ground)
    with pytest.raises(OutOfRangeError, match='eq. 12'):
        pe.phi_of_theta(-math.radians(46), l, r, ground)
    # φ a little past the start turns θ beyond +45°: a valid linkage, but outside eq. 12.
    with pytest.raises(OutOfRangeError, match='eq. 12'):
        pe.theta_of_phi(-math.pi / 4 + 0.05, l, r, ground)
    assert pe.theta_of_phi(-math.pi / 4 + 0.05, l, r, ground, check_limit=False) > math.pi / 4


def test_acos_domain_error_names_the_equation(geometry):
    l, r, ground = geometry
    # Past φ = −π/2 the diagonal c exceeds 2l + r: the four-bar cannot close.
    with pytest.raises(OutOfRangeError, match=r'eq\. 3'):
        pe.solve(-math.pi / 2 - 0.01, l, r, ground)
    with pytest.raises(OutOfRangeError, match='finite'):
        pe.solve(math.nan, l, r, ground)


def test_a_four_bar_that_locks_before_eq12_reports_the_toggle():
    # Grips further apart than in the start: coupler and rocker come in line before θ = −45°.
    l, r = 1.0, SQRT2
    ground = pe.start_ground(l, r)
    tight = pe.Ground(ground.a, ground.b, ground.d + 0.05, ground.e)
    rng = pe.valid_range(l, r, tight)
    assert 'toggle' in rng.min_end and rng.theta_min > -math.pi / 4
    with pytest.raises(OutOfRangeError, match='toggle'):
        pe.phi_of_theta(rng.theta_min - 0.01, l, r, tight)
    mid = 0.5 * (rng.theta_min + rng.theta_max)
    assert pe.theta_of_phi(pe.phi_of_theta(mid, l, r, tight), l, r, tight) == pytest.approx(mid, abs=1e-12)
