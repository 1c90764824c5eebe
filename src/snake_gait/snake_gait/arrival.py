"""Move supervision of the gait planner: is the move done, late or failed (no rclpy).

Timed stepping: a move is done at its deadline. Closed loop: done when every measured joint
is within the tolerance of its target; a move that overruns its timeout (move time × factor,
at least min_timeout_s) while feedback is fresh is late and faults; feedback that had come
and stays stale mid-move is lost (the gait holds).

With ``predict_arrival`` closed loop also predicts the end of a move from the last two
reports (every joint going at its commanded speed; the reports must hold at their stamps,
as servo_driver's do): the next row goes out ``lead_s`` before that end, the least time its
target takes from this planner to the servo line (``target_latency_s``) plus the line's time
until its first servo command has arrived (``command_wire_s``, from servo_config), so its
first frame lands as the joints arrive, from the pose the joints are then at (the row's
target), and not earlier even when every joint is already within the tolerance, so its
frames do not overtake the joints' last degrees. A joint that does not keep up gives no prediction,
so the move waits for feedback and faults on its timeout as before; one that stops after
the last report before the send is not seen in time, and faults the next row.
"""

from __future__ import annotations

from enum import Enum

from snake_gait.feedback import Feedback
from snake_gait.move import Move
from snake_gait.planner_types import PlannerConfig, Stepping
from snake_gait.tables import Row


class Verdict(Enum):
    """What judge says of a move at a time."""

    GOING = 'going'           # not done yet
    ARRIVED = 'arrived'       # at the deadline (timed) or every joint within tolerance
    PREDICTED = 'predicted'   # closed loop: the predicted send time has come
    LATE = 'late'             # closed loop: over its timeout with fresh feedback


def timeout_s(config: PlannerConfig, move: Move | None) -> float:
    """Closed-loop timeout (s) of a move: move time × factor, at least min_timeout_s."""
    duration = move.target.move_time_s if move is not None else None
    if duration is None:
        duration = 2.0 * config.limit_deg / config.max_speed_deg_s
    return max(duration * config.timeout_factor, config.min_timeout_s)


def lead_s(config: PlannerConfig) -> float:
    """How long (s) before the predicted end of a move the next row goes out: the least time
    from its publication to the servo line plus the line's time to its first servo command."""
    return config.target_latency_s + config.command_wire_s


def predicted_send_s(config: PlannerConfig, move: Move) -> float | None:
    """When (s) the next row goes out by prediction: lead_s before the predicted end."""
    if move.predicted_end_s is None:
        return None
    return move.predicted_end_s - lead_s(config)


def observe(config: PlannerConfig, fb: Feedback, move: Move, now_s: float, pose: Row) -> None:
    """Closed loop: track the joints' arrivals and predict the move's end from a pose (deg) at now_s."""
    closed = config.stepping is Stepping.CLOSED_LOOP
    if closed:
        # Timed stepping moves on whether or not the joints arrived: no arrival to time.
        move.track_arrival(now_s, pose, config.tolerance_deg)
    move.predicted_end_s = None
    if (config.predict_arrival and closed and not move.arrived
            and fb.previous is not None and fb.previous_s is not None):
        move.predicted_end_s = move.predict_end(now_s, pose, fb.previous_s, fb.previous,
                                                config.tolerance_deg)


def judge(config: PlannerConfig, fb: Feedback, move: Move, now_s: float) -> Verdict:
    """Whether a move not yet arrived is going, arrived, predicted to end now, or late.

    PREDICTED also estimates the arrivals of the joints not yet within tolerance.
    """
    if config.stepping is Stepping.TIMED:
        if move.deadline_s is None or now_s < move.deadline_s:
            return Verdict.GOING
        return Verdict.ARRIVED
    fresh = fb.at_s is not None and fb.at_s >= move.published_s
    pose = fb.pose if fresh else None
    within = pose is not None and all(
        abs(p - t) <= config.tolerance_deg for p, t in zip(pose, move.target.positions_deg))
    fresh_now = fb.is_fresh(now_s, config.feedback_max_age_s)
    due = predicted_send_s(config, move)
    # Within tolerance too, joints still closing in are at the target when the next row's
    # frames land: it goes out at the predicted end and starts from the target, not from a
    # pose up to the tolerance short of it, which gives a joint that turns back too slow a
    # speed (a move stretched by up to 30 %). Joints at rest start from where they are.
    predicted = (fresh_now and due is not None and now_s >= due
                 and (not within or (fb.previous is not None and fb.previous_s is not None
                                     and move.closing_in(fb.previous_s, fb.previous, fb.at_s,
                                                         fb.pose))))
    if within and fresh_now and due is not None and now_s < due:
        # Within tolerance but still moving: the next row's frames would overtake the
        # joints' last degrees; it goes out at the predicted end instead.
        return Verdict.GOING
    if not within and not predicted:
        # Without fresh feedback the planner is blind: it never faults on the timeout
        # (feedback that stops mid-move holds instead, feedback_lost).
        if (fresh_now and move.timeout_from_s is not None
                and now_s - move.timeout_from_s > timeout_s(config, move)):
            return Verdict.LATE
        return Verdict.GOING
    if not predicted:
        return Verdict.ARRIVED
    if pose is not None and fb.at_s is not None:
        move.estimate_remaining_arrivals(fb.at_s, pose)
    return Verdict.PREDICTED


def next_check_s(config: PlannerConfig, fb: Feedback, move: Move) -> float | None:
    """Closed loop: when (s) a move under way must be judged again without new input, None: on input only."""
    times: list[float] = []
    check = fb.next_check_s(config.feedback_max_age_s)
    if check is not None:
        times.append(check)
    if move.timeout_from_s is not None:
        times.append(move.timeout_from_s + timeout_s(config, move) + 1e-6)
    due = predicted_send_s(config, move)
    if due is not None:
        times.append(due)
    return min(times) if times else None


def feedback_lost(config: PlannerConfig, fb: Feedback, move: Move, now_s: float,
                  driver_note: str = '') -> str:
    """Closed loop: the hold reason once feedback that had come stays stale mid-move, else ''
    (with what the servo driver reports, ``driver_note``, if it reports a problem)."""
    if (config.stepping is not Stepping.CLOSED_LOOP
            or not fb.stale_twice(now_s, config.feedback_max_age_s)):
        return ''
    target = move.target
    return (f'feedback lost: no joint_states for more than {config.feedback_max_age_s:g} s'
            f' during row {target.row} (cycle {target.cycle}){_driver_says(driver_note)};'
            ' gait/start resumes from the measured pose')


def _driver_says(note: str) -> str:
    return f'; servo_driver reports: {note}' if note else ''


def fault_reason(config: PlannerConfig, fb: Feedback, move: Move, driver_note: str = '') -> str:
    """Why a late move faults: its row, the timeout (s), the tolerance, the worst joint and
    what the servo driver reports (``driver_note``: a rejected target, a silent servo), which
    names the cause where the worst joint is only a symptom."""
    worst = ''
    if fb.pose is not None:
        errs = [abs(p - t) for p, t in zip(fb.pose, move.target.positions_deg)]
        j = max(range(len(errs)), key=errs.__getitem__)
        worst = f'; worst joint_{j + 1} is {errs[j]:.1f}° off'
    return (f'row {move.target.row} (cycle {move.target.cycle}) not reached within'
            f' {timeout_s(config, move):.2f} s (tolerance {config.tolerance_deg:g}°){worst}'
            f'{_driver_says(driver_note)}')
