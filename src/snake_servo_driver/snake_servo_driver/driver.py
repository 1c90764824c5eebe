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
# A rejected target's reason is reported on /diagnostics for this long (s), then dropped.
REJECT_REPORT_S = 10.0
# Poll rate (rounds/s) of the start-up check when regular polling is off (core use only).
CHECK_POLL_HZ = 30.0
# Reply outcomes kept for the health window at most (bounds memory whatever the window).
MAX_OUTCOMES = 4096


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
    # Replies per joint, each consistent with the one before, needed after every (re)connect
    # before any position frame is written; also confirms a jump. 0 = no check (library
    # tests against an in-process model only; the node's parameter is at least 2).
    check_replies: int = 3
    reply_tolerance_deg: float = 0.2    # slack on every plausibility bound (deg)
    speed_tolerance: float = 0.25       # a servo may seem this fraction faster than commanded
    health_window_s: float = 2.0        # window of the lost/discarded reply share (s)
    max_bad_reply_share: float = 0.2    # WARN above this share of lost or discarded replies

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
            raise SafetyError(f'sync_mode {contract.quote(self.sync_mode)}; expected one of {SYNC_MODES}')
        if not 0 <= self.check_replies <= 100:
            raise SafetyError(f'check_replies {self.check_replies}; expected 0–100')


def check_limit_deg(limit_deg: float) -> float:
    """The limit if it is within (0, 45]° (paper eq. 12); SafetyError otherwise."""
    if not (math.isfinite(limit_deg) and 0.0 < limit_deg <= MAX_LIMIT_DEG + 1e-9):
        raise SafetyError(f'joint limit {limit_deg}° must be within (0, {MAX_LIMIT_DEG:g}]° (paper eq. 12)')
    return limit_deg


