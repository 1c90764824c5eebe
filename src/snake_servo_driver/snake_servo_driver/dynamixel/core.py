"""The Dynamixel X-series core of the servo driver (Protocol 2.0 through ROBOTIS's SDK; no rclpy).

It schedules the bus work; its parts live beside it: config (configuration and its check),
joint (one joint: angle <-> position register, limits), startup (start-up set-up of a servo),
move (target -> Sync Write block, time- or velocity-based profile), feedback (status
judgement, feedback decoding), link (the SDK adapter), report (/diagnostics).

One ``service(now)`` call does the bus work that is due, each SDK call bounded by its
reply timeout: reopen with backoff; the start-up check of one servo per call
(startup.setup_servo), then hold where it is and torque on; the newest target as ONE Group
Sync Write of Profile Acceleration, Profile Velocity and Goal Position (108..119) for every
joint, so all joints start in the same packet; a Group Sync Read of Moving..Present
Temperature (122..146) at ``poll_rate_hz``; Hardware Error Status (70) when a status packet
raises its alert bit, and every ``error_check_period_s`` anyway.

Faults (a servo that does not answer, a corrupt status packet, a status error, a hardware
error bit) are reported per joint with the servo's ID and hold the gait: no goal is written
while any joint is faulted. A servo that answers again after silence is checked again (it
may have lost power: torque off, RAM reset). ``set_enabled(False)`` turns torque off on
every servo; nothing but reads is written until enabled again.
"""

from __future__ import annotations

import time
from typing import Callable

from snake_msgs_py import contract

from snake_servo_driver.common.interface import CoreBase, JointSample
from snake_servo_driver.dynamixel import report as dxl_report
from snake_servo_driver.dynamixel import table as T
from snake_servo_driver.dynamixel.config import DynamixelConfig
from snake_servo_driver.dynamixel.feedback import (FEEDBACK_ADDRESS, FEEDBACK_SIZE, DxlCounters, decode_reading,
                                            judge_status, poll_rate_fit_hz, sample_of)
from snake_servo_driver.common.reconnect import Reconnect
from snake_servo_driver.common.targets import TargetQueue
from snake_servo_driver.dynamixel.joint import DxlJoint
from snake_servo_driver.dynamixel.link import COMM_SUCCESS, DxlLink, SYNC_OVERHEAD_BYTES
from snake_servo_driver.dynamixel.move import hold_blocks, plan_move
from snake_servo_driver.dynamixel.startup import StartupCheck
from snake_servo_driver.errors import LinkError



