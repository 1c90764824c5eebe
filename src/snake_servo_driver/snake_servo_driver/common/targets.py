"""Joint limits, the emergency stop and the target queue of the driver (board-neutral, no rclpy).

A target waits for the line and a newer one replaces it (never a backlog); a target older
than its maximum age, or outside a limit tightened while it waited, is never sent.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

from snake_msgs_py import contract
from snake_msgs_py.errors import ContractError

from snake_servo_driver.common.counters import Counters
from snake_servo_driver.errors import CalibrationError, SafetyError

# Paper eq. 12: the linkage's toggle position; limits may only be tighter.
MAX_LIMIT_DEG = contract.JOINT_LIMIT_DEG
# Smallest joint limit accepted (deg): below it no gait row fits and every target is refused.
MIN_LIMIT_DEG = 1.0
# Targets rejected in a row after which the driver reports that nothing it is sent moves the servos.
REJECTING_AFTER = 2


def check_limit_deg(limit_deg: float) -> float:
    """The limit if it is within [1, 45]° (paper eq. 12); SafetyError otherwise."""
    if not (math.isfinite(limit_deg) and MIN_LIMIT_DEG <= limit_deg <= MAX_LIMIT_DEG + 1e-9):
        raise SafetyError(f'joint limit {limit_deg}° must be within [{MIN_LIMIT_DEG:g}, {MAX_LIMIT_DEG:g}]°'
                          ' (paper eq. 12; a tighter limit refuses every gait row)')
    return limit_deg


class TargetQueue:
    """The newest accepted target, the joint limit and the enable switch (e-stop)."""

    def __init__(self, joint_names: Sequence[str], limit_deg: float,
                 check_target: Callable[[str, float], None], counters: Counters) -> None:
        self.joint_names = tuple(joint_names)
        self.limit_deg = check_limit_deg(limit_deg)
        self._check_target = check_target   # the board's own check (position values)
        self._c = counters
        self.enabled = True
        self.pending: tuple[contract.JointCommand, float] | None = None
        self.last_reject = ''
        self.last_reject_t: float | None = None
        self.rejects_in_a_row = 0   # rejections since the last accepted target

    @property
    def rejecting(self) -> bool:
        """True once REJECTING_AFTER targets in a row were rejected, until one is accepted:
        the servos cannot follow what is sent (a single malformed message does not count)."""
        return self.rejects_in_a_row >= REJECTING_AFTER

    def _reject(self, reason: str, now: float) -> str:
        self._c.targets_rejected += 1
        self.last_reject = contract.cap_reason(reason)
        self.last_reject_t = now
        self.rejects_in_a_row += 1
        return self.last_reject

    def refuse(self, reason: str, now: float) -> str:
        """A target refused from its serialised bytes (too big, or broken): received and rejected."""
        self._c.targets_received += 1
        return self._reject(f'target rejected: {reason}', now)

    def submit(self, names: Sequence[str], positions_rad: Sequence[float],
               velocities_rad_s: Sequence[float], now: float) -> str:
        """Queue a target (newest wins); returns '' if accepted, else the rejection reason."""
        self._c.targets_received += 1
        if not self.enabled:
            self._c.targets_ignored_disabled += 1
            return 'servo output disabled (servo/enable false): target ignored'
        try:
            cmd = contract.validate_joint_vector(names, positions_rad, velocities_rad_s, self.joint_names,
                                                 limit_rad=math.radians(self.limit_deg))
            for name, pos in zip(cmd.names, cmd.positions):
                self._check_target(name, math.degrees(pos))
        except (ContractError, CalibrationError) as err:
            return self._reject(f'target rejected: {err}', now)
        if self.pending is not None:
            self._c.targets_coalesced += 1
        self.pending = (cmd, now)
        self.rejects_in_a_row = 0
        self._c.targets_accepted += 1
        return ''

    def take(self, now: float, max_age_s: float) -> contract.JointCommand | None:
        """The pending target if it may be sent now (None if none, too old, or now outside the limit)."""
        if self.pending is None:
            return None
        cmd, t_received = self.pending
        self.pending = None
        if now - t_received > max_age_s:
            self._c.targets_expired += 1
            return None
        limit_rad = math.radians(self.limit_deg) + 1e-9
        if any(abs(p) > limit_rad for p in cmd.positions):
            self._reject(f'target rejected: outside the joint limit ±{self.limit_deg}° tightened since it arrived', now)
            return None
        return cmd

    def expire(self, now: float, max_age_s: float) -> None:
        """Drop the pending target once it is too old (while frames are held back)."""
        if self.pending is not None and now - self.pending[1] > max_age_s:
            self.pending = None
            self._c.targets_expired += 1

    def set_enabled(self, enabled: bool) -> None:
        """Enable output; disabling is an emergency stop and forgets the queued target."""
        self.enabled = bool(enabled)
        if not self.enabled:
            self.pending = None

    def check_limit_change(self, limit_deg: float) -> None:
        """SafetyError if ``limit_deg`` is out of range or would loosen the current limit."""
        check_limit_deg(limit_deg)
        if limit_deg > self.limit_deg + 1e-12:
            raise SafetyError(f'joint limit {limit_deg}° would loosen the current ±{self.limit_deg}°;'
                              ' limits can only be tightened at run time')

    def set_limit_deg(self, limit_deg: float) -> None:
        """Tighten the joint limit (deg); SafetyError if it would loosen it or is out of range."""
        self.check_limit_change(limit_deg)
        self.limit_deg = limit_deg
