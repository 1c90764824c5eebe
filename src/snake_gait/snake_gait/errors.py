"""Exceptions of snake_gait: one root, so callers can catch the package's failures."""

from snake_msgs_py.errors import ConfigurationError


class SnakeGaitError(Exception):
    """Root of every error raised by snake_gait."""


class GaitTableError(SnakeGaitError, ValueError):
    """A gait table is malformed or breaks the joint limits (names the source, row and column)."""


class PlannerError(SnakeGaitError, ValueError):
    """A planner setting or request is invalid (names the bad value and what was expected)."""


class DriveError(SnakeGaitError, ValueError):
    """A velocity command or a cmd_vel setting is invalid (names the value and what was expected)."""


class SteeringMapError(SnakeGaitError, ValueError):
    """A steering map file is malformed, or a steering request is outside the map's range."""


class GaitConfigurationError(SnakeGaitError, ConfigurationError):
    """The gait planner's start-up parameters are unusable (names the parameter and value): exit 2."""
