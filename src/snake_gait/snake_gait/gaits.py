"""Where gaits come from: built-in names and gait files (no rclpy)."""

from __future__ import annotations

from snake_gait.errors import GaitTableError
from snake_gait.tables import JOINT_LIMIT_DEG, GaitTable, khan_gait

DEFAULT_GAIT = 'khan'


def builtin_names() -> tuple[str, ...]:
    """Names accepted by load_gait without a file."""
    return ('khan',)


def load_gait(spec: str, limit_deg: float = JOINT_LIMIT_DEG) -> GaitTable:
    """A gait by built-in name; GaitTableError names what was expected."""
    name = spec.strip()
    if name == 'khan':
        gait = khan_gait()
        _check_limit(gait, limit_deg)
        return gait
    raise GaitTableError(f'unknown gait {spec!r}; expected one of {list(builtin_names())}')


def _check_limit(gait: GaitTable, limit_deg: float) -> None:
    for r, pose in enumerate(gait.poses_deg, start=1):
        for c, angle in enumerate(pose, start=1):
            if abs(angle) > limit_deg + 1e-9:
                raise GaitTableError(
                    f'{gait.source or gait.name}: row {r}, column {c}: {angle:g}° is outside'
                    f' the joint limit ±{limit_deg:g}°')
