"""The /diagnostics parts every board's report shares (no rclpy): the levels, the first
key/values, target rejections and the episode key the node logs by. Levels are the ints of
DiagnosticStatus (snake_msgs_py.diagnostics.level_of turns them into its bytes)."""

from __future__ import annotations

import re

from snake_msgs_py import contract

from snake_servo_driver.common.targets import TargetQueue

OK, WARN, ERROR, STALE = 0, 1, 2, 3
# A rejected target's reason is reported on /diagnostics for this long (s), then dropped.
REJECT_REPORT_S = 10.0
# A rejected target turns the level to WARN for this long (s).
REJECT_WARN_S = 2.0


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
