"""The driver's /diagnostics content (board-neutral, no rclpy): one level and message, and
the counters, rates, tracking errors and last plan as key/values. Levels are the ints of
DiagnosticStatus (snake_msgs_py.diagnostics.level_of turns them into its bytes)."""

from __future__ import annotations

import math
import re
from typing import TYPE_CHECKING

from snake_msgs_py import contract

if TYPE_CHECKING:
    from snake_servo_driver.driver import ServoDriverCore
    from snake_servo_driver.targets import TargetQueue

OK, WARN, ERROR, STALE = 0, 1, 2, 3
# A rejected target's reason is reported on /diagnostics for this long (s), then dropped.
REJECT_REPORT_S = 10.0
# A rejected target turns the level to WARN for this long (s).
REJECT_WARN_S = 2.0


def status(core: ServoDriverCore, now: float) -> tuple[int, str]:
    """Overall diagnostic level and message."""
    cfg = core.config
    port = cfg.port if core.device in ('', cfg.port) else f'{cfg.port} → {core.device}'
    if not core.link.is_open:
        return ERROR, contract.cap_reason(f'port {cfg.port}: {core.link_state}')
    checks = core.replies
    if not checks.checked:
        return ERROR, contract.cap_reason(f'port {port}: {checks.check_state()}')
    stale = [(name, ch) for name, ch in zip(cfg.joint_names, cfg.channels)
             if name not in checks.measured or now - checks.measured[name].t > cfg.stale_after_s]
    if stale and cfg.poll_rate_hz > 0:
        silent = ', '.join(f'{name} (channel {ch})' for name, ch in stale)
        return ERROR, contract.cap_reason(
            f'no fresh position reply within {cfg.stale_after_s} s from {silent}: joint_states'
            ' stopped')
    if not core.targets.enabled:
        return WARN, 'disabled (emergency stop): no position frame is written'
    share, bad, total = checks.bad_reply_share(now)
    if share > cfg.max_bad_reply_share:
        return WARN, (f'{bad} of {total} replies in the last {cfg.health_window_s:g} s lost or'
                      f' discarded ({share:.0%} > {cfg.max_bad_reply_share:.0%})')
    return reject_status(core.targets, now) or (OK, 'running')


def common_values(port: str, baudrate: int, link_state: str, q: TargetQueue) -> dict[str, object]:
    """The first key/values of every board's report: device, link, e-stop and limit."""
    return {'port': port, 'baudrate': baudrate, 'link': link_state, 'enabled': q.enabled,
            'limit_deg': q.limit_deg}


def reject_values(q: TargetQueue, now: float) -> dict[str, object]:
    """The latest target rejection while it is recent or no target was accepted since."""
    recent = q.last_reject_t is not None and (q.rejecting or now - q.last_reject_t < REJECT_REPORT_S)
    return {'last_reject': contract.cap_reason(q.last_reject) if recent else '',
            'last_reject_age_s': '' if q.last_reject_t is None else now - q.last_reject_t,
            'rejecting': q.rejecting}


def reject_status(q: TargetQueue, now: float) -> tuple[int, str] | None:
    """ERROR while the newest target was rejected and none accepted since (the servos cannot
    follow the gait: a too tight joint_limit_deg, say); WARN while a rejection is recent."""
    if q.rejecting:
        return ERROR, contract.cap_reason(f'{q.rejects_in_a_row} targets in a row rejected, none'
                                          f' moves the servos: {q.last_reject}')
    if q.last_reject_t is not None and now - q.last_reject_t < REJECT_WARN_S:
        return WARN, q.last_reject
    return None


def episode(level: int, message: str) -> tuple[int, str]:
    """One key per kind of problem: the level and the message with its numbers blanked, so
    a status is logged once when it starts, not on every report while its counts change."""
    return level, re.sub(r'[-+]?\d+(\.\d+)?', '#', message)


class Rates:
    """Command and poll rates between two calls of values()."""

    def __init__(self) -> None:
        self._snap: tuple[float, int, int] | None = None

    def update(self, now: float, moves: int, replies: int) -> tuple[float, float] | None:
        """(moves/s, replies/s) since the previous call (None on the first)."""
        prev, self._snap = self._snap, (now, moves, replies)
        if prev is None or now <= prev[0]:
            return None
        dt = now - prev[0]
        return (moves - prev[1]) / dt, (replies - prev[2]) / dt


def values(core: ServoDriverCore, now: float) -> dict[str, object]:
    """Counters, rates since the previous call, target age, tracking errors and the last plan."""
    cfg, c, q, tr = core.config, core.counters, core.targets, core.tracker
    values = common_values(cfg.port, cfg.baudrate, core.link_state, q)
    values['sync_mode'] = cfg.sync_mode
    values.update(vars(c))
    rates = core.rates.update(now, c.moves_sent, c.replies)
    if rates is not None:
        values['achieved_command_rate_hz'] = rates[0]
        values['achieved_poll_rate_hz'] = rates[1] / len(cfg.joint_names)
    values['poll_rate_target_hz'] = cfg.poll_rate_hz
    values['followup_late_ms'] = core.followup_late_s * 1e3
    values['followup_late_max_ms'] = core.followup_late_max_s * 1e3
    values['last_target_age_s'] = '' if tr.last_target_t is None else now - tr.last_target_t
    values.update(reject_values(q, now))
    values['device'] = core.device
    checks = core.replies
    values['start_check'] = 'passed' if checks.checked else 'waiting'
    values['start_check_ms'] = '' if checks.check_s is None else checks.check_s * 1e3
    share, bad, total = checks.bad_reply_share(now)
    values['bad_reply_share'] = share
    values['bad_replies_in_window'] = bad
    values['replies_due_in_window'] = total
    for name in cfg.joint_names:
        m = checks.measured.get(name)
        target = tr.last_target_deg.get(name)
        values[f'{name}.position_deg'] = '' if m is None else m.angle_deg
        values[f'{name}.tracking_error_deg'] = '' if m is None or target is None else target - m.angle_deg
    p = tr.last_plan
    if p is not None:
        values['plan.mode'] = p.mode
        values['plan.ideal_move_s'] = p.ideal_s
        values['plan.move_s'] = '' if p.move_s is None else p.move_s
        values['plan.spread_ms'] = '' if p.spread_s is None else p.spread_s * 1e3
        values['plan.burst_bytes'] = len(p.burst)
        for f in p.frames:
            values[f'plan.{f.name}.speed_value'] = f.speed
            values[f'plan.{f.name}.offset_ms'] = f.start_s * 1e3
            if f.final_speed is not None and f.switch_s is not None:
                values[f'plan.{f.name}.final_speed_value'] = f.final_speed
                values[f'plan.{f.name}.switch_ms'] = f.switch_s * 1e3
    return values
