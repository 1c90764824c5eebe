"""The servo driver's core (no rclpy): targets in, SC16A bytes out, position reports back.

One ``service(now)`` call does all serial work: reconnect with backoff, read and decode
replies, expire unanswered requests, then use the free line for the newest target (never a
backlog: a target waits for the line and a newer one replaces it) or else for a position
request. The node calls it from a timer and after each target.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import dataclass
from typing import Callable, Sequence

from snake_msgs_py import contract
from snake_msgs_py.errors import ContractError

from snake_servo_driver import protocol, sync
from snake_servo_driver.calibration import Calibration
from snake_servo_driver.errors import CalibrationError, LinkError, SafetyError
from snake_servo_driver.link import Backoff, SerialLink

# Diagnostic levels (DiagnosticStatus values, as ints so the core needs no ROS).
OK, WARN, ERROR, STALE = 0, 1, 2, 3

# Paper eq. 12: the linkage's toggle position; limits may only be tighter.
MAX_LIMIT_DEG = math.degrees(contract.JOINT_LIMIT_RAD)
SYNC_MODES = ('synchronised', 'paper')
# Reports further than this from the previous plan mean the servo is not following it
# (blocked, restarted, other hardware): plan the next move from the report instead.
TRUST_PLAN_DEG = 2.0


@dataclass
class DriverConfig:
    """Everything the core needs to know, in the units its names carry."""

    port: str
    joint_names: tuple[str, ...]
    channels: tuple[int, ...]
    calibration: Calibration
    baudrate: int = 9600
    limit_deg: float = MAX_LIMIT_DEG
    poll_rate_hz: float = 30.0          # full rounds (every joint) per second
    sync_mode: str = 'synchronised'
    max_stretch: float = 0.03
    max_filler_bytes: int = sync.DEFAULT_FILLER_BYTES   # position-request bytes allowed between frames
    reply_timeout_s: float = 0.05       # beyond the reply's own wire time
    stale_after_s: float = 0.5
    target_max_age_s: float = 1.0       # a target older than this is never sent
    reconnect_min_s: float = 0.2
    reconnect_max_s: float = 2.0

    def check(self) -> None:
        """SafetyError naming the first bad setting."""
        if len(self.channels) != len(self.joint_names):
            raise SafetyError(f'{len(self.channels)} channels for {len(self.joint_names)} joints; expected one per joint')
        for name, ch in zip(self.joint_names, self.channels):
            if not protocol.CHANNEL_MIN <= ch <= protocol.CHANNEL_MAX:
                raise SafetyError(f'{name} channel {ch} is outside {protocol.CHANNEL_MIN}–{protocol.CHANNEL_MAX}')
        if len(set(self.channels)) != len(self.channels):
            raise SafetyError(f'channels {list(self.channels)} repeat a channel; expected one servo per joint')
        check_limit_deg(self.limit_deg)
        for name in self.joint_names:
            lo, hi = self.calibration[name].angle_range_deg
            if -self.limit_deg < lo - 1e-9 or self.limit_deg > hi + 1e-9:
                raise SafetyError(f'{name}: limit ±{self.limit_deg}° is outside its calibrated range {lo}…{hi}°')
        if self.sync_mode not in SYNC_MODES:
            raise SafetyError(f'sync_mode {self.sync_mode!r}; expected one of {SYNC_MODES}')


def check_limit_deg(limit_deg: float) -> float:
    """The limit if it is within (0, 45]° (paper eq. 12); SafetyError otherwise."""
    if not (math.isfinite(limit_deg) and 0.0 < limit_deg <= MAX_LIMIT_DEG + 1e-9):
        raise SafetyError(f'joint limit {limit_deg}° must be within (0, {MAX_LIMIT_DEG:g}]° (paper eq. 12)')
    return limit_deg


@dataclass
class Measurement:
    """Latest accepted position report of one joint."""

    value: int
    angle_deg: float
    t: float


@dataclass
class Counters:
    """Monotonic counters reported on /diagnostics."""

    frames_sent: int = 0
    bytes_sent: int = 0
    moves_sent: int = 0
    requests_sent: int = 0
    replies: int = 0
    timeouts: int = 0
    resyncs: int = 0
    garbage_bytes: int = 0
    invalid_replies: int = 0
    unexpected_replies: int = 0
    implausible_replies: int = 0
    reconnects: int = 0
    link_errors: int = 0
    targets_received: int = 0
    targets_accepted: int = 0
    targets_rejected: int = 0
    targets_coalesced: int = 0
    targets_expired: int = 0
    targets_ignored_disabled: int = 0
    followups_sent: int = 0


class ServoDriverCore:
    """State machine of the driver; ``clock`` is monotonic seconds."""

    def __init__(self, config: DriverConfig, clock: Callable[[], float],
                 link_factory: Callable[[str, int], SerialLink] | None = None) -> None:
        config.check()
        self.config = config
        self.clock = clock
        self._link_factory = link_factory or (lambda port, baud: SerialLink(port, baud, clock))
        self.link = self._link_factory(config.port, config.baudrate)
        self.byte_s = protocol.byte_time_s(config.baudrate)
        self.backoff = Backoff(config.reconnect_min_s, config.reconnect_max_s)
        self.decoder = protocol.ReplyDecoder()
        self.counters = Counters()
        self.enabled = True
        self.ever_connected = False
        self.link_state = 'not opened yet'
        self.pending: tuple[contract.JointCommand, float] | None = None
        self.last_target_deg: dict[str, float] = {}
        self.last_target_t: float | None = None
        self.last_plan: sync.MovePlan | None = None
        self._plan_t0 = 0.0
        self._last_frames: dict[str, sync.PlannedFrame] = {}
        self.last_reject: str = ''
        self.last_reject_t: float | None = None
        self.measured: dict[str, Measurement] = {}
        self._suspect: dict[str, int] = {}
        self._outstanding: deque[tuple[int, float]] = deque()
        self._poll_cycle = itertools.cycle(config.channels)
        self._next_poll_at = float('-inf')
        self._written: list[bytes] = []
        self._followups: deque[tuple[float, bytes]] = deque()   # (clock time to write, frame)
        self.followup_late_s = 0.0
        self.followup_late_max_s = 0.0
        self._by_channel = dict(zip(config.channels, config.joint_names))

    # ---- targets -------------------------------------------------------------------------
    def submit_target(self, names: Sequence[str], positions_rad: Sequence[float],
                      velocities_rad_s: Sequence[float], now: float) -> str:
        """Queue a target (newest wins); returns '' if accepted, else the rejection reason."""
        self.counters.targets_received += 1
        if not self.enabled:
            self.counters.targets_ignored_disabled += 1
            return 'servo output disabled (servo/enable false): target ignored'
        try:
            cmd = contract.validate_joint_vector(
                names, positions_rad, velocities_rad_s, self.config.joint_names,
                limit_rad=math.radians(self.config.limit_deg))
            for name, pos in zip(cmd.names, cmd.positions):
                self.config.calibration[name].position_value(math.degrees(pos))
        except (ContractError, CalibrationError) as err:
            self.counters.targets_rejected += 1
            self.last_reject = f'target rejected: {err}'
            self.last_reject_t = now
            return self.last_reject
        if self.pending is not None:
            self.counters.targets_coalesced += 1
        self.pending = (cmd, now)
        self.counters.targets_accepted += 1
        return ''

    def set_enabled(self, enabled: bool) -> None:
        """Enable output; disabling is an emergency stop and forgets any queued target."""
        self.enabled = bool(enabled)
        if not self.enabled:
            self.pending = None
            self._followups.clear()

    def check_limit_change(self, limit_deg: float) -> None:
        """SafetyError if ``limit_deg`` is out of range or would loosen the current limit."""
        check_limit_deg(limit_deg)
        if limit_deg > self.config.limit_deg + 1e-12:
            raise SafetyError(f'joint limit {limit_deg}° would loosen the current ±{self.config.limit_deg}°;'
                              ' limits can only be tightened at run time')

    def set_limit_deg(self, limit_deg: float) -> None:
        """Tighten the joint limit (deg); SafetyError if it would loosen it or is out of range."""
        self.check_limit_change(limit_deg)
        self.config.limit_deg = limit_deg

    # ---- serial service ------------------------------------------------------------------
    def service(self, now: float | None = None) -> None:
        """Do all serial work that is due now (never blocks on the line)."""
        now = self.clock() if now is None else now
        if not self.link.is_open:
            if not self.backoff.due(now):
                return
            try:
                self.link.open()
            except LinkError as err:
                delay = self.backoff.failed(now)
                self.link_state = f'{err}; retrying in {delay:.1f} s'
                return
            self.backoff.succeeded()
            if self.ever_connected:
                self.counters.reconnects += 1
            self.ever_connected = True
            self.link_state = 'open'
            self.decoder.reset()
            self._outstanding.clear()
            self._last_frames = {}   # the board may have restarted: plan from its reports
        try:
            self._read(now)
            self._expire(now)
            # Up to two items per call: a slow timer still keeps up with the poll rate, and
            # the line model never lets more than one request's bytes queue.
            if self._write_due(now):
                self._write_due(now)
        except LinkError as err:
            self.counters.link_errors += 1
            delay = self.backoff.failed(now)
            self.link_state = f'{err}; reopening in {delay:.1f} s'
            self._outstanding.clear()
            # A follow-up belongs to a move the board may have lost (or restarted from):
            # never send it late into a new connection.
            self._followups.clear()

    def _read(self, now: float) -> None:
        data = self.link.read()
        if not data:
            return
        d = self.decoder
        before = (d.resyncs, d.garbage_bytes, d.invalid)
        for reply in d.feed(data):
            self._accept_reply(reply, now)
        self.counters.resyncs += d.resyncs - before[0]
        self.counters.garbage_bytes += d.garbage_bytes - before[1]
        self.counters.invalid_replies += d.invalid - before[2]

    def _accept_reply(self, reply: protocol.PositionReply, now: float) -> None:
        name = self._by_channel.get(reply.channel)
        idx = next((k for k, (ch, _) in enumerate(self._outstanding) if ch == reply.channel), None)
        if name is None or idx is None:
            self.counters.unexpected_replies += 1
            return
        for _ in range(idx):   # earlier requests whose replies were lost in garbage
            self._outstanding.popleft()
            self.counters.timeouts += 1
        self._outstanding.popleft()
        cal = self.config.calibration[name]
        angle = cal.angle_deg(reply.position)
        prev = self.measured.get(name)
        if prev is not None:
            # No checksum in SC16A: a "reply" forged by line noise shows as a jump faster
            # than the servo can move; believe a jump only when the next reply confirms it.
            bound = cal.max_speed_deg_s * (now - prev.t) * 1.5 + 2.0
            if abs(angle - prev.angle_deg) > bound:
                suspect = self._suspect.get(name)
                if suspect is None or abs(cal.angle_deg(suspect) - angle) > 2.0:
                    self._suspect[name] = reply.position
                    self.counters.implausible_replies += 1
                    return
        self._suspect.pop(name, None)
        self.counters.replies += 1
        self.measured[name] = Measurement(reply.position, angle, now)

    def _expire(self, now: float) -> None:
        while self._outstanding and self._outstanding[0][1] < now:
            self._outstanding.popleft()
            self.counters.timeouts += 1

    def _write(self, data: bytes, now: float) -> float:
        done = self.link.write(data)
        self.counters.bytes_sent += len(data)
        self._written.append(bytes(data))
        return done

    def _line_free(self, now: float) -> bool:
        # At most one request's bytes may still be queued ahead: never a backlog.
        return self.link.busy_for(now) <= protocol.REQUEST_BYTES * self.byte_s + 1e-9

    def _write_due(self, now: float) -> bool:
        """Write the most urgent due item if the line is free; True if something was written."""
        if not self._line_free(now):
            return False
        if self.pending is not None:
            cmd, t_received = self.pending
            self.pending = None
            limit_rad = math.radians(self.config.limit_deg) + 1e-9
            if now - t_received > self.config.target_max_age_s:
                self.counters.targets_expired += 1
            elif any(abs(p) > limit_rad for p in cmd.positions):
                # The limit was tightened while this target waited for the line.
                self.counters.targets_rejected += 1
                self.last_reject = f'target rejected: outside the joint limit ±{self.config.limit_deg}° tightened since it arrived'
                self.last_reject_t = now
            else:
                self._send_move(cmd, now)
                return True
        if self._followups and now >= self._followups[0][0] - self.byte_s:
            due, frame = self._followups.popleft()
            self.followup_late_s = max(0.0, now - due)
            self.followup_late_max_s = max(self.followup_late_max_s, self.followup_late_s)
            self._write(frame, now)
            self.counters.frames_sent += 1
            self.counters.followups_sent += 1
            return True
        if self._followups and self._followups[0][0] - now < protocol.REQUEST_BYTES * self.byte_s:
            return False   # keep the line clear for a follow-up frame that is almost due
        if self.config.poll_rate_hz > 0 and now >= self._next_poll_at:
            interval = 1.0 / (self.config.poll_rate_hz * len(self.config.channels))
            self._next_poll_at = max(self._next_poll_at + interval, now - interval)
            if len(self._outstanding) < len(self.config.channels):
                ch = next(self._poll_cycle)
                done = self._write(protocol.encode_request(ch), now)
                self._register_requests([ch], done - protocol.REQUEST_BYTES * self.byte_s)
                return True
        return False

    def _register_requests(self, channels: Sequence[int], start: float) -> None:
        for k, ch in enumerate(channels):
            done = start + (k + 1) * protocol.REQUEST_BYTES * self.byte_s
            wait = (len(self._outstanding) + 1) * protocol.REPLY_BYTES * self.byte_s
            self._outstanding.append((ch, done + wait + self.config.reply_timeout_s))
            self.counters.requests_sent += 1

    def start_angle_deg(self, name: str, now: float) -> tuple[float | None, Callable[[float], float] | None]:
        """Best estimate of where joint ``name`` is now (deg), and, while the previous plan
        still moves it, where it will be t s later (for planning the next move).

        A report is up to a poll round old, and the next target often comes while joints
        still finish their last degrees; the previous plan says where they are. The plan is
        trusted while the reports agree with it (within TRUST_PLAN_DEG at their time).
        """
        m = self.measured.get(name)
        fresh = m is not None and now - m.t <= self.config.stale_after_s
        frame = self._last_frames.get(name)
        if frame is not None and frame.start_deg is not None:
            t = now - self._plan_t0
            if not fresh or abs(m.angle_deg - frame.angle_at(m.t - self._plan_t0)) <= TRUST_PLAN_DEG:
                moving = frame.arrival_s is not None and frame.arrival_s > t
                # Follow-ups not landed by now are dropped when the next move is sent.
                return (frame.angle_at(t),
                        (lambda dt: frame.angle_at(t + dt, switch_cutoff=t)) if moving else None)
        if fresh:
            return m.angle_deg, None
        return self.last_target_deg.get(name), None

    def goals(self, cmd: contract.JointCommand, now: float) -> list[sync.JointGoal]:
        """The move from where each joint is (start_angle_deg) to ``cmd``."""
        goals = []
        for name, ch, pos, vel in itertools.zip_longest(cmd.names, self.config.channels, cmd.positions, cmd.velocities):
            start, start_at = self.start_angle_deg(name, now)
            goals.append(sync.JointGoal(name, ch, self.config.calibration[name], math.degrees(pos), start,
                                        None if vel is None else math.degrees(vel), start_at))
        return goals

    def plan(self, cmd: contract.JointCommand, now: float) -> sync.MovePlan:
        """The frames for ``cmd`` in the configured sync mode."""
        goals = self.goals(cmd, now)
        if self.config.sync_mode == 'paper':
            return sync.plan_paper(goals, self.config.baudrate)
        return sync.plan_synchronised(goals, self.config.baudrate, self._poll_cycle, self.config.max_stretch,
                                      self.config.max_filler_bytes)

    def _send_move(self, cmd: contract.JointCommand, now: float) -> None:
        plan = self.plan(cmd, now)   # protocol.encode_position refuses speed 0 and bad positions
        done = self._write(plan.burst, now)
        start = done - len(plan.burst) * self.byte_s
        self._register_requests_at(plan, start)
        self.counters.frames_sent += (len(plan.burst) - protocol.REQUEST_BYTES * len(plan.request_channels)) // protocol.FRAME_BYTES
        self.counters.moves_sent += 1
        # A new move replaces the old one's follow-ups (its frames supersede them).
        self._followups = deque((start + t, frame) for t, frame in plan.followups)
        self.last_plan = plan
        self._plan_t0 = start
        self._last_frames = {f.name: f for f in plan.frames}
        self.last_target_deg = {n: math.degrees(p) for n, p in zip(cmd.names, cmd.positions)}
        self.last_target_t = now

    def _register_requests_at(self, plan: sync.MovePlan, start: float) -> None:
        # Filler requests sit between frames; their replies are due after their own bytes.
        pos = 0
        burst = plan.burst
        while pos < len(burst):
            if burst[pos] == protocol.REQUEST_MARKER:
                self._register_requests([burst[pos + 1] & protocol.DATA_MASK], start + pos * self.byte_s)
                pos += protocol.REQUEST_BYTES
            else:
                pos += protocol.FRAME_BYTES

    # ---- outputs -------------------------------------------------------------------------
    def take_written(self) -> list[bytes]:
        """The byte chunks written since the last call (for servo_commands)."""
        out, self._written = self._written, []
        return out

    def positions_rad(self, now: float) -> list[float] | None:
        """Measured positions (rad) in joint order, or None unless every joint has a fresh report."""
        out = []
        for name in self.config.joint_names:
            m = self.measured.get(name)
            if m is None or now - m.t > self.config.stale_after_s:
                return None
            out.append(math.radians(m.angle_deg))
        return out

    def oldest_report_t(self) -> float | None:
        """Time of the least recent position report across the joints (None until all reported)."""
        if len(self.measured) < len(self.config.joint_names):
            return None
        return min(m.t for m in self.measured.values())

    def newest_report_t(self) -> float | None:
        """Time of the most recent position report across the joints (None before any)."""
        if not self.measured:
            return None
        return max(m.t for m in self.measured.values())

    def status(self, now: float) -> tuple[int, str]:
        """Overall diagnostic level and message."""
        if not self.link.is_open:
            return ERROR, f'port {self.config.port}: {self.link_state}'
        ages = [now - m.t for m in self.measured.values()]
        if len(self.measured) < len(self.config.joint_names) or max(ages, default=math.inf) > self.config.stale_after_s:
            if self.config.poll_rate_hz > 0:
                return STALE, f'no fresh position reply from every joint within {self.config.stale_after_s} s'
        if not self.enabled:
            return WARN, 'disabled (emergency stop): no position frame is written'
        if self.last_reject_t is not None and now - self.last_reject_t < 2.0:
            return WARN, self.last_reject
        return OK, 'running'

    def values(self, now: float) -> dict[str, object]:
        """Counters, rates since the previous call, target age, tracking errors and the last plan."""
        c = self.counters
        snap = (now, c.moves_sent, c.replies)
        prev = getattr(self, '_rate_snap', None)
        self._rate_snap = snap
        values: dict[str, object] = {'port': self.config.port, 'baudrate': self.config.baudrate,
                                     'link': self.link_state, 'enabled': self.enabled,
                                     'sync_mode': self.config.sync_mode,
                                     'limit_deg': self.config.limit_deg}
        values.update(vars(c))
        if prev is not None and now > prev[0]:
            dt = now - prev[0]
            values['achieved_command_rate_hz'] = (c.moves_sent - prev[1]) / dt
            values['achieved_poll_rate_hz'] = (c.replies - prev[2]) / dt / len(self.config.joint_names)
        values['poll_rate_target_hz'] = self.config.poll_rate_hz
        values['followup_late_ms'] = self.followup_late_s * 1e3
        values['followup_late_max_ms'] = self.followup_late_max_s * 1e3
        values['last_target_age_s'] = '' if self.last_target_t is None else now - self.last_target_t
        values['last_reject'] = self.last_reject
        for name in self.config.joint_names:
            m = self.measured.get(name)
            target = self.last_target_deg.get(name)
            values[f'{name}.position_deg'] = '' if m is None else m.angle_deg
            values[f'{name}.tracking_error_deg'] = '' if m is None or target is None else target - m.angle_deg
        p = self.last_plan
        if p is not None:
            values['plan.mode'] = p.mode
            values['plan.ideal_move_s'] = p.ideal_s
            values['plan.move_s'] = '' if p.move_s is None else p.move_s
            values['plan.spread_ms'] = '' if p.spread_s is None else p.spread_s * 1e3
            values['plan.burst_bytes'] = len(p.burst)
            for f in p.frames:
                values[f'plan.{f.name}.speed_value'] = f.speed
                values[f'plan.{f.name}.offset_ms'] = f.start_s * 1e3
                if f.final_speed is not None:
                    values[f'plan.{f.name}.final_speed_value'] = f.final_speed
                    values[f'plan.{f.name}.switch_ms'] = f.switch_s * 1e3
        return values

    def close(self) -> None:
        """Close the port."""
        self.link.close()
