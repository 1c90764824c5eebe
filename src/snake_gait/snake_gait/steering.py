"""Steering a gait: the row transform and the measured map from steering parameter to curvature (no rclpy).

A gait is steered by one parameter, ``bias_deg`` (+ turns left, counter-clockwise, REP 103).
How the rows change with it is the map's *family*:

- ``bias_clipped``: every joint of every row gets the joint offset −bias_deg, clipped to
  ±limit. (A negative joint offset bends the chain so that it curves to the left towards
  the head; ψ_{i+1} = ψ_i + θ_i.) For a gait that stays inside the limit with the offset,
  such as the serpenoid with |offset| ≤ limit − amplitude, this is exactly its offset γ =
  −bias_deg.
- ``bias_scaled``: the same offset, the rows scaled about it instead of clipped so that
  they fit: θ' = −b + s·θ, s = min(1, (limit − |b|) / max|θ|).
- ``bias_stroke_rows``: the offset only on the rows listed in the map (for Table 1 the
  four-bar strokes, rows 2, 3, 5, 6), clipped; the other rows are played as they are.

What a bias does to the body is measured in the quasi-static world model of
snake_kinematics (by src/snake_kinematics/scripts/steering_map.py) and shipped as a table,
config/steering_<gait>.yaml; this module only reads it (robot packages do not import each
other). Advances are in metres for the model's link half-length, which the table records.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import yaml

from snake_msgs_py.contract import JOINT_LIMIT_DEG

from snake_gait.errors import GaitTableError, SteeringMapError
from snake_gait.tables import GaitTable, Row, make_gait

FAMILIES = ('bias_clipped', 'bias_scaled', 'bias_stroke_rows')
# Shipped maps, one per built-in gait, in the package's config/ (see gaits.config_dirs).
MAP_FILES = ('steering_khan.yaml', 'steering_serpenoid.yaml')
# A map file is a few kB; anything much larger is not one.
MAX_MAP_FILE_BYTES = 256 * 1024
MAX_POINTS = 1000
# Two gaits whose rows agree to this (deg) are the same gait.
SAME_ROWS_DEG = 1e-6
_KEYS = {'gait', 'family', 'limit_deg', 'link_half_length_m', 'friction', 'rows',
         'stroke_rows', 'generated_by', 'columns', 'points'}


@dataclass(frozen=True)
class SteeringPoint:
    """One point of a steering map: the parameter (deg, + turns left) and what one cycle does."""

    bias_deg: float            # the family's steering parameter (deg); + turns left
    curvature_per_m: float     # turn / advance per cycle (1/m), + = left (CCW)
    turn_per_cycle_rad: float
    advance_per_cycle_m: float

    @property
    def turning_radius_m(self) -> float:
        """Radius (m) of the turn; inf when straight."""
        return math.inf if self.curvature_per_m == 0.0 else 1.0 / abs(self.curvature_per_m)


def steer_rows(rows_deg: Sequence[Sequence[float]], family: str, bias_deg: float,
               limit_deg: float = JOINT_LIMIT_DEG,
               stroke_rows: Sequence[int] = ()) -> list[Row]:
    """The rows (deg) of a gait steered by bias_deg (+ = left) in one family; always within ±limit_deg.

    ``stroke_rows`` (1-based row numbers) are the rows the ``bias_stroke_rows`` family biases.
    """
    if not math.isfinite(bias_deg):
        raise SteeringMapError(f'steering bias {bias_deg!r}°; expected a finite angle in degrees')
    if family not in FAMILIES:
        raise SteeringMapError(f'steering family {family!r}; expected one of {list(FAMILIES)}')
    offset = -float(bias_deg)
    rows = [tuple(float(v) for v in row) for row in rows_deg]

    def clip(value: float) -> float:
        return min(limit_deg, max(-limit_deg, value))

    if family == 'bias_clipped':
        return [tuple(clip(v + offset) for v in row) for row in rows]
    if family == 'bias_stroke_rows':
        chosen = set(stroke_rows)
        return [tuple(clip(v + offset) for v in row) if r in chosen else row
                for r, row in enumerate(rows, start=1)]
    if abs(offset) >= limit_deg:
        raise SteeringMapError(
            f'steering bias {bias_deg:g}° leaves no room to scale the rows; expected |bias| <'
            f' {limit_deg:g}°')
    largest = max((abs(v) for row in rows for v in row), default=0.0)
    scale = 1.0 if largest == 0.0 else min(1.0, (limit_deg - abs(offset)) / largest)
    return [tuple(clip(offset + scale * v) for v in row) for row in rows]


@dataclass(frozen=True)
class SteeringMap:
    """The measured map of a gait: bias (deg) → curvature, turn and advance per cycle, sorted by bias.

    Curvature is strictly increasing in bias (checked on load), so the map inverts. Between
    the measured points curvature and advance are interpolated linearly in bias and the turn
    is their product, so curvature = turn / advance holds everywhere; at a measured bias the
    measured point itself is returned.
    """

    gait_name: str
    points: tuple[SteeringPoint, ...]
    family: str
    base: GaitTable
    limit_deg: float = JOINT_LIMIT_DEG
    link_half_length_m: float = 0.0
    stroke_rows: tuple[int, ...] = ()
    source: str = ''

    def __post_init__(self) -> None:
        validate_points(self.points, self.source or self.gait_name)
        if self.family not in FAMILIES:
            raise SteeringMapError(
                f'{self.source}: steering family {self.family!r}; expected one of {list(FAMILIES)}')

    def bias_range_deg(self) -> tuple[float, float]:
        """Smallest and largest steering parameter (deg) the map covers."""
        return self.points[0].bias_deg, self.points[-1].bias_deg

    def curvature_range_per_m(self) -> tuple[float, float]:
        """Smallest (rightmost) and largest (leftmost) curvature (1/m) the gait can do."""
        return self.points[0].curvature_per_m, self.points[-1].curvature_per_m

    def at_bias(self, bias_deg: float) -> SteeringPoint:
        """What bias_deg (deg) does, interpolated between the measured points; SteeringMapError outside the range."""
        lo, hi = self.bias_range_deg()
        if not (math.isfinite(bias_deg) and lo <= bias_deg <= hi):
            raise SteeringMapError(
                f'{self.gait_name}: steering bias {bias_deg!r}°; expected {lo:g}..{hi:g}°')
        biases = [p.bias_deg for p in self.points]
        i = min(max(bisect.bisect_right(biases, bias_deg) - 1, 0), len(biases) - 2)
        a, b = self.points[i], self.points[i + 1]
        if bias_deg in (a.bias_deg, b.bias_deg):
            return a if bias_deg == a.bias_deg else b
        t = (bias_deg - a.bias_deg) / (b.bias_deg - a.bias_deg)
        curvature = a.curvature_per_m + t * (b.curvature_per_m - a.curvature_per_m)
        advance = a.advance_per_cycle_m + t * (b.advance_per_cycle_m - a.advance_per_cycle_m)
        return SteeringPoint(bias_deg=float(bias_deg), curvature_per_m=curvature,
                             turn_per_cycle_rad=curvature * advance, advance_per_cycle_m=advance)

    def for_curvature(self, curvature_per_m: float) -> tuple[SteeringPoint, bool]:
        """The point giving curvature_per_m (1/m, + = left), and whether it had to be clamped to the range."""
        if not math.isfinite(curvature_per_m):
            raise SteeringMapError(
                f'{self.gait_name}: curvature {curvature_per_m!r} 1/m; expected a finite value')
        lo, hi = self.curvature_range_per_m()
        if curvature_per_m <= lo:
            return self.at_bias(self.points[0].bias_deg), curvature_per_m < lo
        if curvature_per_m >= hi:
            return self.at_bias(self.points[-1].bias_deg), curvature_per_m > hi
        curvatures = [p.curvature_per_m for p in self.points]
        i = min(max(bisect.bisect_right(curvatures, curvature_per_m) - 1, 0), len(curvatures) - 2)
        a, b = self.points[i], self.points[i + 1]
        t = (curvature_per_m - a.curvature_per_m) / (b.curvature_per_m - a.curvature_per_m)
        point = self.at_bias(a.bias_deg + t * (b.bias_deg - a.bias_deg))
        return point, False

    def steered_rows(self, bias_deg: float) -> list[Row]:
        """The base gait's rows (deg) steered by bias_deg; SteeringMapError outside the map's range."""
        self.at_bias(bias_deg)  # range check
        return steer_rows(self.base.poses_deg, self.family, bias_deg, self.limit_deg,
                          self.stroke_rows)

    def steered_gait(self, bias_deg: float) -> GaitTable:
        """The rows to play for bias_deg (deg, + = left), every angle within ±limit_deg."""
        rows = self.steered_rows(bias_deg)
        try:
            return make_gait(self.base.name, rows, limit_deg=self.limit_deg,
                             min_move_time_s=self.base.min_move_time_s,
                             source=f'{self.base.source or self.base.name}, steered {bias_deg:+.3f}°'
                                    f' ({self.family})')
        except GaitTableError as err:
            raise SteeringMapError(
                f'{self.gait_name}: steering bias {bias_deg:g}° gives no valid gait ({err})') from err


def validate_points(points: Sequence[SteeringPoint], source: str) -> None:
    """Check a map's points: 2..MAX_POINTS, finite, bias and curvature strictly increasing, advance > 0."""
    if not 2 <= len(points) <= MAX_POINTS:
        raise SteeringMapError(f'{source}: {len(points)} steering points; expected 2..{MAX_POINTS}')
    for k, p in enumerate(points):
        values = (p.bias_deg, p.curvature_per_m, p.turn_per_cycle_rad, p.advance_per_cycle_m)
        if not all(isinstance(v, float) and math.isfinite(v) for v in values):
            raise SteeringMapError(f'{source}: steering point {k + 1} {values!r}; expected finite numbers')
        if p.advance_per_cycle_m <= 0.0:
            raise SteeringMapError(
                f'{source}: steering point {k + 1} advances {p.advance_per_cycle_m:g} m per cycle;'
                ' expected > 0')
        if k and not (p.bias_deg > points[k - 1].bias_deg
                      and p.curvature_per_m > points[k - 1].curvature_per_m):
            raise SteeringMapError(
                f'{source}: steering point {k + 1} (bias {p.bias_deg:g}°, curvature'
                f' {p.curvature_per_m:g} 1/m) does not follow point {k}; expected bias and curvature'
                ' strictly increasing')


