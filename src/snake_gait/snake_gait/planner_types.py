"""The gait planner's vocabulary: stepping modes, phases, events and their transition table,
settings, targets, status snapshots and their health (no rclpy)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import Enum
from typing import Any

from snake_msgs_py.contract import JOINT_LIMIT_DEG, JOINT_SPEED_LIMIT_DEG_S

from snake_gait.errors import PlannerError
from snake_gait.tables import Row

# Longest time (s) a row may be allowed from its publication to its first byte on the servo
# line, and longest wire time of a move's first command (far less than a move).
MAX_TARGET_LATENCY_S = 0.05
MAX_COMMAND_WIRE_S = 0.05


class Stepping(str, Enum):
    """When the planner moves on to the next row."""

    CLOSED_LOOP = 'closed_loop'
    TIMED = 'timed'


def parse_stepping(value: object) -> Stepping:
    """A Stepping from its name; PlannerError naming the value and the choices."""
    if isinstance(value, Stepping):
        return value
    try:
        return Stepping(str(value))
    except ValueError:
        raise PlannerError(f'stepping {value!r}; expected one of'
                           f' {[s.value for s in Stepping]}') from None


class Phase(str, Enum):
    """What the planner is doing."""

    RUNNING = 'running'
    HELD = 'held'
    FAULTED = 'faulted'
    DONE = 'done'


class Event(str, Enum):
    """What changes the phase."""

    START = 'start'                  # gait/start (or cmd_vel resuming)
    STEP = 'step'                    # gait/step: one row, then hold
    STOP = 'stop'                    # gait/stop (or cmd_vel holding)
    STEP_DONE = 'step_done'          # the row of a step has arrived
    TIMEOUT = 'timeout'              # closed loop: a row not reached within its timeout
    FEEDBACK_LOST = 'feedback_lost'  # closed loop: joint_states stopped mid-move
    CYCLES_DONE = 'cycles_done'      # the requested cycles are done


# (phase, event) -> the next phase. A pair not listed is refused or a no-op (the method
# that raises the event says which); RUNNING + START/STEP only occur while a step runs.
TRANSITIONS: dict[tuple[Phase, Event], Phase] = {
    (Phase.RUNNING, Event.START): Phase.RUNNING,
    (Phase.RUNNING, Event.STOP): Phase.HELD,
    (Phase.RUNNING, Event.STEP_DONE): Phase.HELD,
    (Phase.RUNNING, Event.TIMEOUT): Phase.FAULTED,
    (Phase.RUNNING, Event.FEEDBACK_LOST): Phase.HELD,
    (Phase.RUNNING, Event.CYCLES_DONE): Phase.DONE,
    (Phase.HELD, Event.START): Phase.RUNNING,
    (Phase.HELD, Event.STEP): Phase.RUNNING,
    (Phase.FAULTED, Event.START): Phase.RUNNING,
    (Phase.FAULTED, Event.STEP): Phase.RUNNING,
    (Phase.FAULTED, Event.STOP): Phase.HELD,
    (Phase.DONE, Event.START): Phase.RUNNING,
    (Phase.DONE, Event.STEP): Phase.RUNNING,
}


class Level(str, Enum):
    """Health of the planner, mapped to a diagnostic level by the node."""

    OK = 'ok'
    WARN = 'warn'
    ERROR = 'error'


@dataclass(frozen=True)
class Target:
    """One commanded pose: positions (deg) and the speeds (°/s) that make the joints arrive together."""

    seq: int
    gait: str
    cycle: int
    row: int
    positions_deg: Row
    speeds_deg_s: Row
    move_time_s: float | None
    from_measured: bool = False
    hold: bool = False


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of the planner (speeds °/s, angles deg, times s)."""

    max_speed_deg_s: float = JOINT_SPEED_LIMIT_DEG_S
    cycles: int = 0
    stepping: Stepping = Stepping.CLOSED_LOOP
    tolerance_deg: float = 2.0
    timeout_factor: float = 3.0
    min_timeout_s: float = 1.0
    feedback_max_age_s: float = 1.0
    limit_deg: float = JOINT_LIMIT_DEG
    timed_margin_s: float = 0.0
    predict_arrival: bool = True
    # Closed loop with predict_arrival, the next row goes out target_latency_s +
    # command_wire_s before the predicted end: the least time from its publication to its
    # first byte on the servo line, and the line's time until the first servo command has
    # arrived (servo_config's first_command_wire_s; 0 until known), so it lands as the joints
    # arrive (earlier supersedes their last degrees, later costs cycle time).
    target_latency_s: float = 0.0005
    command_wire_s: float = 0.0

    def validated(self) -> 'PlannerConfig':
        """Return self, or raise PlannerError naming the first bad setting."""
        if not (math.isfinite(self.max_speed_deg_s) and 1.0 <= self.max_speed_deg_s
                <= JOINT_SPEED_LIMIT_DEG_S):
            raise PlannerError(f'max_speed_deg_s {self.max_speed_deg_s}; expected'
                               f' 1..{JOINT_SPEED_LIMIT_DEG_S:g} °/s')
        if self.cycles < 0:
            raise PlannerError(f'cycles {self.cycles}; expected ≥ 0 (0 = forever)')
        if not isinstance(self.stepping, Stepping):
            raise PlannerError(
                f'stepping {self.stepping!r}; expected one of {[s.value for s in Stepping]}')
        for name in ('tolerance_deg', 'min_timeout_s', 'feedback_max_age_s', 'limit_deg'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise PlannerError(f'{name} {value}; expected a finite value > 0')
        if not (math.isfinite(self.timed_margin_s) and self.timed_margin_s >= 0.0):
            raise PlannerError(f'timed_margin_s {self.timed_margin_s}; expected ≥ 0 s')
        for name, high in (('target_latency_s', MAX_TARGET_LATENCY_S),
                           ('command_wire_s', MAX_COMMAND_WIRE_S)):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= high):
                raise PlannerError(f'{name} {value}; expected 0..{high:g} s')
        if not (math.isfinite(self.timeout_factor) and self.timeout_factor >= 1.0):
            raise PlannerError(f'timeout_factor {self.timeout_factor}; expected ≥ 1')
        return self

    def changed(self, **changes: Any) -> 'PlannerConfig':
        """A validated copy with ``changes`` (field names) applied; PlannerError if bad."""
        try:
            new = replace(self, **changes)
        except TypeError as err:
            raise PlannerError(f'planner settings {sorted(changes)}: {err}') from err
        if 'stepping' in changes:
            new = replace(new, stepping=parse_stepping(new.stepping))
        return new.validated()


@dataclass(frozen=True)
class PlannerStatus:
    """A snapshot of the planner for /diagnostics."""

    phase: Phase
    level: Level
    message: str
    gait: str
    cycle: int
    row: int
    cycles_done: int
    rows_published: int
    stepping: Stepping
    max_speed_deg_s: float
    last_move_time_s: float | None
    last_spread_ms: float | None
    pending_gait: str | None
    fault: str | None
    hold_reason: str | None = None
    feedback_age_s: float | None = None


def health(phase: Phase, fault: str | None, hold_reason: str | None, closed_loop: bool,
           feedback_age_s: float | None, max_age_s: float) -> tuple[Level, str]:
    """The planner's level and message: a fault, a hold reason, or closed-loop feedback (age s) missing or stale."""
    if phase is Phase.FAULTED:
        return Level.ERROR, f'faulted: {fault}'
    if phase is Phase.HELD and hold_reason is not None:
        return Level.WARN, f'held: {hold_reason}'
    if closed_loop and phase is Phase.RUNNING:
        if feedback_age_s is None:
            return Level.WARN, 'no joint_states yet'
        if feedback_age_s > max_age_s:
            return Level.WARN, 'joint_states stale: waiting for feedback'
    return Level.OK, phase.value
