"""Gait files: YAML or CSV tables of joint angles in degrees, validated on load (no rclpy).

YAML::

    name: khan                 # optional, default: the file name without extension
    units: deg                 # optional, only degrees are accepted
    min_move_time_s: 0.0       # optional, every move lasts at least this long (s)
    rows:                      # one list of joint angles per row, θ1..θn
      - [-45, 45, -45, 45]
      - [-3, 19, -30, 38]

CSV: one row per line, θ1..θn in degrees; an optional header line of names, blank lines
and lines starting with '#' are skipped. A last row equal to row 1 closes the cycle (as in
the paper's Table 1); without it the cycle closes back to row 1 anyway.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import yaml

from snake_msgs_py.contract import JOINT_LIMIT_DEG

from snake_gait.errors import GaitTableError
from snake_gait.tables import GaitTable, make_gait

YAML_SUFFIXES = ('.yaml', '.yml')
CSV_SUFFIXES = ('.csv',)
_YAML_KEYS = {'name', 'description', 'units', 'min_move_time_s', 'rows'}


def is_gait_file_name(spec: str) -> bool:
    """True if spec names a gait file by its extension (.yaml, .yml, .csv)."""
    return Path(spec).suffix.lower() in YAML_SUFFIXES + CSV_SUFFIXES


def load_gait_file(path: str | Path, limit_deg: float = JOINT_LIMIT_DEG) -> GaitTable:
    """Read and validate a YAML or CSV gait file (degrees); GaitTableError names file, row, column."""
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as err:
        raise GaitTableError(f'{path}: cannot read the gait file ({err.strerror})') from err
    suffix = path.suffix.lower()
    if suffix in YAML_SUFFIXES:
        return parse_yaml_gait(text, str(path), path.stem, limit_deg)
    if suffix in CSV_SUFFIXES:
        return parse_csv_gait(text, str(path), path.stem, limit_deg)
    raise GaitTableError(
        f'{path}: unknown gait file type {suffix!r}; expected one of'
        f' {list(YAML_SUFFIXES + CSV_SUFFIXES)}')


def parse_yaml_gait(text: str, source: str, default_name: str,
                    limit_deg: float = JOINT_LIMIT_DEG) -> GaitTable:
    """A gait from YAML text (see the module doc); source names it in errors."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise GaitTableError(f'{source}: not valid YAML ({err})') from err
    if isinstance(data, list):
        data = {'rows': data}
    if not isinstance(data, dict):
        raise GaitTableError(
            f'{source}: expected a mapping with a "rows" list, got {type(data).__name__}')
    unknown = sorted(set(map(str, data)) - _YAML_KEYS)
    if unknown:
        raise GaitTableError(
            f'{source}: unknown keys {unknown}; expected some of {sorted(_YAML_KEYS)}')
    units = str(data.get('units', 'deg')).strip().lower()
    if units not in ('deg', 'degree', 'degrees'):
        raise GaitTableError(f'{source}: units {units!r}; expected deg')
    rows = data.get('rows')
    if not isinstance(rows, list):
        raise GaitTableError(f'{source}: "rows" is {rows!r}; expected a list of rows of angles')
    try:
        min_move = float(data.get('min_move_time_s', 0.0))
    except (TypeError, ValueError) as err:
        raise GaitTableError(
            f'{source}: min_move_time_s {data.get("min_move_time_s")!r}; expected seconds') from err
    return make_gait(str(data.get('name', default_name)), rows, source=source,
                     limit_deg=limit_deg, min_move_time_s=min_move)


def parse_csv_gait(text: str, source: str, name: str,
                   limit_deg: float = JOINT_LIMIT_DEG) -> GaitTable:
    """A gait from CSV text (see the module doc); errors give the row and its line number."""
    rows: list[list[str]] = []
    labels: list[str] = []
    for line_no, cells in enumerate(csv.reader(io.StringIO(text)), start=1):
        cells = [c.strip() for c in cells]
        if not any(cells) or cells[0].startswith('#'):
            continue
        if not rows and not labels and not any(_is_number(c) for c in cells):
            continue  # a header line of names
        while cells and cells[-1] == '':
            cells.pop()   # a trailing comma
        rows.append(cells)
        labels.append(f'row {len(rows)} (line {line_no})')
    return make_gait(name, rows, source=source, limit_deg=limit_deg, row_labels=labels)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