@dataclass
class Measurement:
    """A position report of one joint: t when it arrived, t_sample when the board read it (s)."""

    value: int
    angle_deg: float
    t: float
    t_sample: float = math.nan

    def __post_init__(self) -> None:
        if math.isnan(self.t_sample):
            self.t_sample = self.t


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
    implausible_replies: int = 0     # discarded: faster than commanded, or off the plan
    jumps_confirmed: int = 0         # a jump believed after check_replies replies agreed on it
    check_replies: int = 0           # replies taken by the start-up check
    checks_passed: int = 0           # start-up checks passed (at start and after each reconnect)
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
        self._outstanding: deque[tuple[int, float, float]] = deque()
        self._poll_cycle = itertools.cycle(config.channels)
        self._next_poll_at = float('-inf')
        self._written: list[bytes] = []
        self._followups: deque[tuple[float, bytes]] = deque()   # (clock time to write, frame)
        self.followup_late_s = 0.0
        self.followup_late_max_s = 0.0
        self._by_channel = dict(zip(config.channels, config.joint_names))
        # The start-up check: per joint the replies since the (re)connect that agree so far.
        self.checked = False
        self._check: dict[str, list[Measurement]] = {}
        self.opened_at: float | None = None
        self.check_s: float | None = None        # how long the last start-up check took
        self.device = ''                          # what the port resolved to at the last open
        # Frames written per joint: (clock time the frame acts, target deg, speed deg/s).
        self._commanded: dict[str, deque[tuple[float, float, float]]] = {}
        self._prev_frames: dict[str, sync.PlannedFrame] = {}
        self._prev_plan_t0 = 0.0
        self._outcomes: deque[tuple[float, bool]] = deque(maxlen=MAX_OUTCOMES)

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
            self.last_reject = contract.cap_reason(f'target rejected: {err}')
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

    def set_port(self, port: str) -> None:
        """Switch to another device path: close the current one; the next service() opens
        ``port`` and runs the start-up check again before any position frame."""
        self.link.close()
        self._forget_line()
        self.config.port = port
        self.link = self._link_factory(port, self.config.baudrate)
        self.backoff.succeeded()
        self.link_state = 'not opened yet'

    def _forget_line(self) -> None:
        # Whatever was in flight belonged to the old connection (or another device).
        self.decoder.reset()
        self._outstanding.clear()
        self._followups.clear()
        self._last_frames = {}
        self._prev_frames = {}
        self._commanded = {}
        self._suspect.clear()
        self._outcomes.clear()   # the health window judges this connection's replies only
        self.checked = self.config.check_replies == 0
        self._check = {}
        self.check_s = None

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
            self.device = getattr(self.link, 'device', '') or self.config.port
            self.link_state = 'open' if self.device == self.config.port else f'open ({self.device})'
            # The board may have restarted, or another device took the path: plan from its
            # reports, and write no position frame until every joint has answered plausibly.
            self._forget_line()
            self.opened_at = now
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
        idx = next((k for k, item in enumerate(self._outstanding) if item[0] == reply.channel), None)
        if name is None or idx is None:
            self.counters.unexpected_replies += 1
            return
        for _ in range(idx):   # earlier requests whose replies were lost in garbage
            self._outstanding.popleft()
            self._lost(now)
        _, _, t_sample = self._outstanding.popleft()
        cal = self.config.calibration[name]
        m = Measurement(reply.position, cal.angle_deg(reply.position), now, t_sample)
        if not self.checked:
            self._check_reply(name, m, now)
            return
        if self._plausible(name, m):
            self._suspect.pop(name, None)
        else:
            # No checksum in SC16A: a reply forged by line noise shows as a move the servo
            # cannot have made. Believe a jump (servo pushed, board restarted) only when
            # check_replies replies in a row agree on it.
            chain = self._suspect.setdefault(name, [])
            if chain and not self._consistent(name, chain[-1], m):
                chain.clear()
            chain.append(m)
            if len(chain) < max(1, self.config.check_replies):
                self.counters.implausible_replies += 1
                self._outcomes.append((now, False))
                return
            self._suspect.pop(name, None)
            self.counters.jumps_confirmed += 1
            # The plan no longer says where this joint is.
            self._last_frames.pop(name, None)
            self._prev_frames.pop(name, None)
            self._commanded.pop(name, None)
        self.counters.replies += 1
        self._outcomes.append((now, True))
        self.measured[name] = m

    def _lost(self, now: float) -> None:
        self.counters.timeouts += 1
        self._outcomes.append((now, False))

    def _consistent(self, name: str, a: Measurement, b: Measurement) -> bool:
        """True if a servo at full speed can get from report a to report b (plus tolerances)."""
        cal = self.config.calibration[name]
        reach = cal.max_speed_deg_s * (1.0 + self.config.speed_tolerance) * abs(b.t_sample - a.t_sample)
        return abs(b.angle_deg - a.angle_deg) <= reach + self.config.reply_tolerance_deg

    def _check_reply(self, name: str, m: Measurement, now: float) -> None:
        """Start-up check: collect replies that agree with each other and with where the
        joint was last seen; once every joint has check_replies of them, allow frames."""
        self.counters.check_replies += 1
        chain = self._check.setdefault(name, [])
        prev = chain[-1] if chain else self.measured.get(name)
        if prev is not None and not self._consistent(name, prev, m):
            self.counters.implausible_replies += 1
            self._outcomes.append((now, False))
            chain.clear()
            if self.measured.get(name) is not None and not self._consistent(name, self.measured[name], m):
                return   # not even a first reply of a new chain: it contradicts the last report
        chain.append(m)
        self._outcomes.append((now, True))
        need = self.config.check_replies
        if any(len(self._check.get(n, ())) < need for n in self.config.joint_names):
            return
        for n in self.config.joint_names:
            c = self._check[n][-need:]
            # One forged reply among them may still fit a moving servo: a still servo's
            # replies agree within the tolerance (the median then is the true one).
            mid = sorted(c, key=lambda x: x.angle_deg)[len(c) // 2]
            still = all(abs(x.angle_deg - mid.angle_deg) <= self.config.reply_tolerance_deg for x in c)
            self.measured[n] = mid if still else c[-1]
            # A servo seen still over the check stays there until a frame moves it.
            self._commanded[n] = deque([(c[0].t_sample, c[-1].angle_deg, 0.0)] if still else [], maxlen=8)
        self.checked = True
        self._check = {}
        self.counters.checks_passed += 1
        self.check_s = None if self.opened_at is None else now - self.opened_at

    def _plausible(self, name: str, m: Measurement) -> bool:
        """True if report m fits what the joint was commanded since its previous report:
        not faster than the commanded speed, not beyond the targets, near a trusted plan."""
        prev = self.measured.get(name)
        if prev is None:
            return True
        cfg = self.config
        tol = cfg.reply_tolerance_deg
        cal = cfg.calibration[name]
        in_effect, later, known = None, [], False
        for t_act, target, speed in self._commanded.get(name, ()):
            if t_act <= prev.t_sample:
                in_effect, known = (target, speed), True
            elif t_act <= m.t_sample:
                later.append((target, speed))
        if not known:   # nothing known about the move at prev: anywhere the servo could reach
            in_effect = (math.inf if m.angle_deg >= prev.angle_deg else -math.inf, cal.max_speed_deg_s)
        moves = [in_effect, *later]
        speed = max(v for _, v in moves)
        reach = speed * (1.0 + cfg.speed_tolerance) * max(0.0, m.t_sample - prev.t_sample)
        lo = max(prev.angle_deg - reach, min(prev.angle_deg, *(t for t, _ in moves))) - tol
        hi = min(prev.angle_deg + reach, max(prev.angle_deg, *(t for t, _ in moves))) + tol
        if not lo <= m.angle_deg <= hi:
            return False
        predicted = self._predicted_deg(name, m.t_sample)
        return predicted is None or abs(m.angle_deg - predicted) <= TRUST_PLAN_DEG + tol

    def _predicted_deg(self, name: str, t: float) -> float | None:
        """Where the move plan that was acting at clock time t has the joint (deg; None if none)."""
        frame, t0 = self._last_frames.get(name), self._plan_t0
        if t < t0:
            frame, t0 = self._prev_frames.get(name), self._prev_plan_t0
        if frame is None:
            return None
        return frame.angle_at(t - t0)

    def _expire(self, now: float) -> None:
        while self._outstanding and self._outstanding[0][1] < now:
            self._outstanding.popleft()
            self._lost(now)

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
        if self.pending is not None and not self.checked:
            if now - self.pending[1] > self.config.target_max_age_s:
                self.pending = None
                self.counters.targets_expired += 1
        elif self.pending is not None:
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
            done = self._write(frame, now)
            self._note_frames(frame, done - len(frame) * self.byte_s)
            self.counters.frames_sent += 1
            self.counters.followups_sent += 1
            return True
        if self._followups and self._followups[0][0] - now < protocol.REQUEST_BYTES * self.byte_s:
            return False   # keep the line clear for a follow-up frame that is almost due
        rate_hz = self.config.poll_rate_hz if self.checked else max(self.config.poll_rate_hz, CHECK_POLL_HZ)
        if rate_hz > 0 and now >= self._next_poll_at:
            interval = 1.0 / (rate_hz * len(self.config.channels))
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
            # (channel, reply deadline, when the board reads the position: the request's end)
            self._outstanding.append((ch, done + wait + self.config.reply_timeout_s, done))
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
        self._prev_frames, self._prev_plan_t0 = self._last_frames, self._plan_t0
        self._plan_t0 = start
        self._last_frames = {f.name: f for f in plan.frames}
        self._note_frames(plan.burst, start)
        self.last_target_deg = {n: math.degrees(p) for n, p in zip(cmd.names, cmd.positions)}
        self.last_target_t = now

    def _note_frames(self, data: bytes, start: float) -> None:
        """Remember each position frame in ``data`` (written from clock time ``start``): when
        it acts, its target and speed, for judging the replies that follow."""
        pos = 0
        while pos < len(data):
            if data[pos] == protocol.REQUEST_MARKER:
                pos += protocol.REQUEST_BYTES
                continue
            ch = data[pos] & protocol.DATA_MASK
            name = self._by_channel.get(ch)
            if name is not None and pos + protocol.FRAME_BYTES <= len(data):
                cal = self.config.calibration[name]
                value = (data[pos + 1] << 6) | data[pos + 2]
                t_act = start + (pos + protocol.FRAME_BYTES) * self.byte_s
                self._commanded.setdefault(name, deque(maxlen=8)).append(
                    (t_act, cal.angle_deg(value), cal.speed_deg_s(data[pos + 3])))
            pos += protocol.FRAME_BYTES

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

    def bad_reply_share(self, now: float) -> tuple[float, int, int]:
        """(share, bad, total) of the replies due in the last health_window_s that were lost
        (timed out, cut) or discarded as implausible."""
        while self._outcomes and self._outcomes[0][0] < now - self.config.health_window_s:
            self._outcomes.popleft()
        total = len(self._outcomes)
        bad = sum(1 for _, ok in self._outcomes if not ok)
        return (bad / total if total else 0.0), bad, total

    def check_state(self) -> str:
        """Why position frames are held back after a (re)connect ('' once the check passed)."""
        if self.checked:
            return ''
        need = self.config.check_replies
        waiting = [n for n in self.config.joint_names if len(self._check.get(n, ())) < need]
        return (f'no position frame until every joint answers plausibly ({need} consistent replies'
                f' each); waiting for {contract.quote_names(waiting)}')

    def status(self, now: float) -> tuple[int, str]:
        """Overall diagnostic level and message."""
        port = self.config.port if self.device in ('', self.config.port) else f'{self.config.port} → {self.device}'
        if not self.link.is_open:
            return ERROR, contract.cap_reason(f'port {self.config.port}: {self.link_state}')
        if not self.checked:
            return ERROR, contract.cap_reason(f'port {port}: {self.check_state()}')
        ages = [now - m.t for m in self.measured.values()]
        if len(self.measured) < len(self.config.joint_names) or max(ages, default=math.inf) > self.config.stale_after_s:
            if self.config.poll_rate_hz > 0:
                return ERROR, (f'no fresh position reply from every joint within {self.config.stale_after_s} s:'
                               ' joint_states stopped')
        if not self.enabled:
            return WARN, 'disabled (emergency stop): no position frame is written'
        share, bad, total = self.bad_reply_share(now)
        if share > self.config.max_bad_reply_share:
            return WARN, (f'{bad} of {total} replies in the last {self.config.health_window_s:g} s lost or'
                          f' discarded ({share:.0%} > {self.config.max_bad_reply_share:.0%})')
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
        # A reject is reported while it is recent, never for ever on every report.
        recent = self.last_reject_t is not None and now - self.last_reject_t < REJECT_REPORT_S
        values['last_reject'] = contract.cap_reason(self.last_reject) if recent else ''
        values['last_reject_age_s'] = '' if self.last_reject_t is None else now - self.last_reject_t
        values['device'] = self.device
        values['start_check'] = 'passed' if self.checked else 'waiting'
        values['start_check_ms'] = '' if self.check_s is None else self.check_s * 1e3
        share, bad, total = self.bad_reply_share(now)
        values['bad_reply_share'] = share
        values['bad_replies_in_window'] = bad
        values['replies_due_in_window'] = total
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
