"""Servo calibration (paper Tables 2 and 3): angle <-> position value, speed <-> speed value.

Every conversion goes through ``interpolate`` (piecewise linear, paper: "all the middle
values are determined through linear interpolation"). Tables are per joint, loaded from
YAML or built from the paper's defaults. No rclpy.
"""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import yaml

from snake_msgs_py import contract

from snake_servo_driver.errors import CalibrationError
from snake_servo_driver.sc16a import protocol

# Paper Table 2: angle (deg) -> controller position value.
PAPER_POSITION_TABLE: tuple[tuple[float, float], ...] = ((-45.0, 420.0), (0.0, 811.0), (45.0, 1202.0))
# Paper Table 3: speed (deg/s) -> controller speed value. Its top speed (value 63) is the
# servos' top speed, contract.JOINT_SPEED_LIMIT_DEG_S, which the planner takes as its default.
PAPER_SPEED_TABLE: tuple[tuple[float, float], ...] = (
    (2.0, 1.0), (13.0, 10.0), (26.0, 20.0), (43.0, 30.0),
    (50.0, 40.0), (64.0, 50.0), (82.0, 60.0), (contract.JOINT_SPEED_LIMIT_DEG_S, 63.0))


def interpolate(x: float, xs: Sequence[float], ys: Sequence[float], *, extrapolate: bool) -> float:
    """Piecewise-linear y(x) through (xs, ys), xs strictly increasing; beyond the ends either
    the end segment is extended (extrapolate) or y is clamped to the end value."""
    n = len(xs)
    if x <= xs[0] or x >= xs[-1]:
        if not extrapolate:
            return float(ys[0] if x <= xs[0] else ys[-1])
        i = 0 if x <= xs[0] else n - 2
    else:
        i = bisect.bisect_right(xs, x) - 1
    x0, x1, y0, y1 = xs[i], xs[i + 1], ys[i], ys[i + 1]
    return float(y0 + (y1 - y0) * (x - x0) / (x1 - x0))


@dataclass(frozen=True)
class CalibrationTable:
    """A validated monotonic table: physical inputs (deg or deg/s) -> controller values."""

    name: str
    inputs: tuple[float, ...]
    values: tuple[float, ...]
    value_min: int
    value_max: int

    @classmethod
    def from_pairs(cls, name: str, pairs: object, value_min: int, value_max: int) -> 'CalibrationTable':
        """Build from [[input, value], ...]; CalibrationError naming the entry if invalid."""
        if not isinstance(pairs, (list, tuple)) or len(pairs) < 2:
            raise CalibrationError(f'{name}: expected a list of at least 2 [input, value] pairs, got {pairs!r}')
        inputs: list[float] = []
        values: list[float] = []
        for i, pair in enumerate(pairs):
            where = f'{name}[{i}]'
            if not isinstance(pair, (list, tuple)) or len(pair) != 2:
                raise CalibrationError(f'{where}: expected an [input, value] pair, got {pair!r}')
            try:
                x, v = float(pair[0]), float(pair[1])
            except (TypeError, ValueError) as err:
                raise CalibrationError(f'{where}: {pair!r} is not a pair of numbers') from err
            if not (math.isfinite(x) and math.isfinite(v)):
                raise CalibrationError(f'{where}: {pair!r} is not finite')
            if not value_min <= v <= value_max:
                raise CalibrationError(f'{where}: value {v:g} is outside {value_min}–{value_max}')
            if inputs and x <= inputs[-1]:
                raise CalibrationError(
                    f'{where}: input {x:g} is not greater than the previous {inputs[-1]:g};'
                    ' the table must be strictly increasing in its input')
            inputs.append(x)
            values.append(v)
        steps = [b - a for a, b in zip(values, values[1:])]
        if not (all(s > 0 for s in steps) or all(s < 0 for s in steps)):
            bad = next(i for i, s in enumerate(steps, 1) if s == 0 or (s > 0) != (steps[0] > 0))
            raise CalibrationError(
                f'{name}[{bad}]: value {values[bad]:g} breaks strict monotonicity'
                f' (previous {values[bad - 1]:g})')
        return cls(name, tuple(inputs), tuple(values), value_min, value_max)

    def to_value(self, x: float, *, extrapolate: bool = True) -> float:
        """Controller value (unrounded) for physical input ``x``."""
        return interpolate(x, self.inputs, self.values, extrapolate=extrapolate)

    def to_input(self, value: float, *, extrapolate: bool = True) -> float:
        """Physical input (deg or deg/s) for controller value ``value``."""
        if self.values[0] < self.values[-1]:
            return interpolate(value, self.values, self.inputs, extrapolate=extrapolate)
        return interpolate(value, self.values[::-1], self.inputs[::-1], extrapolate=extrapolate)

    def as_pairs(self) -> list[list[float]]:
        """The table as [[input, value], ...] (YAML form)."""
        return [[x, v] for x, v in zip(self.inputs, self.values)]


