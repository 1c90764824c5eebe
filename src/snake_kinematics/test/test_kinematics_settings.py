"""The node's settings from parameter values: one validation for start and runtime changes."""

import pytest

from snake_kinematics import settings
from snake_kinematics.errors import KinematicsError

GOOD = {'l': 0.05, 'joint_limit_rad': 0.87, 'friction_forward': 0.1, 'friction_backward': 1.0,
        'friction_lateral': 1.0, 'friction_connector': 0.1, 'odom_variance_per_m': 0.003,
        'odom_yaw_variance_per_m': 4e-4, 'odom_yaw_variance_per_rad': 0.01,
        'odom_twist_relative_error': 0.2, 'world_step_rad': 0.035, 'max_steps_per_message': 100,
        'twist_window_s': 0.1, 'max_output_rate_hz': 100.0, 'max_markers_rate_hz': 0.0}


def test_good_values_make_settings_with_periods():
    s = settings.settings(GOOD)
    assert (s.l_m, s.output_period_s, s.markers_period_s) == (0.05, 0.01, 0.0)
    assert s.friction.backward == 1.0 and s.drift.position_m2_per_m == 0.003


@pytest.mark.parametrize('name, value', [('l', 0.0), ('friction_lateral', -1.0),
                                         ('odom_variance_per_m', float('nan'))])
def test_a_bad_value_is_refused_naming_it(name, value):
    with pytest.raises(KinematicsError, match=name.split('_')[-1] if name != 'l' else 'l ='):
        settings.settings({**GOOD, name: value})


@pytest.mark.parametrize('name', ['twist_window_s', 'max_output_rate_hz', 'max_markers_rate_hz'])
def test_a_tiny_rate_or_window_is_refused_and_zero_keeps_its_meaning(name):
    # 1e-300 Hz would stop the output for ever; 1e-300 s is no window at all.
    with pytest.raises(KinematicsError, match=f'{name} = 1e-300: expected 0 .* or at least'):
        settings.settings({**GOOD, name: 1e-300})
    settings.settings({**GOOD, name: 0.0})
