"""The driver's checks of position replies (board-neutral, no rclpy).

No SC16A reply carries a checksum, so every reply is judged by what the servo can have done:
after each (re)connect, ``check_replies`` consistent replies per joint before any frame
(the start-up check); then each reply must fit the frames in effect (not faster than
commanded, not beyond the targets, near a trusted plan), and a jump is believed only when
``check_replies`` replies in a row agree on it. The share of lost or discarded replies over
a window is the link's health.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Callable, Protocol, Sequence

from snake_msgs_py import contract

from snake_servo_driver.common.counters import Counters
from snake_servo_driver.sc16a.tracking import Measurement, MoveTracker, TRUST_PLAN_DEG

# Reply outcomes kept for the health window at most (bounds memory whatever the window).
MAX_OUTCOMES = 4096


class ReplyChecker:
    """Measurements per joint, the start-up check and the reply health window."""

    def __init__(self, joint_names: Sequence[str], config: CheckSettings, tracker: MoveTracker,
                 max_speed_deg_s: Callable[[str], float], counters: Counters) -> None:
        self.joint_names = tuple(joint_names)
        self.cfg = config
        self.tracker = tracker
        self._max_speed = max_speed_deg_s
        self._c = counters
        self.measured: dict[str, Measurement] = {}
        self._suspect: dict[str, list[Measurement]] = {}
        self._outcomes: deque[tuple[float, bool]] = deque(maxlen=MAX_OUTCOMES)
        self.opened_at: float | None = None
        self.check_s: float | None = None        # how long the last start-up check took
        self.checked = False
        self._check: dict[str, list[Measurement]] = {}

    def restart(self) -> None:
        """A new connection: the start-up check again, a fresh health window."""
        self._suspect.clear()
        self._outcomes.clear()   # the health window judges this connection's replies only
        self.checked = self.cfg.check_replies == 0
        self._check = {}
        self.check_s = None

    def lost(self, now: float) -> None:
        """A reply that never came (timed out, or cut by garbage)."""
        self._c.timeouts += 1
        self._outcomes.append((now, False))

    def accept(self, name: str, m: Measurement, now: float) -> None:
        """Judge a reply of joint ``name``; keep it as the joint's position if plausible."""
        if not self.checked:
            self._check_reply(name, m, now)
            return
        if self._plausible(name, m):
            self._suspect.pop(name, None)
        else:
            # A reply forged by line noise shows as a move the servo cannot have made.
            # Believe a jump (servo pushed, board restarted) only when check_replies
            # replies in a row agree on it.
            chain = self._suspect.setdefault(name, [])
            if chain and not self._consistent(name, chain[-1], m):
                chain.clear()
            chain.append(m)
            if len(chain) < max(1, self.cfg.check_replies):
                self._c.implausible_replies += 1
                self._outcomes.append((now, False))
                return
            self._suspect.pop(name, None)
            self._c.jumps_confirmed += 1
            self.tracker.forget(name)
        self._c.replies += 1
        self._outcomes.append((now, True))
        self.measured[name] = m

    def _consistent(self, name: str, a: Measurement, b: Measurement) -> bool:
        """True if a servo at full speed can get from report a to report b (plus tolerances),
        wherever in their sampling intervals the board read them."""
        first, second = (a, b) if a.t_sample <= b.t_sample else (b, a)
        span = max(0.0, second.t_latest - first.t_sample)
        reach = self._max_speed(name) * (1.0 + self.cfg.speed_tolerance) * span
        return abs(b.angle_deg - a.angle_deg) <= reach + self.cfg.reply_tolerance_deg

    def _check_reply(self, name: str, m: Measurement, now: float) -> None:
        """Start-up check: collect replies that agree with each other and with where the
        joint was last seen; once every joint has check_replies of them, allow frames."""
        self._c.check_replies += 1
        chain = self._check.setdefault(name, [])
        last = self.measured.get(name)
        prev = chain[-1] if chain else last
        if prev is not None and not self._consistent(name, prev, m):
            self._c.implausible_replies += 1
            self._outcomes.append((now, False))
            chain.clear()
            if last is not None and not self._consistent(name, last, m):
                return   # not even a first reply of a new chain: it contradicts the last report
        chain.append(m)
        self._outcomes.append((now, True))
        need = self.cfg.check_replies
        if any(len(self._check.get(n, ())) < need for n in self.joint_names):
            return
        tol = self.cfg.reply_tolerance_deg
        for n in self.joint_names:
            c = self._check[n][-need:]
            # One forged reply among them may still fit a moving servo: a still servo's
            # replies agree within the tolerance (the median then is the true one).
            mid = sorted(c, key=lambda x: x.angle_deg)[len(c) // 2]
            still = all(abs(x.angle_deg - mid.angle_deg) <= tol for x in c)
            self.measured[n] = mid if still else c[-1]
            # A servo seen still over the check stays there until a frame moves it.
            if still:
                self.tracker.hold(n, c[0].t_sample, c[-1].angle_deg)
            else:
                self.tracker.commanded[n] = deque(maxlen=8)
        self.checked = True
        self._check = {}
        self._c.checks_passed += 1
        self.check_s = None if self.opened_at is None else now - self.opened_at

    def _plausible(self, name: str, m: Measurement) -> bool:
        """True if report m fits what the joint was commanded since its previous report:
        not faster than the commanded speed, not beyond the targets, near a trusted plan."""
        prev = self.measured.get(name)
        if prev is None:
            return True
        tol = self.cfg.reply_tolerance_deg
        in_effect: tuple[float, float] | None = None
        later: list[tuple[float, float]] = []
        for t_act, target, speed in self.tracker.commanded.get(name, ()):
            if t_act <= prev.t_sample:
                in_effect = (target, speed)
            elif t_act <= m.t_sample:
                later.append((target, speed))
        if in_effect is None:   # nothing known about the move at prev: anywhere the servo could reach
            in_effect = (math.inf if m.angle_deg >= prev.angle_deg else -math.inf, self._max_speed(name))
        moves = [in_effect, *later]
        speed = max(v for _, v in moves)
        # The longest the servo can have moved between the two reads: from the earliest
        # the previous one can have been to the latest this one can have been.
        reach = speed * (1.0 + self.cfg.speed_tolerance) * max(0.0, m.t_latest - prev.t_sample)
        lo = max(prev.angle_deg - reach, min(prev.angle_deg, *(t for t, _ in moves))) - tol
        hi = min(prev.angle_deg + reach, max(prev.angle_deg, *(t for t, _ in moves))) + tol
        if not lo <= m.angle_deg <= hi:
            return False
        # Near the plan somewhere in the sampling interval. A board that answers late by
        # L = t_latest - t_sample also took the frames late, by as much: its servo may then
        # trail the plan by L, so the plan counts from t_sample - L (the plan is monotonic
        # along a move, so the interval's ends bound it).
        late = m.t_latest - m.t_sample
        ends = [p for p in (self.tracker.predicted_deg(name, m.t_sample - late),
                            self.tracker.predicted_deg(name, m.t_latest)) if p is not None]
        if not ends:
            return True
        off = max(0.0, min(ends) - m.angle_deg, m.angle_deg - max(ends))
        return off <= TRUST_PLAN_DEG + tol

    # ---- what the node and /diagnostics read ---------------------------------------------
    def positions_rad(self, now: float) -> list[float] | None:
        """Positions (rad) at clock time ``now`` in joint order, each joint's last report
        moved on by its move plan to ``now`` (MoveTracker.estimate_deg), or None unless
        every joint has a fresh report."""
        out = []
        for name in self.joint_names:
            m = self.measured.get(name)
            if m is None or now - m.t > self.cfg.stale_after_s:
                return None
            out.append(math.radians(self.tracker.estimate_deg(name, m, now)))
        return out

    def oldest_report_t(self) -> float | None:
        """Time of the least recent position report across the joints (None until all reported)."""
        if len(self.measured) < len(self.joint_names):
            return None
        return min(m.t for m in self.measured.values())

    def newest_report_t(self) -> float | None:
        """Time of the most recent position report across the joints (None before any)."""
        return max((m.t for m in self.measured.values()), default=None)

    def bad_reply_share(self, now: float) -> tuple[float, int, int]:
        """(share, bad, total) of the replies due in the last health_window_s that were lost
        (timed out, cut) or discarded as implausible."""
        while self._outcomes and self._outcomes[0][0] < now - self.cfg.health_window_s:
            self._outcomes.popleft()
        total = len(self._outcomes)
        bad = sum(1 for _, ok in self._outcomes if not ok)
        return (bad / total if total else 0.0), bad, total

    def check_state(self) -> str:
        """Why position frames are held back after a (re)connect ('' once the check passed)."""
        if self.checked:
            return ''
        need = self.cfg.check_replies
        waiting = [n for n in self.joint_names if len(self._check.get(n, ())) < need]
        return (f'no position frame until every joint answers plausibly ({need} consistent replies'
                f' each); waiting for {contract.quote_names(waiting)}')


class CheckSettings(Protocol):
    """The reply-check settings ReplyChecker reads (SC16AConfig has them; read live)."""

    check_replies: int
    reply_tolerance_deg: float
    speed_tolerance: float
    stale_after_s: float
    health_window_s: float