@dataclass(frozen=True)
class JointCalibration:
    """Calibration of one servo: position table (deg -> 0–1463) and speed table (deg/s -> 1–63)."""

    position: CalibrationTable
    speed: CalibrationTable

    def position_value(self, angle_deg: float) -> int:
        """Position value for ``angle_deg`` (rounded); CalibrationError if outside 0–1463."""
        value = round(self.position.to_value(angle_deg))
        if not protocol.POSITION_MIN <= value <= protocol.POSITION_MAX:
            raise CalibrationError(
                f'{self.position.name}: angle {angle_deg:.3f}° maps to {value},'
                f' outside {protocol.POSITION_MIN}–{protocol.POSITION_MAX}')
        return value

    def angle_deg(self, position_value: float) -> float:
        """Angle in degrees of a position value (the end segments extended beyond the table)."""
        return self.position.to_input(position_value)

    def speed_value_exact(self, speed_deg_s: float) -> float:
        """Unrounded speed value for ``speed_deg_s``, clamped to the table's range."""
        return self.speed.to_value(speed_deg_s, extrapolate=False)

    def speed_value(self, speed_deg_s: float) -> int:
        """Nearest speed value for ``speed_deg_s``, within 1–63 (never 0)."""
        value = round(self.speed_value_exact(speed_deg_s))
        return min(max(value, protocol.SPEED_MIN), protocol.SPEED_MAX)

    def speed_deg_s(self, speed_value: float) -> float:
        """Servo speed in deg/s commanded by ``speed_value`` (Table 3 read backwards, clamped)."""
        return self.speed.to_input(speed_value, extrapolate=False)

    @functools.cached_property
    def speeds_deg_s(self) -> tuple[float, ...]:
        """speed_deg_s(v) for every speed value v = 0..63, computed once (the planner's hot path)."""
        return tuple(self.speed_deg_s(v) for v in range(protocol.SPEED_MAX + 1))

    @property
    def max_speed_deg_s(self) -> float:
        """Fastest calibrated speed in deg/s."""
        return max(self.speed.inputs)

    @property
    def min_speed_deg_s(self) -> float:
        """Slowest calibrated speed in deg/s."""
        return min(self.speed.inputs)

    @property
    def angle_range_deg(self) -> tuple[float, float]:
        """Angles covered by the position table (deg)."""
        return self.position.inputs[0], self.position.inputs[-1]


def joint_calibration(name: str, position_pairs: object = PAPER_POSITION_TABLE,
                      speed_pairs: object = PAPER_SPEED_TABLE) -> JointCalibration:
    """A validated JointCalibration for joint ``name`` from [[input, value], ...] pairs."""
    return JointCalibration(
        CalibrationTable.from_pairs(f'{name}.position', position_pairs,
                                    protocol.POSITION_MIN, protocol.POSITION_MAX),
        CalibrationTable.from_pairs(f'{name}.speed', speed_pairs,
                                    protocol.SPEED_MIN, protocol.SPEED_MAX))


@dataclass(frozen=True)
class Calibration:
    """Per-joint calibrations keyed by joint name, in contract order."""

    joints: Mapping[str, JointCalibration] = field(default_factory=dict)

    def __getitem__(self, joint: str) -> JointCalibration:
        return self.joints[joint]

    @property
    def names(self) -> tuple[str, ...]:
        """Joint names in order."""
        return tuple(self.joints)


def default_calibration(joint_names: Sequence[str]) -> Calibration:
    """The paper's Tables 2 and 3 for every joint."""
    return Calibration({n: joint_calibration(n) for n in joint_names})


def calibration_from_dict(data: object, joint_names: Sequence[str], source: str = 'calibration') -> Calibration:
    """Build from the YAML structure {default: {position, speed}, joints: {name: {...}}}."""
    if not isinstance(data, dict):
        raise CalibrationError(f'{source}: expected a mapping at the top level, got {type(data).__name__}')
    unknown_top = sorted(set(data) - {'default', 'joints'})
    if unknown_top:
        raise CalibrationError(f'{source}: unknown top-level keys {unknown_top}; expected default, joints')
    default = data.get('default') or {}
    joints = data.get('joints') or {}
    if not isinstance(default, dict) or not isinstance(joints, dict):
        raise CalibrationError(f'{source}: default and joints must be mappings')
    extra = sorted(set(joints) - set(joint_names))
    if extra:
        raise CalibrationError(f'{source}: joints {extra} are not driven; expected a subset of {list(joint_names)}')
    out = {}
    for name in joint_names:
        entry = {**default, **(joints.get(name) or {})}
        bad_keys = sorted(set(entry) - {'position', 'speed'})
        if bad_keys:
            raise CalibrationError(f'{source}: {name}: unknown keys {bad_keys}; expected position, speed')
        out[name] = joint_calibration(f'{source}: {name}',
                                      entry.get('position', PAPER_POSITION_TABLE),
                                      entry.get('speed', PAPER_SPEED_TABLE))
    return Calibration(out)


def load_calibration(path: str | Path, joint_names: Sequence[str]) -> Calibration:
    """Load a calibration YAML file; CalibrationError naming the file and entry if invalid."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as err:
        raise CalibrationError(f'cannot read calibration file {path}: {err}') from err
    except yaml.YAMLError as err:
        raise CalibrationError(f'calibration file {path} is not valid YAML: {err}') from err
    return calibration_from_dict(data, joint_names, source=str(path))
