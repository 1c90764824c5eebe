"""The gait planner as a pure state machine: which row to command next, and when (no rclpy).

Time is passed in (seconds, any monotonic clock). The planner walks a GaitTable row by row:
first the start pose (row 1), then each cycle's rows 2..n+1 (row n+1 is row 1 again). Each
target carries the synchronised speeds of its move (Table 5 rule). It moves on either when
the move's time has passed (timed, open loop) or when every measured joint is within a
tolerance of its target (closed loop); a closed-loop move that overruns its timeout faults
and holds instead of running on blind. In closed loop, feedback that stops mid-gait (a
driver that died) holds the gait too; it resumes only on start(), from the pose then measured.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Sequence

from snake_msgs_py.contract import JOINT_LIMIT_DEG, JOINT_SPEED_LIMIT_DEG_S, arrival_spread_s

from snake_gait.errors import PlannerError
from snake_gait.tables import (
    GaitTable, Row, displacement_deg, move_time_s, synchronised_speeds_deg_s)

# A timed move re-anchors its schedule to "now" when a tick is later than this (s), so a
# stalled process does not fire a burst of rows to catch up.
MAX_SCHEDULE_LAG_S = 0.1


class Stepping(str, Enum):
    """When the planner moves on to the next row."""

    CLOSED_LOOP = 'closed_loop'
    TIMED = 'timed'


class Phase(str, Enum):
    """What the planner is doing."""

    RUNNING = 'running'
    HELD = 'held'
    FAULTED = 'faulted'
    DONE = 'done'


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

    def validated(self) -> 'PlannerConfig':
        """Return self, or raise PlannerError naming the first bad setting."""
        if not (math.isfinite(self.max_speed_deg_s) and 1.0 <= self.max_speed_deg_s
                <= JOINT_SPEED_LIMIT_DEG_S):
            raise PlannerError(
                f'max_speed_deg_s {self.max_speed_deg_s}; expected 1..{JOINT_SPEED_LIMIT_DEG_S:g} °/s')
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
        if not (math.isfinite(self.timeout_factor) and self.timeout_factor >= 1.0):
            raise PlannerError(f'timeout_factor {self.timeout_factor}; expected ≥ 1')
        return self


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


@dataclass
class _Move:
    """Book-keeping of the move in progress."""

    target: Target
    published_s: float
    start_deg: Row | None
    deadline_s: float | None = None       # timed stepping
    timeout_from_s: float | None = None   # closed loop: feedback exists since
    arrived: bool = False
    arrival_estimates_s: dict[int, float] = field(default_factory=dict)
    joints_tracked: tuple[int, ...] = ()
    spread_ms: float | None = None


class GaitPlanner:
    """Steps a GaitTable row by row; feed it time (s) and measured poses (deg), publish what tick returns."""

    def __init__(self, gait: GaitTable, config: PlannerConfig | None = None,
                 autostart: bool = True) -> None:
        self._config = (config or PlannerConfig()).validated()
        self._check_gait(gait)
        self._gait = gait
        self._pending_gait: GaitTable | None = None
        self._pending_at_row = False
        self._phase = Phase.RUNNING if autostart else Phase.HELD
        self._hold_after_seq: int | None = None
        self._move: _Move | None = None
        self._seq = 0
        self._rows_published = 0
        self._cycles_done = 0
        self._measured: Row | None = None
        self._measured_s: float | None = None
        self._fault: str | None = None
        self._last_spread_ms: float | None = None
        self._last_move_time_s: float | None = None
        self._republish = False
        self._hold_reason: str | None = None
        self._stale_seen_s: float | None = None

    # -- settings ---------------------------------------------------------------------

    @property
    def config(self) -> PlannerConfig:
        """The current settings."""
        return self._config

    @property
    def gait(self) -> GaitTable:
        """The gait being stepped."""
        return self._gait

    @property
    def phase(self) -> Phase:
        """running, held, faulted or done."""
        return self._phase

    @property
    def cycles_done(self) -> int:
        """Completed cycles (arrivals at the closing row)."""
        return self._cycles_done

    @property
    def rows_published(self) -> int:
        """Gait rows published so far (resent and hold targets not counted)."""
        return self._rows_published

    def configure(self, now_s: float, **changes: object) -> None:
        """Change settings (PlannerConfig field names); they apply from the next move."""
        new = replace(self._config, **changes).validated()
        switched_to_closed = (new.stepping is Stepping.CLOSED_LOOP
                              and self._config.stepping is not Stepping.CLOSED_LOOP)
        self._config = new
        if switched_to_closed and self._move is not None:
            self._move.timeout_from_s = now_s if self._measured is not None else None
        if (new.cycles and self._cycles_done >= new.cycles and self._at_cycle_boundary()
                and self._phase is Phase.RUNNING):
            self._phase = Phase.DONE

    def request_gait(self, gait: GaitTable, at_row_boundary: bool = False) -> bool:
        """Switch gait at the next cycle boundary (now if none has begun); True if applied now.

        With ``at_row_boundary`` a gait with as many rows per cycle takes over at the next
        row boundary instead: its next row follows the row now under way (a steered variant
        of the same gait keeps the row sequence, hence the grip pattern).
        """
        self._check_gait(gait, same_joints_as=self._gait)
        if self._move is None:
            self._gait = gait
            self._pending_gait = None
            return True
        self._pending_gait = gait
        self._pending_at_row = at_row_boundary and gait.rows_per_cycle == self._gait.rows_per_cycle
        return False

    def _check_gait(self, gait: GaitTable, same_joints_as: GaitTable | None = None) -> None:
        for r, pose in enumerate(gait.poses_deg, start=1):
            for c, angle in enumerate(pose, start=1):
                if abs(angle) > self._config.limit_deg + 1e-9:
                    raise PlannerError(
                        f'gait {gait.name!r} row {r}, column {c}: {angle:g}° is outside the'
                        f' planner limit ±{self._config.limit_deg:g}°')
        if same_joints_as is not None and gait.joint_count != same_joints_as.joint_count:
            raise PlannerError(
                f'gait {gait.name!r} has {gait.joint_count} joints; the running gait'
                f' {same_joints_as.name!r} has {same_joints_as.joint_count}; expected the same')

    # -- feedback ---------------------------------------------------------------------

    def measure(self, now_s: float, positions_deg: Sequence[float]) -> None:
        """Record a measured pose (deg) received at now_s."""
        if len(positions_deg) != self._gait.joint_count:
            raise PlannerError(
                f'{len(positions_deg)} measured joints; the gait {self._gait.name!r} has'
                f' {self._gait.joint_count}')
        values = tuple(float(p) for p in positions_deg)
        if not all(math.isfinite(v) for v in values):
            raise PlannerError(f'measured pose {values} has a non-finite angle')
        resumed = (self._measured_s is None
                   or now_s - self._measured_s > self._config.feedback_max_age_s)
        self._measured = values
        self._measured_s = now_s
        self._stale_seen_s = None
        move = self._move
        if move is None:
            return
        if move.timeout_from_s is None or resumed:
            move.timeout_from_s = now_s
        if (resumed and self._config.stepping is Stepping.CLOSED_LOOP and not move.arrived
                and move.start_deg is None and self._phase is Phase.RUNNING):
            # A move sent blind (timed stepping, then switched to closed loop) goes out
            # again synchronised from the first pose measured. A gap in feedback while
            # running holds the gait instead (tick), so it does not resume by itself.
            self._republish = True
        self._track_arrival(move, now_s, values)

    def measured_pose(self, now_s: float) -> Row | None:
        """The last measured pose (deg) if it is fresh, else None."""
        if self._measured is None or self._measured_s is None:
            return None
        if now_s - self._measured_s > self._config.feedback_max_age_s:
            return None
        return self._measured

    def _track_arrival(self, move: _Move, now_s: float, pose: Row) -> None:
        """Closed loop: predict each joint's arrival (t + |err|/speed at its first sample within tolerance)."""
        if (now_s < move.published_s or move.spread_ms is not None
                or self._config.stepping is not Stepping.CLOSED_LOOP):
            # Timed stepping moves on whether or not the joints arrived: no arrival to time.
            return
        target = move.target
        for j in move.joints_tracked:
            if j in move.arrival_estimates_s:
                continue
            err = abs(pose[j] - target.positions_deg[j])
            if err <= self._config.tolerance_deg:
                move.arrival_estimates_s[j] = now_s + err / target.speeds_deg_s[j]
        if move.joints_tracked and len(move.arrival_estimates_s) == len(move.joints_tracked):
            spread_s = arrival_spread_s(move.arrival_estimates_s.values())
            if spread_s is not None:
                move.spread_ms = spread_s * 1000.0
                self._last_spread_ms = move.spread_ms

    # -- control ----------------------------------------------------------------------

    def start(self, now_s: float) -> tuple[bool, str]:
        """Run (resume a held or faulted gait, or run again after done)."""
        if self._phase is Phase.RUNNING and self._hold_after_seq is None:
            return False, 'already running'
        refused = self._feedback_refusal(now_s)
        if refused:
            return False, refused
        if self._phase is Phase.DONE:
            self._cycles_done = 0
        resend = self._move is not None and not self._move.arrived
        self._resume()
        if resend:
            return True, (f'running {self._gait.name}: row {self._move.target.row} again'
                          ' from the measured pose')
        return True, f'running {self._gait.name}'

    def _feedback_refusal(self, now_s: float) -> str:
        """Closed loop: why the gait cannot resume now (feedback had come, then stopped), or ''."""
        if (self._config.stepping is Stepping.CLOSED_LOOP and self._measured_s is not None
                and self.measured_pose(now_s) is None):
            return (f'joint_states stale (last {now_s - self._measured_s:.1f} s ago, limit'
                    f' {self._config.feedback_max_age_s:g} s): cannot resume from the measured'
                    ' pose until feedback returns')
        return ''

    def stop(self, now_s: float) -> tuple[bool, str, Target | None]:
        """Hold where it is; returns a hold target at the measured pose if a move was under way."""
        if self._phase in (Phase.HELD, Phase.DONE):
            return True, f'already {self._phase.value}', None
        self._phase = Phase.HELD
        self._hold_after_seq = None
        move = self._move
        pose = self.measured_pose(now_s)
        if move is None or move.arrived or pose is None:
            return True, 'held', None
        limit = self._config.limit_deg
        held = tuple(min(max(p, -limit), limit) for p in pose)
        self._seq += 1
        hold = Target(seq=self._seq, gait=self._gait.name, cycle=move.target.cycle,
                      row=move.target.row, positions_deg=held,
                      speeds_deg_s=tuple(self._config.max_speed_deg_s for _ in held),
                      move_time_s=None, from_measured=True, hold=True)
        return True, f'held at the measured pose during row {move.target.row}', hold

    def step(self, now_s: float) -> tuple[bool, str]:
        """Do one row (finish the interrupted one, else the next), then hold."""
        if self._phase is Phase.RUNNING:
            if self._hold_after_seq is not None:
                return False, 'a step is still under way'
            return False, 'running; call gait/stop first'
        refused = self._feedback_refusal(now_s)
        if refused:
            return False, refused
        if self._phase is Phase.DONE:
            self._cycles_done = 0
        self._resume()
        self._hold_after_seq = self._seq
        return True, 'stepping one row'

    def _resume(self) -> None:
        self._phase = Phase.RUNNING
        self._hold_after_seq = None
        self._fault = None
        self._hold_reason = None
        self._stale_seen_s = None
        if self._move is not None and not self._move.arrived:
            self._republish = True

    # -- stepping ---------------------------------------------------------------------

    def tick(self, now_s: float) -> list[Target]:
        """Advance the state machine to now_s; the targets to publish now (in order)."""
        if self._phase is not Phase.RUNNING:
            return []
        move = self._move
        if (move is None and self._config.stepping is Stepping.CLOSED_LOOP
                and self.measured_pose(now_s) is None):
            # Closed loop, the first row waits for a (fresh) measured pose: sent blind it
            # would go at max speed and have to be sent again, synchronised, once feedback
            # arrives (a bag would then hold row 1 twice).
            return []
        if move is not None and not move.arrived and self._feedback_lost(move, now_s):
            return []
        if move is not None and not move.arrived:
            if self._republish:
                self._republish = False
                return [self._publish(now_s, move.target.cycle, move.target.row, resend=True)]
            if not self._check_arrival(move, now_s):
                return []
        self._republish = False
        if (self._hold_after_seq is not None and move is not None
                and move.target.seq > self._hold_after_seq):
            self._hold_after_seq = None
            self._phase = Phase.HELD
            return []
        nxt = self._next_row()
        if nxt is None:
            self._phase = Phase.DONE
            return []
        return [self._publish(now_s, *nxt)]

    def _feedback_lost(self, move: _Move, now_s: float) -> bool:
        """Closed loop: True (and holds) once feedback that had come stays stale mid-move."""
        cfg = self._config
        if (cfg.stepping is not Stepping.CLOSED_LOOP or self._measured_s is None
                or now_s - self._measured_s <= cfg.feedback_max_age_s):
            return False
        if self._stale_seen_s is None or now_s <= self._stale_seen_s:
            # Stale on two ticks in a row: after a stall of this process the first tick may
            # run before the joint_states queued meanwhile are read; that is no lost driver.
            self._stale_seen_s = now_s
            return False
        target = move.target
        self._hold_reason = (
            f'feedback lost: no joint_states for more than {cfg.feedback_max_age_s:g} s during'
            f' row {target.row} (cycle {target.cycle}); gait/start resumes from the measured'
            ' pose')
        self._phase = Phase.HELD
        self._hold_after_seq = None
        self._republish = False
        return True

    def _check_arrival(self, move: _Move, now_s: float) -> bool:
        """True (and marks the move arrived) once the move is complete; may fault."""
        cfg = self._config
        if cfg.stepping is Stepping.TIMED:
            if move.deadline_s is None or now_s < move.deadline_s:
                return False
        else:
            fresh = self._measured_s is not None and self._measured_s >= move.published_s
            pose = self._measured if fresh else None
            within = pose is not None and all(
                abs(p - t) <= cfg.tolerance_deg
                for p, t in zip(pose, move.target.positions_deg))
            if not within:
                # Without fresh feedback the planner is blind: it never faults on the
                # timeout (feedback that stops mid-move holds instead, _feedback_lost).
                fresh_now = (self._measured_s is not None
                             and now_s - self._measured_s <= cfg.feedback_max_age_s)
                if (fresh_now and move.timeout_from_s is not None
                        and now_s - move.timeout_from_s > self.timeout_s(move)):
                    self._fault_move(move, now_s)
                return False
        move.arrived = True
        if move.target.row == self._gait.rows_per_cycle + 1:
            self._cycles_done += 1
        return True

    def timeout_s(self, move: _Move | None = None) -> float:
        """Closed-loop timeout (s) of a move: move time × factor, at least min_timeout_s."""
        move = move or self._move
        duration = move.target.move_time_s if move is not None else None
        if duration is None:
            duration = 2.0 * self._config.limit_deg / self._config.max_speed_deg_s
        return max(duration * self._config.timeout_factor, self._config.min_timeout_s)

    def _fault_move(self, move: _Move, now_s: float) -> None:
        pose = self._measured
        worst = ''
        if pose is not None:
            errs = [abs(p - t) for p, t in zip(pose, move.target.positions_deg)]
            j = max(range(len(errs)), key=errs.__getitem__)
            worst = f'; worst joint_{j + 1} is {errs[j]:.1f}° off'
        self._fault = (
            f'row {move.target.row} (cycle {move.target.cycle}) not reached within'
            f' {self.timeout_s(move):.2f} s (tolerance {self._config.tolerance_deg:g}°){worst}')
        self._phase = Phase.FAULTED
        self._hold_after_seq = None

    def _at_cycle_boundary(self) -> bool:
        move = self._move
        return move is None or (move.arrived and move.target.row == self._gait.rows_per_cycle + 1)

    def _next_row(self) -> tuple[int, int] | None:
        """(cycle, row) of the next target, None when the requested cycles are done."""
        move = self._move
        if move is None:
            return 1, 1
        cycle, row = move.target.cycle, move.target.row
        n = self._gait.rows_per_cycle
        if row <= n:
            if self._pending_gait is not None and self._pending_at_row:
                self._gait, self._pending_gait = self._pending_gait, None
            return cycle, row + 1
        cycles = self._config.cycles
        if cycles and self._cycles_done >= cycles:
            return None
        if self._pending_gait is not None:
            new, self._pending_gait = self._pending_gait, None
            self._gait = new
            here = move.target.positions_deg
            if self._pending_at_row or all(
                    abs(a - b) <= 1e-6 for a, b in zip(here, new.poses_deg[0])):
                # A row-boundary switch goes on with the new gait's next row, as mid-cycle.
                return cycle + 1, 2
            return cycle + 1, 1
        return cycle + 1, 2

    def _publish(self, now_s: float, cycle: int, row: int, resend: bool = False) -> Target:
        cfg = self._config
        gait = self._gait
        goal = gait.pose_of_row(row)
        prev = self._move
        measured = self.measured_pose(now_s)
        closed = cfg.stepping is Stepping.CLOSED_LOOP
        start: Row | None
        from_measured = False
        if measured is not None and (closed or prev is None or resend):
            start, from_measured = measured, True
        elif resend and prev is not None:
            start = prev.start_deg
        elif prev is not None:
            start = prev.target.positions_deg
        else:
            start = None
        if start is None:
            speeds = tuple(cfg.max_speed_deg_s for _ in goal)
            duration: float | None = None
        else:
            delta = displacement_deg(start, goal)
            duration = move_time_s(delta, cfg.max_speed_deg_s, gait.min_move_time_s)
            speeds = synchronised_speeds_deg_s(delta, cfg.max_speed_deg_s, gait.min_move_time_s)
        self._seq += 1
        if not resend:
            self._rows_published += 1
        target = Target(seq=self._seq, gait=gait.name, cycle=cycle, row=row,
                        positions_deg=goal, speeds_deg_s=speeds, move_time_s=duration,
                        from_measured=from_measured)
        wait = duration if duration is not None else 2.0 * cfg.limit_deg / cfg.max_speed_deg_s
        # Open loop cannot see the serial line or the servos: an allowance per move, if set.
        wait += cfg.timed_margin_s
        anchor = now_s
        if (prev is not None and prev.deadline_s is not None and not resend
                and 0.0 <= now_s - prev.deadline_s < MAX_SCHEDULE_LAG_S):
            # Keep the timed schedule on its own clock, so tick jitter does not add up.
            anchor = prev.deadline_s
        move = _Move(target=target, published_s=now_s, start_deg=start,
                     deadline_s=anchor + wait,
                     timeout_from_s=now_s if self._measured is not None else None)
        move.joints_tracked = tuple(
            j for j, v in enumerate(speeds)
            if start is not None and v > 0.0
            and abs(goal[j] - start[j]) > cfg.tolerance_deg)
        self._move = move
        self._last_move_time_s = duration
        return target

    # -- status -----------------------------------------------------------------------

    def status(self, now_s: float) -> PlannerStatus:
        """Snapshot for /diagnostics: phase, health, where in the gait, last spread."""
        move = self._move
        level, message = Level.OK, self._phase.value
        closed = self._config.stepping is Stepping.CLOSED_LOOP
        if self._phase is Phase.FAULTED:
            level, message = Level.ERROR, f'faulted: {self._fault}'
        elif self._phase is Phase.HELD and self._hold_reason is not None:
            level, message = Level.WARN, f'held: {self._hold_reason}'
        elif closed and self._measured is None and self._phase is Phase.RUNNING:
            level, message = Level.WARN, 'no joint_states yet'
        elif (closed and self._phase is Phase.RUNNING and self._measured_s is not None
              and now_s - self._measured_s > self._config.feedback_max_age_s):
            level, message = Level.WARN, 'joint_states stale: waiting for feedback'
        return PlannerStatus(
            phase=self._phase, level=level, message=message, gait=self._gait.name,
            cycle=move.target.cycle if move else 0, row=move.target.row if move else 0,
            cycles_done=self._cycles_done, rows_published=self._rows_published,
            stepping=self._config.stepping, max_speed_deg_s=self._config.max_speed_deg_s,
            last_move_time_s=self._last_move_time_s, last_spread_ms=self._last_spread_ms,
            pending_gait=self._pending_gait.name if self._pending_gait else None,
            fault=self._fault, hold_reason=self._hold_reason,
            feedback_age_s=None if self._measured_s is None else now_s - self._measured_s)
