"""What a board did with the driver's bytes: each servo's ramp, replayed from servo_commands (no rclpy).

The driver records its configuration in the bag (each board's ``params.configuration``: board, baud rate, the
channel or ID of each joint, calibration or direction and offset) and every byte it wrote with
the clock around the write. From those a board's behaviour follows, as the board and its
simulator compute it from the same bytes, through the same code: the bytes reach the device
during the write and take 10 bits each at the baud rate, back to back behind any still on the
line;

- SC16A: a position frame acts when its last byte has arrived (10 bits per byte at the baud
  rate, back to back); the servo runs from where it is at the speed of the frame's speed
  value (Table 3 read backwards) to the frame's position (Table 2 read backwards), and
  arrives after distance / speed (``sim.sc16a_board``, ``sc16a.motion``);
- Dynamixel X: a Sync Write of the move block (Profile Acceleration, Profile Velocity, Goal
  Position) acts when its last byte has arrived; with the time-based profile the servo
  arrives exactly Profile Velocity ms later, with the velocity-based one along its trapezoid
  (``sim.dynamixel_profile``).

``replay_for(configuration)`` gives a ``Replay``: ``on_write(t, data, sigma)`` with t when the
device got the bytes (s, ± sigma) returns the ramps they started; ``observe`` gives a joint's measured angle,
used only as the start of its first ramp (the board's state before the record is unknown).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

from snake_msgs_py.contract import json_object
from snake_msgs_py.errors import ContractError

from snake_servo_driver.common import wire
from snake_servo_driver.dynamixel import packet as dxl_packet
from snake_servo_driver.dynamixel import table as T
from snake_servo_driver.dynamixel.joint import DxlJoint
from snake_servo_driver.errors import ServoConfigurationError
from snake_servo_driver.sc16a import motion, protocol
from snake_servo_driver.sc16a.calibration import Calibration, calibration_from_dict
from snake_servo_driver.sim import dynamixel_profile as dxl_profile
from snake_servo_driver.sim.dynamixel_servo import PULSES_PER_S2_PER_ACCELERATION, PULSES_PER_S_PER_VELOCITY

# A recorded configuration larger than this is refused unread (a few joints need ~2 kB).
MAX_CONFIGURATION_CHARS = 1 << 16
MAX_JOINTS = 64


@dataclass
class Ramp:
    """One servo move the board started: command time, target and arrival (s, deg)."""

    joint: str
    t_command: float
    start_deg: float
    target_deg: float
    t_arrival: float
    angle_at: Callable[[float], float]   # deg at t ≥ t_command (the target after arrival)
    start_known: bool                    # False: the arrival rests on a measured start angle
    sigma_s: float = 0.0                 # 1σ of t_command from the write's timing
    superseded: bool = False             # a newer command reached the servo before arrival

    @property
    def speed_deg_s(self) -> float:
        """Mean speed of the ramp (deg/s; 0 for a servo already there)."""
        duration = self.t_arrival - self.t_command
        return abs(self.target_deg - self.start_deg) / duration if duration > 0 else 0.0


def parse_configuration(text: str) -> dict[str, Any]:
    """A recorded configuration's JSON; ServoConfigurationError naming what is wrong."""
    try:
        data = json_object(text, 'recorded configuration', MAX_CONFIGURATION_CHARS)
    except ContractError as err:
        raise ServoConfigurationError(str(err)) from err
    if data.get('board') not in ('sc16a', 'dynamixel'):
        raise ServoConfigurationError('recorded configuration names no board (sc16a or dynamixel)')
    joints = data.get('joints')
    if not isinstance(joints, list) or not 0 < len(joints) <= MAX_JOINTS or not all(
            isinstance(j, dict) and isinstance(j.get('name'), str) for j in joints):
        raise ServoConfigurationError(f'recorded configuration: expected 1–{MAX_JOINTS} named joints')
    baud = data.get('baudrate')
    if not isinstance(baud, int) or baud <= 0:
        raise ServoConfigurationError(f'recorded configuration: baudrate {baud!r}; expected > 0')
    return data


