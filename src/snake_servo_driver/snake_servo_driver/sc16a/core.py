"""The SC16A core of the servo driver (no rclpy): targets in, board bytes out, position reports back.

One ``service(now)`` call does all serial work: reconnect with backoff, read and decode
replies, expire unanswered requests, then use the free line for the newest target (never a
backlog: a target waits for the line and a newer one replaces it), a follow-up frame that is
due, or else a position request. The node calls it when reply bytes arrive (its reader
thread), after each target, and when next_due_s says work is due.

The parts: the board (board.SC16ABoard) turns moves into bytes and bytes into replies;
common.targets.TargetQueue holds limits, e-stop and the newest target; replies.ReplyChecker
judges replies (start-up check, plausibility, health); tracking.MoveTracker estimates where
the joints are from the plans sent; report.py builds /diagnostics. This module schedules the
line: polling, writes and follow-up frames, and says when it next has work (next_due_s).
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from typing import Callable

from snake_msgs_py import contract

from snake_servo_driver.common import wire
from snake_servo_driver.common.counters import Counters
from snake_servo_driver.common.interface import CoreBase, JointSample, Written
from snake_servo_driver.common.reconnect import Reconnect
from snake_servo_driver.common.targets import TargetQueue
from snake_servo_driver.errors import LinkError
from snake_servo_driver.sc16a import protocol, report
from snake_servo_driver.sc16a.board import Board, MoveGoal, SC16ABoard
from snake_servo_driver.sc16a.config import SC16AConfig
from snake_servo_driver.sc16a.link import SerialLink
from snake_servo_driver.sc16a.plan_types import MovePlan
from snake_servo_driver.sc16a.replies import ReplyChecker
from snake_servo_driver.sc16a.tracking import Measurement, MoveTracker

# Poll rate (rounds/s) of the start-up check when regular polling is off (core use only).
CHECK_POLL_HZ = 30.0


class SC16ACore(CoreBase):
    """State machine of the driver; ``clock`` is monotonic seconds."""

    def __init__(self, config: SC16AConfig, clock: Callable[[], float],
                 link_factory: Callable[[str, int], SerialLink] | None = None,
                 board: Board | None = None) -> None:
        self.board: Board = board or SC16ABoard(config.joint_names, config.channels, config.calibration,
                                                config.baudrate)
        config.check(self.board)
        self.config = config
        self.clock = clock
        self._link_factory = link_factory or (lambda port, baud: SerialLink(port, baud, clock))
        self.link = self._link_factory(config.port, config.baudrate)
        self.byte_s = wire.byte_time_s(config.baudrate)
        self.reconnect = Reconnect(config.reconnect_min_s, config.reconnect_max_s)
        self.counters = Counters()
        self.targets = TargetQueue(config.joint_names, config.limit_deg, self.board.check_target, self.counters)
        self.tracker = MoveTracker()
        self.replies = ReplyChecker(config.joint_names, config, self.tracker, self.board.max_speed_deg_s,
                                    self.counters)
        self.rates = report.Rates()
        self.device = ''                          # what the port resolved to at the last open
        # (channel, reply deadline, when the board reads the position: the request's end)
        self._outstanding: deque[tuple[int, float, float]] = deque()
        self._poll_cycle = itertools.cycle(config.channels)
        self._next_poll_at = float('-inf')
        self._written: list[bytes] = []
        self._followups: deque[tuple[float, bytes]] = deque()   # (clock time to write, frame)
        self.followup_late_s = 0.0
        self.followup_late_max_s = 0.0
        self._by_channel = dict(zip(config.channels, config.joint_names))

    # ---- the parts' state, as the node and tests read it ---------------------------------
    @property
    def checked(self) -> bool:
        """True once the start-up check of this connection passed."""
        return self.replies.checked

    @property
    def check_s(self) -> float | None:
        """How long the last start-up check took (s)."""
        return self.replies.check_s

    @property
    def measured(self) -> dict[str, Measurement]:
        """The latest plausible report per joint."""
        return self.replies.measured

    @property
    def last_reject(self) -> str:
        """The latest target rejection reason (capped)."""
        return self.targets.last_reject

    # ---- targets -------------------------------------------------------------------------
    def set_enabled(self, enabled: bool) -> None:
        """Enable output; disabling is an emergency stop and forgets any queued target."""
        self.targets.set_enabled(enabled)
        if not self.targets.enabled:
            self._followups.clear()

    def set_limit_deg(self, limit_deg: float) -> None:
        """Tighten the joint limit (deg); SafetyError if it would loosen it or is out of range."""
        self.targets.set_limit_deg(limit_deg)
        self.config.limit_deg = limit_deg

    def set_port(self, port: str) -> None:
        """Switch to another device path: close the current one; the next service() opens
        ``port`` and runs the start-up check again before any position frame."""
        self.link.close()
        self._forget_line()
        self.config.port = port
        self.link = self._link_factory(port, self.config.baudrate)
        self.reconnect.restart()

    def _forget_line(self) -> None:
        # Whatever was in flight belonged to the old connection (or another device).
        self.board.reset()
        self._outstanding.clear()
        self._followups.clear()
        self.tracker.reset()
        self.replies.restart()

    # ---- serial service ------------------------------------------------------------------
    def service(self, now: float | None = None) -> None:
        """Do all serial work that is due now (never blocks on the line)."""
        now = self.clock() if now is None else now
        if not self.link.is_open:
            if not self.reconnect.try_open(self.link.open, now, self.counters):
                return
            self.device = getattr(self.link, 'device', '') or self.config.port
            self.reconnect.opened(self.device, self.config.port)
            # The board may have restarted, or another device took the path: plan from its
            # reports, and write no position frame until every joint has answered plausibly.
            self._forget_line()
            self.replies.opened_at = now
        try:
            # A waiting target goes out before any reply work (its frames leave
            # sooner); its plan uses the reports read so far.
            first = self.targets.pending is not None and self.replies.checked and self._write_due(now)
            self._read(now)
            self._expire(now)
            # Up to two items per call: a slow timer still keeps up with the poll rate, and
            # the line model never lets more than one request's bytes queue (a target's
            # burst: one poll round's).
            if first or self._write_due(now):
                self._write_due(now)
        except LinkError as err:
            self.reconnect.lost(err, now, self.counters)
            self._outstanding.clear()
            # A follow-up belongs to a move the board may have lost (or restarted from):
            # never send it late into a new connection.
            self._followups.clear()

    def fileno(self) -> int | None:
        """The open port's descriptor, for the node's reader thread (None while closed)."""
        fileno = getattr(self.link, 'fileno', None)   # test links without a descriptor: None
        return fileno() if fileno is not None and self.link.is_open else None

    def next_due_s(self, now: float) -> float | None:
        """When (clock s) service() next has work if no reply byte and no target arrives:
        the reopen attempt, a reply's deadline, a follow-up frame, the next poll round, or a
        waiting target's line; each no sooner than the line lets it out. None: nothing due."""
        if not self.link.is_open:
            return self.reconnect.backoff.next_at
        busy_s = self.link.busy_for(now)
        request_s = self.board.request_bytes * self.byte_s
        free_at = now + max(0.0, busy_s - request_s)   # when _line_free holds
        dues = []
        if self._outstanding:
            dues.append(self._outstanding[0][1])
        if self._followups:
            dues.append(max(self._followups[0][0] - self.byte_s, free_at))
        if self.targets.pending is not None and self.replies.checked:
            round_s = len(self.config.channels) * request_s
            dues.append(now + max(0.0, busy_s - round_s))
        rate_hz = self.config.poll_rate_hz if self.replies.checked else max(self.config.poll_rate_hz, CHECK_POLL_HZ)
        waiting = {ch for ch, _, _ in self._outstanding}
        if rate_hz > 0 and any(ch not in waiting for ch in self.config.channels):
            dues.append(max(min(self._next_poll_at, now + 1.0 / rate_hz), free_at))
        return min(dues) if dues else None

    def read_from_s(self, now: float) -> float:
        """When (clock s) to wait on the port again: once every awaited reply (a poll round's)
        can have arrived whole; ``now`` if none is awaited (stray bytes are read at once). So a
        round costs one read, not one per reply or byte; each reply's time bound still comes
        from its place in what was read (_read). The first reply's deadline wakes the node too."""
        if self._outstanding:   # a deadline is the expected arrival plus reply_timeout_s
            return self._outstanding[-1][1] - self.config.reply_timeout_s
        partial = self.board.partial_bytes
        if partial:
            return now + max(0, self.board.reply_bytes - partial) * self.byte_s
        return now

    def _read(self, now: float) -> None:
        data = self.link.read()
        if not data:
            return
        before = self.board.errors()
        replies = self.board.replies(data)
        reply_s = self.board.reply_bytes * self.byte_s
        late_s = self._lateness_s(replies[-1].channel, now) if replies else 0.0
        for k, reply in enumerate(replies):
            # Read together, the replies came back to back: the board read the servo of
            # this one no later than its own and the later ones' wire time before ``now``.
            t_latest = now - (len(replies) - k) * reply_s
            self._accept_reply(reply.channel, reply.value, reply.angle_deg, now, t_latest, late_s)
        after = self.board.errors()
        self.counters.resyncs += after[0] - before[0]
        self.counters.garbage_bytes += after[1] - before[1]
        self.counters.invalid_replies += after[2] - before[2]

    def _lateness_s(self, channel: int, now: float) -> float:
        """How much later than the line allows the replies read at ``now`` came (s, ≥ 0).

        A round's replies are read once, when the last awaited one can have arrived even
        with every reply queued behind the others (the expected arrival in its deadline,
        which errs late), so on time ``now`` is about that expected arrival; a board (or a
        simulator on a busy machine) that read the requests late answers late by as much,
        and ``now`` then comes that much after it."""
        expected = next((deadline for ch, deadline, _ in self._outstanding if ch == channel), None)
        if expected is None:
            return 0.0
        return max(0.0, now - (expected - self.config.reply_timeout_s))

    def _accept_reply(self, channel: int, value: int, angle_deg: float, now: float,
                      t_latest: float, late_s: float = 0.0) -> None:
        name = self._by_channel.get(channel)
        idx = next((k for k, item in enumerate(self._outstanding) if item[0] == channel), None)
        if name is None or idx is None:
            self.counters.unexpected_replies += 1
            return
        for _ in range(idx):   # earlier requests whose replies were lost in garbage
            self._outstanding.popleft()
            self.replies.lost(now)
        _, _, t_sample = self._outstanding.popleft()
        # The board read the servo when the request was in, later by as much as the replies
        # came late (_lateness_s): the estimates of joint_states count from then.
        t_read = min(t_latest, t_sample + late_s)
        self.replies.accept(name, Measurement(value, angle_deg, now, t_sample, t_latest, t_read), now)

    def _expire(self, now: float) -> None:
        while self._outstanding and self._outstanding[0][1] < now:
            self._outstanding.popleft()
            self.replies.lost(now)

    def _write(self, data: bytes) -> float:
        before = self.clock()
        done = self.link.write(data)
        self._written.append(Written(data, before, self.clock()))
        self.counters.bytes_sent += len(data)
        return done

    def _line_free(self, now: float) -> bool:
        # At most one request's bytes may still be queued ahead: never a backlog.
        return self.link.busy_for(now) <= self.board.request_bytes * self.byte_s + 1e-9

    def _write_due(self, now: float) -> bool:
        """Write the most urgent due item if the line is free; True if something was written."""
        busy_s = self.link.busy_for(now)
        # A target goes out behind at most one poll round still on the wire: its frames then
        # leave the moment the line frees, instead of at a later service call. Never
        # behind more: no backlog.
        if busy_s > len(self.config.channels) * self.board.request_bytes * self.byte_s + 1e-9:
            return False
        if not self.replies.checked:
            self.targets.expire(now, self.config.target_max_age_s)
        elif self.targets.pending is not None:
            cmd = self.targets.take(now, self.config.target_max_age_s)
            if cmd is not None:
                self._send_move(cmd, now + busy_s)   # planned from when its first byte leaves
                return True
        if not self._line_free(now):
            return False
        if self._followups and now >= self._followups[0][0] - self.byte_s:
            due, frame = self._followups.popleft()
            self.followup_late_s = max(0.0, now - due)
            self.followup_late_max_s = max(self.followup_late_max_s, self.followup_late_s)
            done = self._write(frame)
            self._note_frames(frame, done - len(frame) * self.byte_s)
            self.counters.frames_sent += 1
            self.counters.followups_sent += 1
            return True
        # A poll round (a request for every joint not still awaited) is one write burst, so
        # servo_commands carries one message per round, not one per request.
        waiting = {ch for ch, _, _ in self._outstanding}
        round_ = [ch for ch in self.config.channels if ch not in waiting]
        round_s = len(round_) * self.board.request_bytes * self.byte_s
        if self._followups and self._followups[0][0] - now < round_s:
            return False   # keep the line clear for a follow-up frame that is almost due
        rate_hz = self.config.poll_rate_hz if self.replies.checked else max(self.config.poll_rate_hz, CHECK_POLL_HZ)
        if rate_hz > 0:
            # A rate raised at run time takes effect at once: no round further than one
            # interval at the current rate away (a tiny rate set before pushed it far ahead).
            self._next_poll_at = min(self._next_poll_at, now + 1.0 / rate_hz)
        if rate_hz > 0 and now >= self._next_poll_at and round_:
            interval = 1.0 / rate_hz
            self._next_poll_at = max(self._next_poll_at + interval, now - interval)
            data = b''.join(self.board.request(ch) for ch in round_)
            start = self._write(data) - len(data) * self.byte_s
            for k, ch in enumerate(round_, 1):
                self._register_request(ch, start + k * self.board.request_bytes * self.byte_s)
            return True
        return False

    def _register_request(self, channel: int, done: float) -> None:
        """A request for ``channel`` whose last byte leaves at clock time ``done``."""
        wait = (len(self._outstanding) + 1) * self.board.reply_bytes * self.byte_s
        self._outstanding.append((channel, done + wait + self.config.reply_timeout_s, done))
        self.counters.requests_sent += 1

    # ---- moves ---------------------------------------------------------------------------
    def start_angle_deg(self, name: str, now: float) -> tuple[float | None, Callable[[float], float] | None]:
        """Best estimate of where joint ``name`` is now (deg), and where it will be t s later
        while the previous plan still moves it (tracking.MoveTracker.start_angle_deg)."""
        return self.tracker.start_angle_deg(name, now, self.replies.measured.get(name), self.config.stale_after_s)

    def plan(self, cmd: contract.JointCommand, now: float) -> MovePlan:
        """The board's bytes for ``cmd`` in the configured sync mode, from where each joint is."""
        goals = []
        for name, pos, vel in itertools.zip_longest(cmd.names, cmd.positions, cmd.velocities):
            start, start_at = self.start_angle_deg(name, now)
            goals.append(MoveGoal(name, math.degrees(pos), start, None if vel is None else math.degrees(vel),
                                  start_at))
        return self.board.plan(goals, self.config.sync_mode, self._poll_cycle, self.config.max_stretch,
                               self.config.max_filler_bytes)

    def _send_move(self, cmd: contract.JointCommand, now: float) -> None:
        plan = self.plan(cmd, now)   # the board's encoder refuses bad speeds and positions
        done = self._write(plan.burst)
        start = done - len(plan.burst) * self.byte_s
        # Filler requests sit between frames; their replies are due after their own bytes.
        n_requests = 0
        for pos, ch in self.board.requests_in(plan.burst):
            self._register_request(ch, start + (pos + self.board.request_bytes) * self.byte_s)
            n_requests += 1
        self.counters.frames_sent += (len(plan.burst) - self.board.request_bytes * n_requests) // protocol.FRAME_BYTES
        self.counters.moves_sent += 1
        # A new move replaces the old one's follow-ups (its frames supersede them).
        self._followups = deque((start + t, frame) for t, frame in plan.followups)
        self.tracker.moved(plan, start, {n: math.degrees(p) for n, p in zip(cmd.names, cmd.positions)}, now)
        self._note_frames(plan.burst, start)

    def _note_frames(self, data: bytes, start: float) -> None:
        """Remember each position frame in ``data`` (written from clock time ``start``): when
        it acts, its target and speed, for judging the replies that follow."""
        for f in self.board.frames_in(data):
            name = self._by_channel.get(f.channel)
            if name is not None:
                self.tracker.note_frame(name, start + f.end * self.byte_s, f.target_deg, f.speed_deg_s)

    # ---- outputs -------------------------------------------------------------------------
    def positions_rad(self, now: float) -> list[float] | None:
        """Positions (rad) at ``now`` in joint order (reports moved on by their plans), or None
        unless every joint has a fresh report."""
        return self.replies.positions_rad(now)

    def oldest_report_t(self) -> float | None:
        """Time of the least recent position report across the joints (None until all reported)."""
        return self.replies.oldest_report_t()

    def newest_report_t(self) -> float | None:
        """Time of the most recent position report across the joints (None before any)."""
        return self.replies.newest_report_t()

    def bad_reply_share(self, now: float) -> tuple[float, int, int]:
        """(share, bad, total) of the replies due in the health window that were lost or discarded."""
        return self.replies.bad_reply_share(now)

    def check_state(self) -> str:
        """Why position frames are held back after a (re)connect ('' once the check passed)."""
        return self.replies.check_state()

    def status(self, now: float) -> tuple[int, str]:
        """Overall diagnostic level (DiagnosticStatus int) and message."""
        return report.status(self, now)

    def values(self, now: float) -> dict[str, object]:
        """Counters, rates, target age, tracking errors and the last plan (report.values)."""
        return report.values(self, now)

    def close(self) -> None:
        """Close the port."""
        self.link.close()

    # ---- core.ServoCore, as the node uses it ---------------------------------------------
    @property
    def task_name(self) -> str:
        """The /diagnostics task name (the board's)."""
        return self.board.name

    @property
    def is_open(self) -> bool:
        """True while the port is open."""
        return self.link.is_open

    def sample(self, now: float) -> JointSample | None:
        """Measured positions once per poll round: once every joint has reported again since
        the last sample. A sample after each reply would move one joint at a time, a
        staircase the kinematics' directional-friction model turns into false travel."""
        oldest = self.oldest_report_t()
        if oldest is None or oldest <= self._last_sample_t:
            return None
        positions = self.positions_rad(now)
        newest = self.newest_report_t()
        if positions is None or newest is None:
            return None
        self._last_sample_t = newest
        # Stamped at ``now``, as before the interface: a round's replies span up to a round.
        return JointSample(now, tuple(positions))

    def reboot(self) -> tuple[bool, str]:
        """The SC16A has no reboot command: nothing is written."""
        return False, 'the SC16A board has no reboot command; power-cycle it'

    _last_sample_t = float('-inf')
