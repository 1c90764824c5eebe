"""The SC16A core's /diagnostics content (no rclpy): one level and message, and the counters,
rates, tracking errors and last plan as key/values."""

from __future__ import annotations

from typing import Protocol

from snake_msgs_py import contract

from snake_servo_driver.common.counters import Counters
from snake_servo_driver.common.report import ERROR, OK, WARN, common_values, reject_status, reject_values
from snake_servo_driver.common.targets import TargetQueue
from snake_servo_driver.sc16a.config import SC16AConfig
from snake_servo_driver.sc16a.replies import ReplyChecker
from snake_servo_driver.sc16a.tracking import MoveTracker


class Reported(Protocol):
    """What the report reads of the SC16A core: its config, its parts and the line's state."""

    config: SC16AConfig
    counters: Counters
    targets: TargetQueue
    tracker: MoveTracker
    replies: ReplyChecker
    rates: Rates
    device: str                 # what the port resolved to at the last open
    followup_late_s: float
    followup_late_max_s: float

    @property
    def is_open(self) -> bool:
        """True while the port is open."""

    @property
    def link_state(self) -> str:
        """What the port connection is doing ('open', or why not)."""


def status(core: Reported, now: float) -> tuple[int, str]:
    """Overall diagnostic level and message."""
    cfg = core.config
    port = cfg.port if core.device in ('', cfg.port) else f'{cfg.port} → {core.device}'
    if not core.is_open:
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


def values(core: Reported, now: float) -> dict[str, object]:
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