class Replay:
    """A board's servos as the driver's bytes moved them; subclasses parse one board's bytes."""

    def __init__(self, baudrate: int, names: Sequence[str]) -> None:
        self.byte_s = wire.byte_time_s(baudrate)
        self.names = list(names)
        self.last: dict[str, Ramp] = {}
        self.observed: dict[str, float] = {}
        self.line_free = -math.inf   # when the bytes written so far have left the line (s)
        self.line_sigma = 0.0        # 1σ of that, from the write that began the busy spell

    def _wire_start(self, t: float, n_bytes: int, sigma: float) -> tuple[float, float]:
        """(first byte's start, its 1σ) of ``n_bytes`` the device got at ``t`` (± sigma)."""
        if t >= self.line_free:
            self.line_sigma = sigma
        start = max(t, self.line_free)
        self.line_free = start + n_bytes * self.byte_s
        return start, self.line_sigma

    def observe(self, joint: str, angle_deg: float) -> None:
        """A measured angle of ``joint`` (deg): the start of its first ramp, if none yet."""
        if math.isfinite(angle_deg):
            self.observed[joint] = angle_deg

    def _start(self, joint: str, t: float) -> tuple[float | None, bool]:
        """(angle at t, replayed?) of a joint; None if nothing is known yet."""
        ramp = self.last.get(joint)
        if ramp is not None:
            # A ramp that arrived left the servo on its target, wherever it had started.
            return ramp.angle_at(t), ramp.start_known or ramp.t_arrival <= t
        return self.observed.get(joint), False

    def _started(self, ramp: Ramp) -> Ramp:
        previous = self.last.get(ramp.joint)
        if previous is not None and previous.t_arrival > ramp.t_command:
            previous.superseded = True
        self.last[ramp.joint] = ramp
        return ramp

    def on_write(self, t: float, data: bytes, sigma: float = 0.0) -> list[Ramp]:
        """The ramps started by ``data``, which the device got at ``t`` (s, 1σ ``sigma``)."""
        start, sigma = self._wire_start(t, len(data), sigma)
        ramps = self._ramps(start, data)
        for ramp in ramps:
            ramp.sigma_s = sigma
        return ramps

    def _ramps(self, t: float, data: bytes) -> list[Ramp]:
        """The ramps started by ``data`` whose first byte began on the wire at ``t`` (s)."""
        raise NotImplementedError


class SC16AReplay(Replay):
    """SC16A: position frames, Tables 2 and 3 per channel."""

    def __init__(self, baudrate: int, channels: Mapping[int, str], calibration: Calibration) -> None:
        super().__init__(baudrate, list(channels.values()))
        self.channels = dict(channels)
        self.calibration = calibration

    def _ramps(self, t: float, data: bytes) -> list[Ramp]:
        """The ramps started by the position frames in ``data``."""
        ramps = []
        for end, item in protocol.commands_in(data):
            if not isinstance(item, protocol.PositionFrame):
                continue
            joint = self.channels.get(item.channel)
            if joint is None:
                continue
            cal = self.calibration[joint]
            t_cmd = t + end * self.byte_s
            start, known = self._start(joint, t_cmd)
            target = cal.angle_deg(item.position)
            # Speed 0 is "no speed control": the board runs the servo flat out.
            speed = cal.speed_deg_s(item.speed if item.speed else protocol.SPEED_MAX)
            if start is None:
                start = target   # no idea where it was: a ramp of no length, flagged by the review
            ramps.append(self._started(_sc16a_ramp(joint, t_cmd, start, target, speed, known)))
        return ramps


def _sc16a_ramp(joint: str, t_cmd: float, start: float, target: float, speed: float,
                known: bool) -> Ramp:
    def angle_at(t: float) -> float:
        return motion.toward(start, target, motion.distance_deg(t - t_cmd, speed))
    return Ramp(joint, t_cmd, start, target, t_cmd + motion.travel_s(abs(target - start), speed),
                angle_at, known)


