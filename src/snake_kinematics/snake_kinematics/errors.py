"""Exceptions of snake_kinematics: one root, so callers can catch the package's failures."""


class KinematicsError(Exception):
    """Root of every error raised by snake_kinematics."""


class GeometryError(KinematicsError, ValueError):
    """Bad geometry or input shape (non-positive lengths, wrong vector sizes, non-finite values)."""


class OutOfRangeError(KinematicsError, ValueError):
    """An angle outside the valid range of the linkage (acos domain, eq. 12, toggle positions)."""


class ClosureError(KinematicsError):
    """The linkage cannot be closed (no assembly for these grips and this input)."""