class DynamixelCore(CoreBase):
    """joint targets -> one Sync Write per move; Sync Read feedback -> joint samples."""

    task_name = 'dynamixel'

    def __init__(self, config: DynamixelConfig, clock: Callable[[], float] = time.monotonic,
                 bus_factory: Callable[[str, int], DxlLink] | None = None) -> None:
        config.check()
        self.config = config
        self.clock = clock
        self._bus_factory = bus_factory or (lambda port, baud: DxlLink(port, baud))
        self.bus = self._bus_factory(config.port, config.baudrate)
        self.counters = DxlCounters()
        self.joints = [DxlJoint(n, i, d, o) for n, i, d, o in
                       zip(config.joint_names, config.ids, config.directions, config.zero_offsets_deg)]
        self._by_name = {j.name: j for j in self.joints}
        for j in self.joints:
            j.set_limit_deg(config.limit_deg)
        self.targets = TargetQueue(config.joint_names, config.limit_deg, self._check_target, self.counters)
        self.reconnect = Reconnect(config.reconnect_min_s, config.reconnect_max_s)
        self._written: list[bytes] = []
        self.startup = StartupCheck()
        self._next_poll_at = float('-inf')
        self._next_error_check_at = float('-inf')
        self._sample: JointSample | None = None
        self._torque_on = False
        self.last_move: dict[str, object] = {}
        self.last_target_t: float | None = None
        self.poll_rate_fit_hz = poll_rate_fit_hz(self.bus.sync_read_wire_s(FEEDBACK_SIZE, len(self.joints)),
                                                 len(self.joints), config.return_delay_us)

    def _check_target(self, name: str, angle_deg: float) -> None:
        self._by_name[name].check_target(angle_deg)

    # ---- ServoCore: state ----------------------------------------------------------------
    @property
    def is_open(self) -> bool:
        """True while the bus is open."""
        return self.bus.is_open

    @property
    def device(self) -> str:
        """What the port resolved to at the last open ('' before)."""
        return self.bus.device

    @property
    def checked(self) -> bool:
        """True once every servo passed the start-up check on this connection."""
        return self.startup.passed

    @property
    def check_s(self) -> float | None:
        """How long the last passed start-up check took (s)."""
        return self.startup.check_s

    def check_state(self) -> str:
        """Why goals are held back ('' once the check passed)."""
        return '' if self.startup.passed else self.startup.reason

    @property
    def torque_on(self) -> bool:
        """True once torque was switched on on every servo (and not off since)."""
        return self._torque_on

    def faults(self) -> list[tuple[DxlJoint, str]]:
        """(joint, reason) of every faulted joint."""
        return [(j, f) for j in self.joints if (f := j.fault())]

    # ---- ServoCore: commands -------------------------------------------------------------
    def set_enabled(self, enabled: bool) -> None:
        """Enable output; disabling turns torque off on every servo at once (the e-stop)."""
        self.targets.set_enabled(enabled)
        if not self.targets.enabled:
            self._torque(False)
        elif self.startup.passed and not self._torque_on and self.bus.is_open:
            try:
                self._hold_and_torque_on()
            except LinkError as err:
                self._link_failed(err, self.clock())
            finally:
                self._collect_written()

    def set_limit_deg(self, limit_deg: float) -> None:
        """Tighten the joint limit (deg); the servos' limit registers follow at the next check."""
        self.targets.set_limit_deg(limit_deg)
        self.config.limit_deg = limit_deg
        for j in self.joints:
            j.set_limit_deg(limit_deg)
        self._uncheck('joint limit changed: writing the new Min/Max Position Limit')

    def set_port(self, port: str) -> None:
        """Switch to another device: close this one; the next service() opens and checks it."""
        self.bus.close()
        self.config.port = port
        self.bus = self._bus_factory(port, self.config.baudrate)
        self.reconnect.restart()
        self._uncheck('port changed')

    def close(self) -> None:
        """Close the bus."""
        self.bus.close()

    def reboot(self) -> tuple[bool, str]:
        """Reboot every servo with a hardware error (Protocol 2.0 Reboot), then check them again."""
        bad = [j for j in self.joints if j.hardware_error]
        if not bad:
            return True, 'no servo reports a hardware error: nothing rebooted'
        if not self.bus.is_open:
            return False, f'{self.config.port} is not open: {self.link_state}'
        done: list[str] = []
        failed: list[str] = []
        try:
            for j in bad:
                comm, _error = self.bus.reboot(j.dxl_id)
                self.counters.reboots += 1
                (done if comm == COMM_SUCCESS else failed).append(f'ID {j.dxl_id} ({j.name})')
                if comm == COMM_SUCCESS:
                    j.hardware_error = 0
                    j.alert = False
        except LinkError as err:
            self._link_failed(err, self.clock())
            return False, contract.cap_reason(str(err))
        finally:
            self._collect_written()
        self._uncheck('rebooted: checking the servos again (torque comes back on)')
        msg = f'rebooted {", ".join(done)}' if done else 'nothing rebooted'
        if failed:
            return False, contract.cap_reason(f'{msg}; no answer to the reboot from {", ".join(failed)}')
        return True, contract.cap_reason(msg)

    # ---- service -------------------------------------------------------------------------
    def service(self, now: float | None = None) -> None:
        """Do the bus work that is due now; each SDK call is bounded by its reply timeout."""
        now = self.clock() if now is None else now
        if not self.bus.is_open:
            if not self.reconnect.try_open(self.bus.open, now, self.counters):
                return
            self.reconnect.opened(self.bus.device, self.config.port)
            self._uncheck('opened: checking every servo')
        try:
            if not self.startup.passed:
                self.targets.expire(now, self.config.target_max_age_s)
                if self.startup.due(now):
                    self._check_step(now)
            else:
                self._move(now)
                self._poll(now)
        except LinkError as err:
            self._link_failed(err, now)
        finally:
            self._collect_written()

    def fileno(self) -> None:
        """None: the SDK reads each reply inside its own call (bounded by the reply timeout)."""
        return None

    def read_from_s(self, now: float) -> float:
        """``now``: no port to wait on (the SDK reads inside its calls)."""
        return now

    def next_due_s(self, now: float) -> float | None:
        """When (clock s) service() next has work if no target arrives: the reopen attempt,
        the next start-up step, a waiting target, the next feedback or error read."""
        if not self.bus.is_open:
            return self.reconnect.backoff.next_at
        if not self.startup.passed:
            return max(now, self.startup.retry_at)
        dues = [self._next_error_check_at]
        if self.targets.pending is not None:
            dues.append(now)
        rate = min(self.config.poll_rate_hz, self.poll_rate_fit_hz)
        if rate > 0:
            dues.append(min(self._next_poll_at, now + 1.0 / rate))
        return min(dues)

    def _link_failed(self, err: LinkError, now: float) -> None:
        self.bus.close()
        self.reconnect.lost(err, now, self.counters)
        self._uncheck('connection lost')

    def _uncheck(self, reason: str) -> None:
        self.startup.reset(reason)
        self._torque_on = False

    def _collect_written(self) -> None:
        chunks = self.bus.take_written()
        self.counters.bytes_sent += sum(len(c) for c in chunks)
        self._written += chunks

    # ---- start-up check: one servo per call ----------------------------------------------
    def _check_step(self, now: float) -> None:
        cfg = self.config
        if not self.startup.step(self.bus, self.joints, now, cfg.profile == 'time', cfg.return_delay_units):
            return
        # Where every servo is, before torque comes on there (no jump).
        self._read_feedback()
        missing = [j for j in self.joints if j.comm_fault or j.reading is None]
        if missing:
            self.startup.fail(missing[0], f'feedback read: {missing[0].comm_fault or "no reading"}', now)
            return
        self.startup.succeed(now)
        self.counters.checks_passed += 1
        if self.targets.enabled:
            self._hold_and_torque_on()

    def _hold_and_torque_on(self) -> None:
        """Goal = present position (no jump), then torque on, both as one Sync Write each."""
        data = hold_blocks(self.joints, self.config.profile)
        if data:
            self.bus.sync_write(T.MOVE_BLOCK_ADDRESS, T.MOVE_BLOCK_SIZE, data)
        self._torque(True)

    def _torque(self, on: bool) -> None:
        """Torque Enable on every servo in one Sync Write (the e-stop when off)."""
        if not self.bus.is_open:
            self._torque_on = False
            return
        try:
            self.bus.sync_write(T.TORQUE_ENABLE.address, 1,
                                {j.dxl_id: bytes([1 if on else 0]) for j in self.joints})
            self.counters.torque_writes += 1
            self._torque_on = on
        except LinkError as err:
            self._link_failed(err, self.clock())
        finally:
            self._collect_written()

    # ---- moves ---------------------------------------------------------------------------
    def _move(self, now: float) -> None:
        if not self.targets.enabled:
            return
        if self.faults():
            if self.targets.pending is not None:
                self.targets.pending = None
                self.counters.targets_held_fault += 1
            return
        cmd = self.targets.take(now, self.config.target_max_age_s)
        if cmd is None:
            return
        cfg = self.config
        data, info = plan_move(self.joints, cmd, cfg.profile, cfg.max_speed_deg_s, cfg.ramp_fraction)
        t0 = self.clock()
        nbytes = self.bus.sync_write(T.MOVE_BLOCK_ADDRESS, T.MOVE_BLOCK_SIZE, data)
        info['sync_write_bytes'] = nbytes
        info['wire_ms'] = nbytes * self.bus.byte_s * 1e3
        info['write_call_ms'] = (self.clock() - t0) * 1e3
        self.last_move = info
        self.last_target_t = now
        self.counters.moves_sent += 1
        self.counters.frames_sent += len(data)

    # ---- feedback ------------------------------------------------------------------------
    def _poll(self, now: float) -> None:
        rate = min(self.config.poll_rate_hz, self.poll_rate_fit_hz)
        if rate > 0:
            # A rate raised at run time takes effect at once (see SC16ACore._poll).
            self._next_poll_at = min(self._next_poll_at, now + 1.0 / rate)
        if rate > 0 and now >= self._next_poll_at:
            interval = 1.0 / rate
            self._next_poll_at = max(self._next_poll_at + interval, now - interval)
            self._read_feedback()
        # An alert bit with no error known yet asks for Hardware Error Status at once.
        if any(j.alert and not j.hardware_error for j in self.joints) or now >= self._next_error_check_at:
            self._next_error_check_at = now + self.config.error_check_period_s
            self._read_hardware_errors()

    def _read_feedback(self) -> None:
        ids = [j.dxl_id for j in self.joints]
        t0 = self.clock()
        statuses = self.bus.sync_read(FEEDBACK_ADDRESS, FEEDBACK_SIZE, ids, self.config.read_margin_ms)
        # The servos sample when the instruction has arrived: its own wire time after t0.
        t_read = t0 + (SYNC_OVERHEAD_BYTES + len(ids)) * self.bus.byte_s
        self.counters.sync_reads += 1
        self.counters.requests_sent += len(ids)
        complete = True
        for j in self.joints:
            st = statuses[j.dxl_id]
            was_silent = bool(j.comm_fault)
            if judge_status(j, st, FEEDBACK_SIZE, self.counters):
                complete = False
                continue
            self.counters.replies += 1
            if was_silent and self.startup.passed and self._torque_on and not self._torque_is_on(j):
                # Silent, now back with torque off: it lost power (RAM reset). Set it up again.
                self._uncheck(f'ID {j.dxl_id} ({j.name}) answers again with torque off: checking it again')
            j.comm_fault = ''
            assert st.data is not None   # judge_status checked its length
            j.reading = decode_reading(j, st.data, t_read)
        if complete:
            self._sample = sample_of(self.joints, t_read)

    def _torque_is_on(self, j: DxlJoint) -> bool:
        # Torque Enable and LED (64..65): a length no other read uses, so a late status
        # packet of an earlier read cannot pass for the answer.
        st = self.bus.sync_read(T.TORQUE_ENABLE.address, T.LED.end - T.TORQUE_ENABLE.address, [j.dxl_id],
                                self.config.read_margin_ms)[j.dxl_id]
        return st.data is None or st.data[0] == 1   # unknown: the next reads decide

    def _read_hardware_errors(self) -> None:
        reg = T.HARDWARE_ERROR_STATUS
        statuses = self.bus.sync_read(reg.address, reg.size, [j.dxl_id for j in self.joints],
                                      self.config.read_margin_ms)
        self.counters.hardware_error_reads += 1
        for j in self.joints:
            st = statuses[j.dxl_id]
            if judge_status(j, st, reg.size, self.counters):
                continue
            assert st.data is not None
            j.hardware_error = st.data[0]

    # ---- outputs -------------------------------------------------------------------------
    def sample(self, now: float) -> JointSample | None:
        """The newest complete feedback round, once (None if none since the last call)."""
        s, self._sample = self._sample, None
        return s

    def status(self, now: float) -> tuple[int, str]:
        """Overall diagnostic level and message."""
        return dxl_report.status(self, now)

    def values(self, now: float) -> dict[str, object]:
        """Counters, bus figures, per-joint ID/feedback/fault and the last move."""
        return dxl_report.values(self, now)