class DynamixelReplay(Replay):
    """Dynamixel X: Sync Writes of the move block, time- or velocity-based profile."""

    def __init__(self, baudrate: int, joints: Sequence[DxlJoint], time_based: bool) -> None:
        super().__init__(baudrate, [j.name for j in joints])
        self.joints = {j.dxl_id: j for j in joints}
        self.time_based = time_based
        self.profiles: dict[str, dxl_profile.Profile] = {}

    def _ramps(self, t: float, data: bytes) -> list[Ramp]:
        """The ramps started by the move-block Sync Writes in ``data``."""
        ramps = []
        for end, packet in dxl_packet.packets_in(data):
            if packet.instruction != dxl_packet.INST_SYNC_WRITE or not packet.crc_ok:
                continue
            parsed = dxl_packet.sync_write_blocks(packet.params)
            if parsed is None or parsed[0] != T.MOVE_BLOCK_ADDRESS or parsed[1] != T.MOVE_BLOCK_SIZE:
                continue
            t_cmd = t + end * self.byte_s
            for dxl_id, block in parsed[2]:
                joint = self.joints.get(dxl_id)
                if joint is not None:
                    ramps.append(self._move(joint, t_cmd, block))
        return ramps

    def _move(self, joint: DxlJoint, t: float, block: bytes) -> Ramp:
        acceleration = int.from_bytes(block[0:4], 'little')
        velocity = int.from_bytes(block[4:8], 'little')
        goal = float(int.from_bytes(block[8:12], 'little', signed=True))
        previous = self.profiles.get(joint.name)
        # A time-based move's arrival does not depend on where it started.
        last = self.last.get(joint.name)
        known = (self.time_based and velocity > 0) or (
            last is not None and (last.start_known or last.t_arrival <= t))
        if previous is not None:
            p0, v0 = previous.position(t), previous.velocity(t)
        else:
            seen = self.observed.get(joint.name)
            p0 = goal if seen is None else float(joint.to_register(seen))
            v0 = 0.0
        if self.time_based and velocity > 0:
            profile = dxl_profile.time_profile(t, p0, v0, goal, velocity * T.PROFILE_TIME_UNIT_S,
                                               acceleration * T.PROFILE_TIME_UNIT_S)
        else:
            v_max = velocity * PULSES_PER_S_PER_VELOCITY if velocity > 0 else dxl_profile.INF
            a_max = (acceleration * PULSES_PER_S2_PER_ACCELERATION
                     if acceleration > 0 and not self.time_based else dxl_profile.INF)
            profile = dxl_profile.velocity_profile(t, p0, v0, goal, v_max, a_max)
        self.profiles[joint.name] = profile

        def angle_at(when: float, _p: dxl_profile.Profile = profile, _j: DxlJoint = joint) -> float:
            return _angle(_j, _p.position(when))
        return self._started(Ramp(joint.name, t, _angle(joint, p0), _angle(joint, goal),
                                  profile.t_end, angle_at, known))


def _angle(joint: DxlJoint, pulses: float) -> float:
    """Joint angle (deg) of a (fractional) position in pulses (DxlJoint.to_angle_deg's rule)."""
    return (math.degrees((pulses - T.POSITION_CENTER) * 2.0 * math.pi / T.POSITION_PER_TURN)
            - joint.offset_deg) * joint.direction


def replay_for(data: Mapping[str, Any]) -> Replay:
    """The Replay of a recorded configuration (``parse_configuration``'s result)."""
    joints = data['joints']
    try:
        if data['board'] == 'dynamixel':
            return DynamixelReplay(
                data['baudrate'],
                [DxlJoint(j['name'], int(j['id']), int(j.get('direction', 1)),
                          float(j.get('zero_offset_deg', 0.0))) for j in joints],
                data.get('profile', 'time') == 'time')
        names = [j['name'] for j in joints]
        calibration = calibration_from_dict(
            {'joints': {j['name']: {k: j[k] for k in ('position', 'speed') if k in j}
                        for j in joints}}, names, 'recorded calibration')
        return SC16AReplay(data['baudrate'], {int(j['channel']): j['name'] for j in joints},
                           calibration)
    except (KeyError, TypeError, ValueError) as err:
        raise ServoConfigurationError(f'recorded configuration: {type(err).__name__}: {err}') from err

