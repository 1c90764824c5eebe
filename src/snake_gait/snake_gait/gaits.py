"""Where gaits come from: built-in names and gait files (no rclpy).

``gait`` may be a built-in name (``khan``: the paper's Table 1; ``serpenoid``: lateral
undulation from SerpenoidParams) or a YAML/CSV file. A relative file name is looked up as
given, then in share/snake_gait/config (an installed workspace), then in the package's
source config/ (editable installs, where share/ is not populated).
"""

from __future__ import annotations

from pathlib import Path

from snake_msgs_py.contract import JOINT_LIMIT_DEG

from snake_gait.errors import GaitTableError
from snake_gait.files import is_gait_file_name, load_gait_file
from snake_gait.serpenoid import SerpenoidParams, serpenoid_gait
from snake_gait.tables import GaitTable, khan_gait

PACKAGE = 'snake_gait'
# The paper's gait as it ships in config/ (the same rows as the built-in 'khan').
KHAN_FILE = 'khan_table1.yaml'
DEFAULT_GAIT = KHAN_FILE


def builtin_names() -> tuple[str, ...]:
    """Names accepted by load_gait without a file."""
    return ('khan', 'serpenoid')


def config_dirs() -> list[Path]:
    """Directories searched for a relative gait file name, in order."""
    dirs = []
    try:
        from ament_index_python.packages import (
            PackageNotFoundError, get_package_share_directory)
        try:
            dirs.append(Path(get_package_share_directory(PACKAGE)) / 'config')
        except (PackageNotFoundError, ValueError, LookupError, OSError):  # OSError: AMENT_PREFIX_PATH unset
            pass
    except ImportError:
        pass
    dirs.append(Path(__file__).resolve().parents[1] / 'config')
    return dirs


def find_gait_file(spec: str) -> Path:
    """The path of a gait file named by spec; GaitTableError listing where it was looked for."""
    path = Path(spec).expanduser()
    if path.is_file() or path.is_absolute():
        return path
    tried = [path]
    for base in config_dirs():
        candidate = base / spec
        if candidate.is_file():
            return candidate
        tried.append(candidate)
    raise GaitTableError(
        f'gait file {spec!r} not found; looked at {[str(t) for t in tried]}')


def load_gait(spec: str, limit_deg: float = JOINT_LIMIT_DEG,
              serpenoid: SerpenoidParams | None = None) -> GaitTable:
    """A gait by built-in name or file; GaitTableError names what is wrong and what was expected."""
    name = spec.strip()
    if name == 'khan':
        gait = khan_gait()
        for r, pose in enumerate(gait.poses_deg, start=1):
            for c, angle in enumerate(pose, start=1):
                if abs(angle) > limit_deg + 1e-9:
                    raise GaitTableError(
                        f'{gait.source}: row {r}, column {c}: {angle:g}° is outside the joint'
                        f' limit ±{limit_deg:g}°')
        return gait
    if name == 'serpenoid':
        return serpenoid_gait(serpenoid or SerpenoidParams(), limit_deg)
    if is_gait_file_name(name):
        try:
            path = find_gait_file(name)
        except GaitTableError:
            if name != KHAN_FILE:
                raise
            # The shipped default file is missing (e.g. a plain wheel install): same rows built in.
            return load_gait('khan', limit_deg)
        return load_gait_file(path, limit_deg)
    raise GaitTableError(
        f'unknown gait {spec!r}; expected one of {list(builtin_names())} or a .yaml/.yml/.csv file')
