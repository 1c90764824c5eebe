"""The kinematics node's runtime settings from its parameter values, validated as one batch (no rclpy)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from snake_kinematics import body, chassis, friction


def _period(rate_hz: float) -> float:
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
        twist_window_s=float(values['twist_window_s']),
        output_period_s=_period(float(values['max_output_rate_hz'])),
        markers_period_s=_period(float(values['max_markers_rate_hz'])))