def _load_yaml(text: str, source: str) -> dict[str, Any]:
    """The mapping of a map file's text, size checked first."""
    if len(text) > MAX_MAP_FILE_BYTES:
        raise SteeringMapError(
            f'{source}: {len(text)} characters; expected a steering map under {MAX_MAP_FILE_BYTES}')
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise SteeringMapError(f'{source}: not valid YAML ({err})') from err
    if not isinstance(data, dict):
        raise SteeringMapError(f'{source}: expected a mapping, got {type(data).__name__}')
    return data


def parse_map(text: str, source: str, base: GaitTable) -> SteeringMap:
    """A SteeringMap from a map file's YAML text, for the gait ``base``; SteeringMapError names what is wrong."""
    return _map_from_data(_load_yaml(text, source), source, base)


def _map_from_data(data: dict[str, Any], source: str, base: GaitTable) -> SteeringMap:
    unknown = sorted(set(map(str, data)) - _KEYS)
    if unknown:
        raise SteeringMapError(f'{source}: unknown keys {unknown[:8]}; expected some of {sorted(_KEYS)}')
    raw = data.get('points')
    if not isinstance(raw, list) or len(raw) > MAX_POINTS:
        raise SteeringMapError(f'{source}: "points" must be a list of at most {MAX_POINTS} rows')
    points = []
    for k, row in enumerate(raw, start=1):
        if not (isinstance(row, list) and len(row) == 4):
            raise SteeringMapError(
                f'{source}: point {k} is {str(row)[:80]!r}; expected [bias_deg, curvature_per_m,'
                ' turn_per_cycle_rad, advance_per_cycle_m]')
        try:
            values = [float(v) for v in row]
        except (TypeError, ValueError) as err:
            raise SteeringMapError(f'{source}: point {k} {str(row)[:80]!r}; expected numbers') from err
        points.append(SteeringPoint(*values))
    try:
        limit = float(data.get('limit_deg', JOINT_LIMIT_DEG))
        link = float(data.get('link_half_length_m', 0.0))
        strokes = tuple(int(r) for r in data.get('stroke_rows', ()) or ())
    except (TypeError, ValueError) as err:
        raise SteeringMapError(f'{source}: limit_deg, link_half_length_m or stroke_rows not numbers') from err
    if not (math.isfinite(limit) and 0.0 < limit <= JOINT_LIMIT_DEG):
        raise SteeringMapError(f'{source}: limit_deg {limit!r}; expected 0..{JOINT_LIMIT_DEG:g}°')
    if not (math.isfinite(link) and link > 0.0):
        raise SteeringMapError(f'{source}: link_half_length_m {link!r}; expected a length > 0 m')
    return SteeringMap(gait_name=str(data.get('gait', base.name)), points=tuple(points),
                       family=str(data.get('family')), base=base, limit_deg=limit,
                       link_half_length_m=link, stroke_rows=strokes, source=source)


