"""The gait planner as a pure state machine: which row to command next, and when (no rclpy).

Time is passed in (seconds, any monotonic clock). The planner walks a GaitTable row by row:
first the start pose (row 1), then each cycle's rows 2..n+1 (row n+1 is row 1 again). Each
target carries the synchronised speeds of its move (Table 5 rule). It moves on either when
the move's time has passed (timed, open loop) or when every measured joint is within a
tolerance of its target (closed loop); a closed-loop move that overruns its timeout faults
and holds instead of running on blind. In closed loop, feedback that stops mid-gait (a
driver that died) holds the gait too; it resumes only on start(), from the pose then measured.
Whether a move is done, late or failed, and the predicted end of a move with
``predict_arrival`` (the default), is judged in snake_gait.arrival.

The control phases change only through TRANSITIONS (snake_gait.planner_types), a table of
(phase, event) -> phase; what else an event does is in the method that raises it. ``next_wakeup_s`` tells an
event-driven caller when to tick next without new input (a deadline, a timeout, a
predicted end); feedback, services and settings changes are events of their own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

from snake_gait import arrival
from snake_gait.arrival import Verdict
from snake_gait.errors import PlannerError
from snake_gait.feedback import Feedback, report_time_s
from snake_gait.move import Move
from snake_gait.planner_types import (
    TRANSITIONS, Event, Level, Phase, PlannerConfig, PlannerStatus, Stepping, Target, health,
    parse_stepping)
from snake_gait.sequence import GaitSequence, check_gait, hold_target, new_move, start_pose
from snake_gait.tables import GaitTable, Row

__all__ = ['TRANSITIONS', 'Event', 'GaitPlanner', 'Level', 'Phase', 'PlannerConfig',
           'PlannerStatus', 'Stepping', 'Target', 'parse_stepping', 'report_time_s']

@dataclass
class _Run:
    """Counters and the reasons shown in status."""

    seq: int = 0
    rows_published: int = 0
    cycles_done: int = 0
    fault: str | None = None
    hold_reason: str | None = None
    last_spread_ms: float | None = None
    last_move_time_s: float | None = None
    republish: bool = False               # resend the interrupted row on the next tick
    hold_after_seq: int | None = None     # a step: hold once a later row would go out


class GaitPlanner:
    """Steps a GaitTable row by row; feed it time (s) and measured poses (deg), publish what tick returns."""

    def __init__(self, gait: GaitTable, config: PlannerConfig | None = None,
                 autostart: bool = True) -> None:
        self._config = (config or PlannerConfig()).validated()
        check_gait(gait, self._config.limit_deg)
        self._seq = GaitSequence(gait)
        self._phase = Phase.RUNNING if autostart else Phase.HELD
        self._move: Move | None = None
        self._fb = Feedback()
        self._run = _Run()
        # What the servo driver last reported as wrong ('' if nothing): fault texts name it.
        self.driver_note = ''

    # -- settings ---------------------------------------------------------------------

    @property
    def config(self) -> PlannerConfig:
        """The current settings."""
        return self._config

    @property
    def gait(self) -> GaitTable:
        """The gait being stepped."""
        return self._seq.gait

    @property
    def phase(self) -> Phase:
        """running, held, faulted or done."""
        return self._phase

    @property
    def cycles_done(self) -> int:
        """Completed cycles (arrivals at the closing row)."""
        return self._run.cycles_done

    @property
    def rows_published(self) -> int:
        """Gait rows published so far (resent and hold targets not counted)."""
        return self._run.rows_published

    def configure(self, now_s: float, **changes: Any) -> None:
        """Change settings (PlannerConfig field names); they apply from the next move."""
        self.set_config(now_s, self._config.changed(**changes))

    def set_config(self, now_s: float, config: PlannerConfig) -> None:
        """Use validated settings from now on (they apply from the next move)."""
        new = config.validated()
        switched_to_closed = (new.stepping is Stepping.CLOSED_LOOP
                              and self._config.stepping is not Stepping.CLOSED_LOOP)
        self._config = new
        if switched_to_closed and self._move is not None:
            self._move.timeout_from_s = now_s if self._fb.pose is not None else None
        if (new.cycles and self._run.cycles_done >= new.cycles and self._at_cycle_boundary()
                and self._phase is Phase.RUNNING):
            self._transition(Event.CYCLES_DONE)

    def request_gait(self, gait: GaitTable, at_row_boundary: bool = False) -> bool:
        """Switch gait at the next cycle boundary (now if none has begun); True if applied now.

        With ``at_row_boundary`` a gait with as many rows per cycle takes over at the next
        row boundary instead: its next row follows the row now under way (a steered variant
        of the same gait keeps the row sequence, hence the grip pattern).
        """
        self.check_gait(gait)
        return self._seq.request(gait, at_row_boundary, idle=self._move is None)

    def check_gait(self, gait: GaitTable) -> None:
        """PlannerError unless ``gait`` could replace the running one (limits, joint count)."""
        check_gait(gait, self._config.limit_deg, same_joints_as=self._seq.gait)

    def _transition(self, event: Event) -> bool:
        """Apply (phase, event) from TRANSITIONS; False (phase unchanged) if the pair is not listed."""
        nxt = TRANSITIONS.get((self._phase, event))
        if nxt is None:
            return False
        self._phase = nxt
        if nxt is not Phase.RUNNING:
            self._run.hold_after_seq = None
        return True

    # -- feedback ---------------------------------------------------------------------

    def measure(self, now_s: float, positions_deg: Sequence[float]) -> None:
        """Record a measured pose (deg) received at now_s."""
        if len(positions_deg) != self._seq.gait.joint_count:
            raise PlannerError(
                f'{len(positions_deg)} measured joints; the gait {self._seq.gait.name!r} has'
                f' {self._seq.gait.joint_count}')
        values = tuple(float(p) for p in positions_deg)
        if not all(math.isfinite(v) for v in values):
            raise PlannerError(f'measured pose {values} has a non-finite angle')
        fb = self._fb
        resumed = fb.record(now_s, values, self._config.feedback_max_age_s)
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
            self._run.republish = True
        arrival.observe(self._config, fb, move, now_s, values)
        if self._closed_loop():
            self._note_spread(move)

    def measured_pose(self, now_s: float) -> Row | None:
        """The last measured pose (deg) if it is fresh, else None."""
        return self._fb.pose if self._fb.is_fresh(now_s, self._config.feedback_max_age_s) else None

    def _closed_loop(self) -> bool:
        return self._config.stepping is Stepping.CLOSED_LOOP

    # -- control ----------------------------------------------------------------------

    def start(self, now_s: float) -> tuple[bool, str]:
        """Run (resume a held or faulted gait, or run again after done)."""
        if self._phase is Phase.RUNNING and self._run.hold_after_seq is None:
            return False, 'already running'
        move = self._move
        resend = move is not None and not move.arrived
        refused = self._resume(now_s, Event.START)
        if refused:
            return False, refused
        if move is not None and resend:
            return True, (f'running {self._seq.gait.name}: row {move.target.row} again'
                          ' from the measured pose')
        return True, f'running {self._seq.gait.name}'

    def stop(self, now_s: float) -> tuple[bool, str, Target | None]:
        """Hold where it is; returns a hold target at the measured pose if a move was under way."""
        if not self._transition(Event.STOP):
            return True, f'already {self._phase.value}', None
        move = self._move
        pose = self.measured_pose(now_s)
        if move is None or move.arrived or pose is None:
            return True, 'held', None
        self._run.seq += 1
        hold = hold_target(self._config, self._run.seq, self._seq.gait.name, move, pose)
        return True, f'held at the measured pose during row {move.target.row}', hold

    def step(self, now_s: float) -> tuple[bool, str]:
        """Do one row (finish the interrupted one, else the next), then hold."""
        if self._phase is Phase.RUNNING:
            if self._run.hold_after_seq is not None:
                return False, 'a step is still under way'
            return False, 'running; call gait/stop first'
        refused = self._resume(now_s, Event.STEP)
        if refused:
            return False, refused
        self._run.hold_after_seq = self._run.seq
        return True, 'stepping one row'

    def _resume(self, now_s: float, event: Event) -> str:
        """Run again by ``event`` (START or STEP); else why not (feedback stale) and nothing changes."""
        refused = self._fb.resume_refusal(now_s, self._config.feedback_max_age_s)
        if refused and self._closed_loop():
            return refused
        if self._phase is Phase.DONE:
            self._run.cycles_done = 0
        self._transition(event)
        run = self._run
        run.hold_after_seq = None
        run.fault = None
        run.hold_reason = None
        self._fb.stale_seen_s = None
        if self._move is not None and not self._move.arrived:
            run.republish = True
        return ''

    # -- stepping ---------------------------------------------------------------------

    def tick(self, now_s: float) -> list[Target]:
        """Advance the state machine to now_s; the targets to publish now (in order)."""
        if self._phase is not Phase.RUNNING:
            return []
        move = self._move
        run = self._run
        if move is None and self._closed_loop() and self.measured_pose(now_s) is None:
            # Closed loop, the first row waits for a (fresh) measured pose: sent blind it
            # would go at max speed and have to be sent again, synchronised, once feedback
            # arrives (a bag would then hold row 1 twice).
            return []
        if move is not None and not move.arrived and self._feedback_lost(move, now_s):
            return []
        predicted = False
        if move is not None and not move.arrived:
            if run.republish:
                run.republish = False
                return [self._publish(now_s, move.target.cycle, move.target.row, resend=True)]
            arrival = self._check_arrival(move, now_s)
            if arrival is None:
                return []
            predicted = arrival
        run.republish = False
        if (run.hold_after_seq is not None and move is not None
                and move.target.seq > run.hold_after_seq):
            self._transition(Event.STEP_DONE)
            return []
        nxt = self._next_row()
        if nxt is None:
            self._transition(Event.CYCLES_DONE)
            return []
        return [self._publish(now_s, *nxt, predicted=predicted)]

    def next_wakeup_s(self, now_s: float) -> float | None:
        """When (s) tick must run next without new input (deadline, timeout, predicted end); None: on input only."""
        move = self._move
        if self._phase is not Phase.RUNNING:
            return None
        if self._run.republish:
            return now_s
        if move is None:
            # Closed loop, the first row waits for a pose (a joint_states event).
            return None if self._closed_loop() and self.measured_pose(now_s) is None else now_s
        if move.arrived:
            return now_s
        if not self._closed_loop():
            return move.deadline_s
        return arrival.next_check_s(self._config, self._fb, move)

    def _feedback_lost(self, move: Move, now_s: float) -> bool:
        """Closed loop: True (and holds) once feedback that had come stays stale mid-move."""
        reason = arrival.feedback_lost(self._config, self._fb, move, now_s,
                                       self.driver_note)
        if not reason:
            return False
        self._run.hold_reason = reason
        self._transition(Event.FEEDBACK_LOST)
        self._run.republish = False
        return True

    def _check_arrival(self, move: Move, now_s: float) -> bool | None:
        """None while the move goes on; else marks it arrived: True if by prediction. May fault."""
        verdict = arrival.judge(self._config, self._fb, move, now_s)
        if verdict is Verdict.LATE:
            self._run.fault = arrival.fault_reason(self._config, self._fb, move, self.driver_note)
            self._transition(Event.TIMEOUT)
        if verdict is Verdict.GOING or verdict is Verdict.LATE:
            return None
        if verdict is Verdict.PREDICTED:
            self._note_spread(move)
        move.arrived = True
        if self._seq.closes_cycle(move.target.row):
            self._run.cycles_done += 1
        return verdict is Verdict.PREDICTED

    def _note_spread(self, move: Move) -> None:
        if move.spread_ms is not None:
            self._run.last_spread_ms = move.spread_ms

    def timeout_s(self, move: Move | None = None) -> float:
        """Closed-loop timeout (s) of a move: move time × factor, at least min_timeout_s."""
        return arrival.timeout_s(self._config, move or self._move)

    def _at_cycle_boundary(self) -> bool:
        move = self._move
        return move is None or (move.arrived and self._seq.closes_cycle(move.target.row))

    def _next_row(self) -> tuple[int, int] | None:
        """(cycle, row) of the next target, None when the requested cycles are done."""
        last = None if self._move is None else self._move.target
        return self._seq.next_row(last, self._config.cycles, self._run.cycles_done)

    def _publish(self, now_s: float, cycle: int, row: int, resend: bool = False,
                 predicted: bool = False) -> Target:
        start, from_measured = start_pose(self._move, self.measured_pose(now_s),
                                          self._closed_loop(), resend, predicted)
        run = self._run
        run.seq += 1
        if not resend:
            run.rows_published += 1
        self._move = new_move(self._config, self._seq.gait, run.seq, cycle, row, start,
                              from_measured, now_s, self._move, resend, self._fb.pose is not None)
        run.last_move_time_s = self._move.target.move_time_s
        return self._move.target

    # -- status -----------------------------------------------------------------------

    def status(self, now_s: float) -> PlannerStatus:
        """Snapshot for /diagnostics: phase, health, where in the gait, last spread."""
        move = self._move
        run = self._run
        age = self._fb.age_s(now_s)
        level, message = health(self._phase, run.fault, run.hold_reason, self._closed_loop(), age,
                                self._config.feedback_max_age_s)
        return PlannerStatus(
            phase=self._phase, level=level, message=message, gait=self._seq.gait.name,
            cycle=move.target.cycle if move else 0, row=move.target.row if move else 0,
            cycles_done=run.cycles_done, rows_published=run.rows_published,
            stepping=self._config.stepping, max_speed_deg_s=self._config.max_speed_deg_s,
            last_move_time_s=run.last_move_time_s, last_spread_ms=run.last_spread_ms,
            pending_gait=self._seq.pending.name if self._seq.pending else None,
            fault=run.fault, hold_reason=run.hold_reason, feedback_age_s=age)
