"""The Cytron SC16A board behind the driver's Board interface (board.py): SC16A frames,
Table 3 speed values, 3-byte replies, and the arrival synchroniser (sync.py). No rclpy."""

from __future__ import annotations

from typing import Iterator, Sequence

from snake_servo_driver import protocol, sync
from snake_servo_driver.board import MoveGoal, Reply, WrittenFrame
from snake_servo_driver.calibration import Calibration
from snake_servo_driver.errors import SafetyError


class SC16ABoard:
    """The SC16A: one channel (1–32) per joint, calibration per joint (Tables 2 and 3)."""

    name = 'SC16A servo board'
    request_bytes = protocol.REQUEST_BYTES
    reply_bytes = protocol.REPLY_BYTES

    def __init__(self, joint_names: Sequence[str], channels: Sequence[int], calibration: Calibration,
                 baudrate: int) -> None:
        if len(channels) != len(joint_names):
            raise SafetyError(f'{len(channels)} channels for {len(joint_names)} joints; expected one per joint')
        for name, ch in zip(joint_names, channels):
            if not protocol.CHANNEL_MIN <= ch <= protocol.CHANNEL_MAX:
                raise SafetyError(f'{name} channel {ch} is outside {protocol.CHANNEL_MIN}–{protocol.CHANNEL_MAX}')
        if len(set(channels)) != len(channels):
            raise SafetyError(f'channels {list(channels)} repeat a channel; expected one servo per joint')
        self.calibration = calibration
        self.baudrate = baudrate
        self._channels = dict(zip(joint_names, channels))
        self._names = dict(zip(channels, joint_names))
        self._decoder = protocol.ReplyDecoder()

    def check_joint(self, name: str, limit_deg: float) -> None:
        """SafetyError if ±``limit_deg`` reaches beyond joint ``name``'s calibrated range."""
        lo, hi = self.calibration[name].angle_range_deg
        if -limit_deg < lo - 1e-9 or limit_deg > hi + 1e-9:
            raise SafetyError(f'{name}: limit ±{limit_deg}° is outside its calibrated range {lo}…{hi}°')

    def check_target(self, name: str, angle_deg: float) -> None:
        """CalibrationError if ``angle_deg`` maps outside the position values 0–1463."""
        self.calibration[name].position_value(angle_deg)

    def max_speed_deg_s(self, name: str) -> float:
        """Top of joint ``name``'s speed table (deg/s)."""
        return self.calibration[name].max_speed_deg_s

    def request(self, channel: int) -> bytes:
        """The 2-byte position request."""
        return protocol.encode_request(channel)

    def replies(self, data: bytes) -> list[Reply]:
        """3-byte replies of driven channels, with their calibrated angle."""
        out = []
        for r in self._decoder.feed(data):
            name = self._names.get(r.channel)
            angle = self.calibration[name].angle_deg(r.position) if name is not None else float('nan')
            out.append(Reply(r.channel, r.position, angle))
        return out

    def errors(self) -> tuple[int, int, int]:
        """(resyncs, garbage bytes, invalid replies) of the reply decoder."""
        d = self._decoder
        return d.resyncs, d.garbage_bytes, d.invalid

    def reset(self) -> None:
        """Forget a partial reply."""
        self._decoder.reset()

    def requests_in(self, data: bytes) -> Iterator[tuple[int, int]]:
        """(offset, channel) of the position requests in written ``data``."""
        for end, item in protocol.commands_in(data):
            if isinstance(item, protocol.PositionRequest):
                yield end - protocol.REQUEST_BYTES, item.channel

    def frames_in(self, data: bytes) -> Iterator[WrittenFrame]:
        """The position frames of driven channels in written ``data``."""
        for end, item in protocol.commands_in(data):
            if isinstance(item, protocol.PositionFrame):
                name = self._names.get(item.channel)
                if name is not None:
                    cal = self.calibration[name]
                    yield WrittenFrame(end, item.channel, cal.angle_deg(item.position),
                                       cal.speed_deg_s(item.speed))

    def plan(self, goals: Sequence[MoveGoal], mode: str, request_channels: Iterator[int],
             max_stretch: float, max_filler_bytes: int) -> sync.MovePlan:
        """The SC16A frames of one move: synchronised (sync.plan_synchronised) or the paper's way."""
        joint_goals = [sync.JointGoal(g.name, self._channels[g.name], self.calibration[g.name], g.target_deg,
                                      g.start_deg, g.speed_deg_s, g.start_at) for g in goals]
        if mode == 'paper':
            return sync.plan_paper(joint_goals, self.baudrate)
        return sync.plan_synchronised(joint_goals, self.baudrate, request_channels, max_stretch,
                                      max_filler_bytes)

