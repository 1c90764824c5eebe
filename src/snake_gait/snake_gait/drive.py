"""Driving the gait from velocity commands (cmd_vel): twist -> steered gait and joint speed (no rclpy).

A twist's linear.x (m/s, forward) and angular.z (rad/s, + = left, REP 103) become a point of
the gait's steering map (curvature angular.z / linear.x, clamped to the map's range) and a
joint speed: the body advances ``advance_per_cycle_m`` per cycle, so a body speed needs a
cycle time, hence a speed of the joint with the largest move, never above the planner's
limit. ``Drive`` keeps the state around it: holding on a zero twist, on silence for
``timeout_s`` and on a command the gait cannot do (backwards, turning on the spot), and
resuming through the planner's own start(), which resends the interrupted row from the
measured pose. Changes reach the planner at a row boundary (GaitPlanner.request_gait).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Sequence

from snake_msgs_py.contract import JOINT_SPEED_LIMIT_DEG_S, cap_reason

from snake_gait.errors import DriveError
from snake_gait.planner import GaitPlanner, Level, Phase, Target
from snake_gait.tables import GaitTable

if TYPE_CHECKING:
    from snake_gait.steering import SteeringMap, SteeringPoint

# The teleop convention (teleop_twist_keyboard/joy, nav2's velocity smoother): a base stops
# when no command came for half a second.
DEFAULT_TIMEOUT_S = 0.5
# Magnitudes beyond these are no velocity command but a corrupt or hostile message:
# rejected, not clamped (the body's top speed is a few cm/s).
MAX_ABS_LINEAR_M_S = 100.0
MAX_ABS_ANGULAR_RAD_S = 100.0
# A TwistStamped's frame_id is not used; anything longer than this is refused unread.
MAX_FRAME_ID_CHARS = 256
# The slowest joint speed the planner takes (PlannerConfig.validated).
MIN_SPEED_DEG_S = 1.0
# |linear.x| (m/s) and |angular.z| (rad/s) below these are zero: a denormal 5e-324 m/s is
# no command to crawl, and 0.1 mm/s is far below the slowest the gait goes (about 0.4 mm/s
# with the joints at MIN_SPEED_DEG_S).
MIN_LINEAR_M_S = 1e-4
MIN_ANGULAR_RAD_S = 1e-4
# Commands that flip back to the value before the last one, within FLIP_WINDOW_S, after
# which cmd_vel is reported as alternating (two publishers, or a controller oscillating far
# faster than a person or a controller would steer): WARN.
MAX_FLIPS = 4
FLIP_WINDOW_S = 1.0


class DriveState(str, Enum):
    """What cmd_vel control is doing."""

    WAITING = 'waiting'                # no command yet
    DRIVING = 'driving'
    HELD_ZERO = 'held_zero'            # a zero twist
    HELD_TIMEOUT = 'held_timeout'      # silence for timeout_s
    REFUSED_REVERSE = 'refused_reverse'
    REFUSED_SPIN = 'refused_spin'      # angular.z without linear.x: no turn on the spot
    STOPPED = 'stopped'                # gait/stop, gait/step, a fault or done: needs gait/start


@dataclass(frozen=True)
class DrivePlan:
    """What one twist becomes: the gait to play and the joint speed (°/s) to play it at."""

    point: 'SteeringPoint'
    gait: GaitTable
    speed_deg_s: float
    speed_m_s: float              # body speed this gives (m/s)
    top_speed_m_s: float          # body speed at the joint speed limit (m/s)
    curvature_per_m: float        # applied (1/m), + = left
    requested_speed_m_s: float
    requested_curvature_per_m: float
    speed_clamped: bool
    curvature_clamped: bool

    @property
    def angular_rad_s(self) -> float:
        """Turn rate (rad/s) of the body at the applied speed and curvature."""
        return self.curvature_per_m * self.speed_m_s


@dataclass(frozen=True)
class DriveStatus:
    """A snapshot of cmd_vel control for /diagnostics."""

    state: DriveState
    level: Level
    message: str
    commands: int
    rejected: int
    last_reject: str
    plan: DrivePlan | None
    command_age_s: float | None


def check_twist(linear_xyz: Sequence[float], angular_xyz: Sequence[float]) -> tuple[float, float]:
    """(linear.x m/s, angular.z rad/s) of a twist; DriveError if any component is non-finite or absurd."""
    for label, values, limit, unit in (('linear', linear_xyz, MAX_ABS_LINEAR_M_S, 'm/s'),
                                       ('angular', angular_xyz, MAX_ABS_ANGULAR_RAD_S, 'rad/s')):
        for axis, value in zip('xyz', values):
            v = float(value)
            if not math.isfinite(v):
                raise DriveError(f'cmd_vel {label}.{axis} is {v}; expected a finite value')
            if abs(v) > limit:
                raise DriveError(
                    f'cmd_vel {label}.{axis} is {v:.6g} {unit}; expected |value| ≤ {limit:g}')
    return float(linear_xyz[0]), float(angular_xyz[2])


def check_drive_settings(timeout_s: float, max_speed_deg_s: float) -> None:
    """DriveError unless the cmd_vel timeout (s) and joint speed ceiling (°/s) are usable."""
    if not (math.isfinite(timeout_s) and timeout_s > 0.0):
        raise DriveError(f'cmd_vel timeout {timeout_s} s; expected a finite time > 0')
    if not (math.isfinite(max_speed_deg_s)
            and MIN_SPEED_DEG_S <= max_speed_deg_s <= JOINT_SPEED_LIMIT_DEG_S):
        raise DriveError(f'max speed {max_speed_deg_s} °/s; expected'
                         f' {MIN_SPEED_DEG_S:g}..{JOINT_SPEED_LIMIT_DEG_S:g}')


def joint_speed_for_cycle_deg_s(gait: GaitTable, cycle_time_s: float,
                                max_speed_deg_s: float) -> float:
    """The joint speed (°/s, within MIN_SPEED_DEG_S..max) whose cycle is closest to cycle_time_s (s)."""
    low, high = MIN_SPEED_DEG_S, max_speed_deg_s
    if gait.cycle_time_s(high) >= cycle_time_s:
        return high
    if gait.cycle_time_s(low) <= cycle_time_s:
        return low
    if gait.min_move_time_s == 0.0:
        # Every move time is max|Δθ| / speed: the cycle time is inversely proportional.
        return min(max(gait.cycle_time_s(1.0) / cycle_time_s, low), high)
    for _ in range(60):  # cycle_time_s(v) is non-increasing in v: bisection
        mid = 0.5 * (low + high)
        if gait.cycle_time_s(mid) > cycle_time_s:
            low = mid
        else:
            high = mid
    return high


def plan_twist(steering: 'SteeringMap', linear_x_m_s: float, angular_z_rad_s: float,
               max_speed_deg_s: float = JOINT_SPEED_LIMIT_DEG_S) -> DrivePlan:
    """The steered gait and joint speed (°/s) for a forward twist (linear.x > 0 m/s, angular.z rad/s)."""
    if not linear_x_m_s > 0.0:
        raise DriveError(f'linear.x {linear_x_m_s} m/s; a plan needs a forward speed > 0')
    wanted = angular_z_rad_s / linear_x_m_s
    point, curvature_clamped = steering.for_curvature(wanted)
    gait = steering.steered_gait(point.bias_deg)
    advance = point.advance_per_cycle_m
    if not (math.isfinite(advance) and advance > 0.0):
        raise DriveError(
            f'steering map {steering.gait_name!r} at bias {point.bias_deg:g}°: advance'
            f' {advance} m per cycle; expected > 0 to drive forward')
    top = advance / gait.cycle_time_s(max_speed_deg_s)
    slowest = advance / gait.cycle_time_s(MIN_SPEED_DEG_S)
    speed_deg_s = joint_speed_for_cycle_deg_s(gait, advance / linear_x_m_s, max_speed_deg_s)
    speed_m_s = advance / gait.cycle_time_s(speed_deg_s)
    return DrivePlan(
        point=point, gait=gait, speed_deg_s=speed_deg_s, speed_m_s=speed_m_s,
        top_speed_m_s=top, curvature_per_m=point.curvature_per_m,
        requested_speed_m_s=linear_x_m_s, requested_curvature_per_m=wanted,
        speed_clamped=linear_x_m_s > top * (1.0 + 1e-9) or linear_x_m_s < slowest * (1.0 - 1e-9),
        curvature_clamped=curvature_clamped)


class Drive:
    """cmd_vel control of a GaitPlanner: feed it twists and time (s); publish the targets it returns.

    The planner starts held. A forward twist starts (or resumes) it with the steered gait at
    the matching joint speed; a zero twist, silence for timeout_s, a backward twist or a turn
    on the spot hold it (a hold target at the measured pose, as gait/stop). gait/stop and
    gait/step (``service_stop``) hand control to the services, and so does anything else that
    stops the planner (a fault, feedback lost, the cycles done): cmd_vel then only resumes after
    gait/start (``service_start``).
    """

    def __init__(self, planner: GaitPlanner, steering: 'SteeringMap',
                 timeout_s: float = DEFAULT_TIMEOUT_S,
                 max_speed_deg_s: float | None = None) -> None:
        self._planner = planner
        self._steering = steering
        self.timeout_s = timeout_s
        self.max_speed_deg_s = (planner.config.max_speed_deg_s if max_speed_deg_s is None
                                else max_speed_deg_s)
        self._check_settings()
        self._state = DriveState.WAITING
        self._latched = False            # services have control until gait/start
        self._last_cmd_s: float | None = None
        self._plan: DrivePlan | None = None
        self._applied: tuple[float, float] | None = None   # (bias, speed) sent to the planner
        self._commands = 0
        self._rejected = 0
        self._last_reject = ''
        self._refusal = ''
        self._events: list[tuple[Level, str]] = []
        self._clamp_logged = False
        self._stop_cause = ''            # what stopped the planner by itself (a fault, lost feedback)
        self._recent: list[tuple[float, float]] = []   # the last two distinct commands (linear.x, angular.z)
        self._flips: list[float] = []    # times (s) of commands back to the one before the last
        self._flip_logged = False
        self._topic_warning = ''         # the cmd_vel topic's publishers, when suspicious

    # -- settings ---------------------------------------------------------------------

    def _check_settings(self) -> None:
        check_drive_settings(self.timeout_s, self.max_speed_deg_s)

    def configure(self, timeout_s: float | None = None,
                  max_speed_deg_s: float | None = None) -> None:
        """Change the timeout (s) or the joint speed ceiling (°/s); applies from the next command."""
        old = (self.timeout_s, self.max_speed_deg_s)
        if timeout_s is not None:
            self.timeout_s = float(timeout_s)
        if max_speed_deg_s is not None:
            self.max_speed_deg_s = float(max_speed_deg_s)
        try:
            self._check_settings()
        except DriveError:
            self.timeout_s, self.max_speed_deg_s = old
            raise

    def set_steering(self, steering: 'SteeringMap') -> None:
        """Use another gait's steering map from the next command on."""
        self._steering = steering
        self._applied = None

    @property
    def steering(self) -> 'SteeringMap':
        """The steering map in use."""
        return self._steering

    @property
    def state(self) -> DriveState:
        """What cmd_vel control is doing."""
        return self._state

    def take_events(self) -> list[tuple[Level, str]]:
        """Log lines due (once per episode: a refusal, a clamp, a hand-over); clears them."""
        events, self._events = self._events, []
        return events

    # -- input ------------------------------------------------------------------------

    def reject(self, reason: str) -> None:
        """Count a message that was refused before it became a twist (too big, malformed)."""
        self._rejected += 1
        self._last_reject = cap_reason(reason)

    def command(self, now_s: float, linear_xyz: Sequence[float],
                angular_xyz: Sequence[float]) -> list[Target]:
        """Take one twist (m/s, rad/s) received at now_s; the targets to publish now (a hold)."""
        try:
            linear_x, angular_z = check_twist(linear_xyz, angular_xyz)
        except DriveError as err:
            self.reject(str(err))
            raise
        linear_x = 0.0 if abs(linear_x) < MIN_LINEAR_M_S else linear_x
        angular_z = 0.0 if abs(angular_z) < MIN_ANGULAR_RAD_S else angular_z
        self._commands += 1
        self._last_cmd_s = now_s
        self._note_flip(now_s, (linear_x, angular_z))
        if self._blocked(now_s):
            return []
        if linear_x < 0.0:
            return self._refuse(now_s, DriveState.REFUSED_REVERSE, (
                f'cmd_vel linear.x {linear_x:.3g} m/s refused: the gait cannot crawl backwards;'
                ' holding'))
        if linear_x == 0.0:
            if angular_z == 0.0:
                return self._hold(now_s, DriveState.HELD_ZERO)
            return self._refuse(now_s, DriveState.REFUSED_SPIN, (
                f'cmd_vel angular.z {angular_z:.3g} rad/s with linear.x 0 refused: the gait cannot'
                ' turn on the spot (send linear.x > 0 to turn on a curve); holding'))
        return self._drive(now_s, linear_x, angular_z)

    def _note_flip(self, now_s: float, cmd: tuple[float, float]) -> None:
        """Count a command that goes back to the value before the current one (A, B, A)."""
        recent = self._recent   # [the value before the current one, the current one], distinct
        if recent and cmd != recent[-1]:
            if len(recent) == 2 and cmd == recent[0]:
                self._flips.append(now_s)
            recent.append(cmd)
            del recent[:-2]
        elif not recent:
            recent.append(cmd)
        self._flips = [t for t in self._flips if now_s - t <= FLIP_WINDOW_S][-MAX_FLIPS - 1:]
        text = self.alternating(now_s)
        if text and not self._flip_logged:
            self._events.append((Level.WARN, text))   # once per episode
        self._flip_logged = bool(text)

    def alternating(self, now_s: float) -> str:
        """Why cmd_vel looks alternating now ('' if it does not)."""
        flips = [t for t in self._flips if now_s - t <= FLIP_WINDOW_S]
        if len(flips) <= MAX_FLIPS:
            return ''
        a, b = self._recent[0], self._recent[-1]
        return (f'cmd_vel alternates: more than {MAX_FLIPS} commands back to the one before within'
                f' {FLIP_WINDOW_S:g} s, between linear.x {a[0]:.4g} and {b[0]:.4g} m/s (angular.z'
                f' {a[1]:.4g} and {b[1]:.4g} rad/s); two publishers, or a controller oscillating?')

    def set_topic_warning(self, text: str) -> None:
        """What is wrong with the cmd_vel topic's publishers ('' if nothing); logged once per episode."""
        if text and text != self._topic_warning:
            self._events.append((Level.WARN, text))
        self._topic_warning = text

    def tick(self, now_s: float) -> list[Target]:
        """Advance the timeout to now_s; the targets to publish now (a hold)."""
        self._blocked(now_s)
        if (self._state in (DriveState.DRIVING, DriveState.REFUSED_REVERSE,
                            DriveState.REFUSED_SPIN)
                and self._last_cmd_s is not None and now_s - self._last_cmd_s > self.timeout_s):
            return self._hold(now_s, DriveState.HELD_TIMEOUT)
        return []

    def next_wakeup_s(self) -> float | None:
        """When (s) tick must run to notice a cmd_vel timeout; None while none can occur."""
        if (self._state in (DriveState.DRIVING, DriveState.REFUSED_REVERSE,
                            DriveState.REFUSED_SPIN) and self._last_cmd_s is not None):
            return self._last_cmd_s + self.timeout_s + 1e-6
        return None

    # -- services ---------------------------------------------------------------------

    def service_stop(self) -> None:
        """gait/stop or gait/step was called: cmd_vel is ignored until gait/start."""
        if not self._latched:
            self._events.append((Level.OK, 'cmd_vel ignored until gait/start (a service holds'
                                           ' the gait)'))
        self._stop_cause = ''
        self._latched = True
        self._state = DriveState.STOPPED

    def service_start(self) -> tuple[bool, str]:
        """gait/start: cmd_vel has control again; the next forward command resumes the gait."""
        was = self._latched
        self._latched = False
        self._stop_cause = ''
        if self._state is DriveState.STOPPED:
            self._state = DriveState.WAITING
        if was:
            self._events.append((Level.OK, 'cmd_vel has control again'))
        return True, 'cmd_vel control: the next cmd_vel with linear.x > 0 drives'

    # -- internals --------------------------------------------------------------------

    def _blocked(self, now_s: float) -> bool:
        """True while services have control; notices the planner stopping by itself."""
        if self._latched:
            return True
        if self._state is DriveState.DRIVING and self._planner.phase is not Phase.RUNNING:
            # A fault, lost feedback or the last cycle: not ours to undo.
            status = self._planner.status(now_s)
            self._latched = True
            self._state = DriveState.STOPPED
            self._stop_cause = status.message
            self._events.append((Level.WARN, f'cmd_vel ignored until gait/start: planner'
                                             f' {status.message}'))
            return True
        return False

    def _hold(self, now_s: float, state: DriveState) -> list[Target]:
        self._state = state
        self._refusal = ''
        if self._planner.phase is not Phase.RUNNING:
            return []
        _ok, _message, hold = self._planner.stop(now_s)
        return [hold] if hold is not None else []

    def _refuse(self, now_s: float, state: DriveState, reason: str) -> list[Target]:
        if self._state is not state:
            self._events.append((Level.WARN, reason))   # once per episode
        targets = self._hold(now_s, state)
        self._refusal = reason
        return targets

    def _drive(self, now_s: float, linear_x: float, angular_z: float) -> list[Target]:
        plan = plan_twist(self._steering, linear_x, angular_z, self.max_speed_deg_s)
        clamped = plan.speed_clamped or plan.curvature_clamped
        if clamped and not self._clamp_logged:
            self._events.append((Level.WARN, _clamp_text(plan)))
        self._clamp_logged = clamped
        self._plan = plan
        self._refusal = ''
        key = (plan.point.bias_deg, plan.speed_deg_s)
        if key != self._applied:
            if self._applied is None or plan.point.bias_deg != self._applied[0]:
                self._planner.request_gait(plan.gait, at_row_boundary=True)
            self._planner.configure(now_s, max_speed_deg_s=plan.speed_deg_s)
            self._applied = key
        if self._planner.phase is not Phase.RUNNING:
            ok, message = self._planner.start(now_s)
            if not ok:
                # Feedback stale: stay held and try again with the next command.
                self._state = DriveState.HELD_ZERO
                self._refusal = f'cmd_vel cannot resume: {message}'
                return []
        self._state = DriveState.DRIVING
        return []

    # -- status -----------------------------------------------------------------------

    def _stopped_text(self, now_s: float) -> str:
        """The hold reason after the planner stopped by itself, and what resumes the gait."""
        planner = self._planner.status(now_s)
        age = planner.feedback_age_s
        back = (age is not None and age <= self._planner.config.feedback_max_age_s
                and planner.phase is Phase.HELD)
        now = 'joint_states are back; ' if back else ''
        return cap_reason(f'held after {self._stop_cause}: {now}cmd_vel is ignored until gait/start,'
                          ' which resumes from the measured pose (cmd_vel alone never restarts'
                          ' a gait the planner stopped)')

    def status(self, now_s: float) -> DriveStatus:
        """Snapshot for /diagnostics: state, health, the plan in force and its clamps."""
        plan = self._plan
        state = self._state
        level, message = Level.OK, _STATE_TEXT[state].format(timeout=self.timeout_s)
        if self._refusal:
            level, message = Level.WARN, self._refusal
        elif state is DriveState.STOPPED and self._stop_cause:
            level, message = Level.WARN, self._stopped_text(now_s)
        elif state is DriveState.DRIVING and plan is not None:
            message = (f'driving {plan.speed_m_s:.4f} m/s, curvature'
                       f' {plan.curvature_per_m:+.3f} 1/m (bias {plan.point.bias_deg:+.2f}°,'
                       f' joints at {plan.speed_deg_s:.1f} °/s)')
            if plan.speed_clamped or plan.curvature_clamped:
                level, message = Level.WARN, _clamp_text(plan)
        for warning in (self.alternating(now_s), self._topic_warning):
            if warning and level is Level.OK:
                level, message = Level.WARN, warning
        age = None if self._last_cmd_s is None else now_s - self._last_cmd_s
        return DriveStatus(state=state, level=level, message=message, commands=self._commands,
                           rejected=self._rejected, last_reject=self._last_reject, plan=plan,
                           command_age_s=age)


_STATE_TEXT = {
    DriveState.WAITING: 'waiting for cmd_vel',
    DriveState.DRIVING: 'driving',
    DriveState.HELD_ZERO: 'held: zero cmd_vel',
    DriveState.HELD_TIMEOUT: 'held: no cmd_vel for {timeout:g} s',
    DriveState.REFUSED_REVERSE: 'held: backward cmd_vel refused',
    DriveState.REFUSED_SPIN: 'held: turn on the spot refused',
    DriveState.STOPPED: 'held by a service: cmd_vel resumes after gait/start',
}


def _clamp_text(plan: DrivePlan) -> str:
    parts = []
    if plan.speed_clamped:
        parts.append(f'linear.x {plan.requested_speed_m_s:.4g} m/s clamped to'
                     f' {plan.speed_m_s:.4g} m/s (top speed {plan.top_speed_m_s:.4g} m/s,'
                     f' joints at {plan.speed_deg_s:.3g} °/s)')
    if plan.curvature_clamped:
        parts.append(f'curvature {plan.requested_curvature_per_m:+.4g} 1/m clamped to'
                     f' {plan.curvature_per_m:+.4g} 1/m (the steering map\'s range)')
    return 'cmd_vel clamped: ' + '; '.join(parts)
