"""The gait planner's parameters as settings: the start-up values, and runtime changes, a
whole batch validated before any of it applies (no rclpy).

``startup`` turns the start-up values into the gait and the planner's settings. The node's
on-set callback calls ``stage`` with a batch (parameter name -> value); a SnakeGaitError
refuses the whole batch with its message as the reason. The post-set callback applies the
returned ``Staged`` change (``apply``), which can no longer fail. Types and ranges come from the
parameter descriptors; what they cannot say (a gait file, the serpenoid's joint limit, the
joint count, a steering map) is checked here, once.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Callable, Mapping

from snake_gait.drive import Drive, check_drive_settings
from snake_gait.errors import GaitConfigurationError, SnakeGaitError
from snake_gait.gaits import load_gait
from snake_gait.planner import GaitPlanner, PlannerConfig, parse_stepping
from snake_gait.serpenoid import SerpenoidParams
from snake_gait.tables import GaitTable

if TYPE_CHECKING:
    from snake_gait.steering import SteeringMap

# Values of the control parameter: the gait table steps by itself, or cmd_vel drives it.
CONTROLS = ('table', 'cmd_vel')
# Parameters that map one-to-one onto PlannerConfig fields.
CONFIG_PARAMS = ('max_speed_deg_s', 'cycles', 'tolerance_deg', 'timeout_factor',
                 'min_timeout_s', 'feedback_max_age_s', 'timed_margin_s', 'predict_arrival',
                 'target_latency_s')
# Parameters of the serpenoid gait: parameter name -> SerpenoidParams field.
SERPENOID_PARAMS = {
    'serpenoid_amplitude_deg': 'amplitude_deg', 'serpenoid_phase_lag_deg': 'phase_lag_deg',
    'serpenoid_frequency_hz': 'frequency_hz', 'serpenoid_offset_deg': 'offset_deg',
    'serpenoid_rows': 'rows_per_cycle', 'serpenoid_joints': 'joints',
}


@dataclass(frozen=True)
class Current:
    """What a batch is validated against: the settings in force."""

    config: PlannerConfig
    joint_count: int
    gait_spec: str
    serpenoid: SerpenoidParams
    limit_deg: float
    # cmd_vel control only: (timeout s, joint speed ceiling °/s) and the steering map lookup.
    drive: tuple[float, float] | None = None
    steering_for: Callable[[GaitTable], 'SteeringMap'] | None = None


@dataclass(frozen=True)
class Staged:
    """A validated batch, ready to apply: None/empty fields are unchanged."""

    config: PlannerConfig | None = None
    drive: dict[str, float] = field(default_factory=dict)
    gait: GaitTable | None = None
    gait_spec: str | None = None
    serpenoid: SerpenoidParams | None = None
    steering: 'SteeringMap | None' = None
    exit_when_done: bool | None = None


def stage(changes: Mapping[str, Any], current: Current) -> Staged:
    """Validate a batch of parameter changes (name -> value); SnakeGaitError names the first bad one."""
    config_changes: dict[str, Any] = {}
    serpenoid_changes: dict[str, Any] = {}
    drive: dict[str, float] = {}
    gait_spec: str | None = None
    exit_when_done: bool | None = None
    for name, value in changes.items():
        if current.drive is not None and name == 'max_speed_deg_s':
            # cmd_vel sets the joint speed; this is its ceiling.
            drive['max_speed_deg_s'] = float(value)
            if current.config.max_speed_deg_s > float(value):
                config_changes[name] = float(value)
        elif name == 'cmd_vel_timeout_s':
            drive['timeout_s'] = float(value)
        elif name in CONFIG_PARAMS:
            config_changes[name] = value
        elif name == 'stepping':
            config_changes['stepping'] = parse_stepping(value)
        elif name == 'gait':
            gait_spec = str(value)
        elif name in SERPENOID_PARAMS:
            serpenoid_changes[SERPENOID_PARAMS[name]] = value
        elif name == 'exit_when_done':
            exit_when_done = bool(value)
    config = current.config.changed(**config_changes) if config_changes else None
    if drive and current.drive is not None:
        timeout_s, max_speed = current.drive
        check_drive_settings(drive.get('timeout_s', timeout_s),
                             drive.get('max_speed_deg_s', max_speed))
    serpenoid = None
    gait = None
    if gait_spec is not None or serpenoid_changes:
        serpenoid = replace(current.serpenoid, **serpenoid_changes).validated(current.limit_deg)
        spec = current.gait_spec if gait_spec is None else gait_spec
        if gait_spec is not None or spec.strip() == 'serpenoid':
            gait = load_gait(spec, current.limit_deg, serpenoid)
    steering = None
    if gait is not None:
        if gait.joint_count != current.joint_count:
            raise SnakeGaitError(
                f'gait {gait.name!r} has {gait.joint_count} joints; the running gait has'
                f' {current.joint_count}')
        if current.steering_for is not None:
            steering = current.steering_for(gait)
    return Staged(config=config, drive=drive if current.drive is not None else {}, gait=gait,
                  gait_spec=gait_spec, serpenoid=serpenoid, steering=steering,
                  exit_when_done=exit_when_done)


def startup(value: Callable[[str], Any], control: str, gait_spec: str,
            limit_deg: float) -> tuple[GaitTable, PlannerConfig, SerpenoidParams]:
    """Gait, planner settings and serpenoid settings from the start-up parameters (``value``:
    parameter name -> value); GaitConfigurationError names the bad one."""
    if control not in CONTROLS:
        raise GaitConfigurationError(f'control {control!r}; expected one of {list(CONTROLS)}')
    values = {field: value(name) for name, field in SERPENOID_PARAMS.items()}
    try:
        serpenoid = SerpenoidParams(**values).validated(limit_deg)
        gait = load_gait(gait_spec, limit_deg, serpenoid)
    except SnakeGaitError as err:
        raise GaitConfigurationError(f'gait {gait_spec!r}: {err}') from err
    try:
        config = PlannerConfig(
            max_speed_deg_s=float(value('max_speed_deg_s')), cycles=int(value('cycles')),
            stepping=parse_stepping(value('stepping')),
            tolerance_deg=float(value('tolerance_deg')),
            timeout_factor=float(value('timeout_factor')),
            min_timeout_s=float(value('min_timeout_s')),
            feedback_max_age_s=float(value('feedback_max_age_s')),
            timed_margin_s=float(value('timed_margin_s')),
            predict_arrival=bool(value('predict_arrival')),
            target_latency_s=float(value('target_latency_s')), limit_deg=limit_deg).validated()
    except SnakeGaitError as err:
        raise GaitConfigurationError(f'planner parameters: {err}') from err
    return gait, config, serpenoid


def apply(staged: Staged, planner: GaitPlanner, drive: Drive | None, now_s: float) -> str:
    """Apply a validated batch to the planner and cmd_vel control (cannot fail); a line to log, or ''."""
    if staged.config is not None:
        planner.set_config(now_s, staged.config)
    if staged.drive and drive is not None:
        drive.configure(**staged.drive)
    gait = staged.gait
    if staged.steering is not None and drive is not None:
        # The next cmd_vel requests the new gait's steered rows.
        drive.set_steering(staged.steering)
        return f'gait {staged.steering.gait_name!r} steers the next cmd_vel'
    if gait is not None:
        applied = planner.request_gait(gait)
        return f'gait {gait.name!r} ' + ('selected' if applied else
                                         'will start at the next cycle boundary')
    return ''
