"""The kinematics node's runtime settings from its parameter values, validated as one batch (no rclpy)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from snake_kinematics import body, chassis, friction
from snake_kinematics.errors import KinematicsError

# Smallest non-zero output rate (Hz): a lower one stops body_poses, odom or markers for minutes.
MIN_OUTPUT_RATE_HZ = 1.0
# Smallest non-zero twist window (s): a shorter one is the difference to the previous odom
# under another name (0 says so).
MIN_TWIST_WINDOW_S = 0.01


def _zero_or_at_least(name: str, value: float, low: float, zero_means: str) -> float:
    """``value`` if it is 0 or at least ``low``; KinematicsError naming ``name`` otherwise."""
    if value != 0.0 and not value >= low:
        raise KinematicsError(f'{name} = {value:g}: expected 0 ({zero_means}) or at least {low:g}')
    return value


def _period(name: str, rate_hz: float) -> float:
    rate_hz = _zero_or_at_least(name, rate_hz, MIN_OUTPUT_RATE_HZ, 'no limit')
    return 0.0 if rate_hz <= 0.0 else 1.0 / rate_hz


@dataclass(frozen=True)
class Settings:
    """The runtime-changeable parameters, validated as one batch (built by :func:`settings`)."""

    l_m: float
    limit_rad: float
    friction: friction.Friction
    drift: chassis.DriftRates
    world_step_rad: float
    max_steps: int
    twist_window_s: float
    output_period_s: float
    markers_period_s: float


def settings(values: Mapping[str, Any]) -> Settings:
    """Settings from parameter values by name; KinematicsError naming what does not fit.

    The ranges are the descriptors' (checked by rclpy); this builds the objects they feed,
    the one check used at start and for every runtime change.
    """
    return Settings(
        l_m=body.CrossGeometry(float(values['l'])).l,
        limit_rad=float(values['joint_limit_rad']),
        friction=friction.Friction(forward=values['friction_forward'], backward=values['friction_backward'],
                                lateral=values['friction_lateral'], connector=values['friction_connector']),
        drift=chassis.DriftRates(position_m2_per_m=values['odom_variance_per_m'],
                                 yaw_rad2_per_m=values['odom_yaw_variance_per_m'],
                                 yaw_rad2_per_rad=values['odom_yaw_variance_per_rad'],
                                 twist_relative_error=values['odom_twist_relative_error']),
        world_step_rad=float(values['world_step_rad']),
        max_steps=int(values['max_steps_per_message']),
        twist_window_s=_zero_or_at_least('twist_window_s', float(values['twist_window_s']),
                                         MIN_TWIST_WINDOW_S, 'the difference to the previous odom'),
        output_period_s=_period('max_output_rate_hz', float(values['max_output_rate_hz'])),
        markers_period_s=_period('max_markers_rate_hz', float(values['max_markers_rate_hz'])))