def _same_rows(a: Sequence[Sequence[float]], b: Sequence[Sequence[float]]) -> bool:
    if len(a) != len(b):
        return False
    for ra, rb in zip(a, b):
        if not isinstance(rb, (list, tuple)) or len(ra) != len(rb):
            return False
        try:
            if any(abs(float(x) - float(y)) > SAME_ROWS_DEG for x, y in zip(ra, rb)):
                return False
        except (TypeError, ValueError):
            return False
    return True


def load_map_file(path: str | Path, base: GaitTable) -> SteeringMap:
    """Read a steering map file for the gait ``base``; SteeringMapError names the file and the fault."""
    return parse_map(_read(Path(path)), str(path), base)


def steering_map_for(gait: GaitTable) -> SteeringMap | None:
    """The shipped map of a built-in gait (Table 1, the default serpenoid), else None.

    A map belongs to a gait when the rows it was measured for equal the gait's rows (the
    model is rate-independent, so how the moves are timed does not matter); any other gait
    has no measured map.
    """
    from snake_gait.gaits import config_dirs  # gaits imports the gait modules; keep this one light
    for name in MAP_FILES:
        for base in config_dirs():
            path = base / name
            if not path.is_file():
                continue
            data = _load_yaml(_read(path), str(path))
            rows = data.get('rows')
            if isinstance(rows, list) and _same_rows(gait.poses_deg, rows):
                return _map_from_data(data, str(path), gait)
            break  # the first directory holding this file is the one that counts
    return None


def _read(path: Path) -> str:
    """A map file's text, its size checked before it is read."""
    try:
        if path.stat().st_size > MAX_MAP_FILE_BYTES:
            raise SteeringMapError(
                f'{path}: {path.stat().st_size} bytes; expected a steering map under'
                f' {MAX_MAP_FILE_BYTES}')
        return path.read_text(encoding='utf-8')
    except OSError as err:
        raise SteeringMapError(f'{path}: cannot read the steering map ({err.strerror})') from err
