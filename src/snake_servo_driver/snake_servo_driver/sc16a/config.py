"""What the SC16A core is configured with, and the check of it (no I/O, no rclpy)."""

from __future__ import annotations

from dataclasses import dataclass

from snake_msgs_py import contract

from snake_servo_driver.common.targets import MAX_LIMIT_DEG, check_limit_deg
from snake_servo_driver.errors import SafetyError
from snake_servo_driver.sc16a.arrival import DEFAULT_FILLER_BYTES
from snake_servo_driver.sc16a.board import Board
from snake_servo_driver.sc16a.calibration import Calibration

SYNC_MODES = ('synchronised', 'paper')


@dataclass
class SC16AConfig:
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
    max_filler_bytes: int = DEFAULT_FILLER_BYTES   # position-request bytes allowed between frames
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

    def check(self, board: Board) -> None:
        """SafetyError naming the first bad setting."""
        check_limit_deg(self.limit_deg)
        for name in self.joint_names:
            board.check_joint(name, self.limit_deg)
        if self.sync_mode not in SYNC_MODES:
            raise SafetyError(f'sync_mode {contract.quote(self.sync_mode)}; expected one of {SYNC_MODES}')
        if not 0 <= self.check_replies <= 100:
            raise SafetyError(f'check_replies {self.check_replies}; expected 0–100')
