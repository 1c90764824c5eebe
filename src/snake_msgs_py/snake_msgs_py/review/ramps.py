"""Arrivals from the board's own ramps: the driver's bytes replayed as the board moved its servos.

servo_config (latched) holds the driver's configuration and servo_commands every byte it
wrote, each write with the clock around the write call (layout.dim labels; a bag without
them times a message's bytes from its publish time, too late by the rest of the driver's
service call). The servo driver's replay
(``snake_servo_driver.sim.replay``: the boards' own frame parsers and motion models) turns them
into each servo's ramps: when the board acted on a frame or Sync Write, where the servo
started, its target and its arrival. A joint's arrival at a move's target is the arrival of
the last ramp to that target, and joint_states confirms it: a joint whose reported positions
leave the predicted ramp by more than RAMP_TOLERANCE_DEG is flagged and timed from its samples
instead (``arrival.estimate_arrival``). No rclpy.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, Sequence

import numpy as np

from snake_msgs_py import contract
from snake_msgs_py.review.arrival import POSITION_RESOLUTION_DEG, Arrival

# A sample further than this from the predicted ramp flags the joint (deg): above the
# positions' resolution (0.1–0.2°) and what a joint_states stamp off by 40 ms moves a servo
# at 120 deg/s (a Dynamixel Sync Read at 57600 baud takes 10 ms); a stalled or blocked servo
# leaves its ramp by far more.
RAMP_TOLERANCE_DEG = 5.0
# A ramp reaches a move's target if its target is this close (deg): the position value's
# quantisation (Table 2: 0.115°, Dynamixel 0.088°) with margin.
TARGET_MATCH_DEG = 0.3
# 1σ of when the device had a write's bytes beyond the write call's own span (s): the
# serial device's hand-over (a pseudo-terminal: 0.05-0.15 ms seen).
WIRE_START_SIGMA_S = 0.2e-3
RAMPS_KEPT = 512  # per joint: far more than a move's frames; older ones are resolved
BOARD_RAMP = 'board ramp'
METHOD = (f'{BOARD_RAMP}: the driver\'s bytes (servo_commands, the clock around each write)'
          ' replayed through the board\'s own frame parser and motion model with the recorded'
          ' configuration (servo_config); confirmed by joint_states within'
          f' {RAMP_TOLERANCE_DEG:g}°, else timed from the samples')


class BoardRamps:
    """Ramps per joint from servo_config and servo_commands (empty without a configuration)."""

    def __init__(self) -> None:
        self.replay: Any = None
        self.board = ''
        self.problem = 'no servo_config in the bag'
        self.ramps: dict[str, deque[Any]] = {}
        self.timed_writes = 0
        self.untimed_writes = 0

    def on_config(self, text: str) -> None:
        """The recorded configuration (JSON); a bad one is noted in ``problem``."""
        if self.replay is not None:
            return  # latched: the first is the one the bytes were written with
        try:
            from snake_servo_driver.errors import ServoConfigurationError
            from snake_servo_driver.sim.replay import parse_configuration, replay_for
        except ImportError as err:
            self.problem = f'snake_servo_driver is not installed ({err}): no board model'
            return
        try:
            data = parse_configuration(text)
            self.replay = replay_for(data)
        except ServoConfigurationError as err:
            self.problem = contract.cap_reason(str(err))
            return
        self.board = str(data['board'])
        self.problem = ''

    def on_command(self, t_s: float, msg: Any, origin_ns: int) -> None:
        """A servo_commands message published at t_s (s since the bag's start)."""
        if self.replay is None:
            return
        data = bytes(msg.data)
        dims = list(getattr(getattr(msg, 'layout', None), 'dim', ()) or ())
        chunks: list[tuple[float, float, bytes]] = []
        offset = 0
        for dim in dims:
            size = int(dim.size)
            if size <= 0 or offset + size > len(data):
                break
            timed = _write_time(str(dim.label), origin_ns)
            if timed is None:
                self.untimed_writes += 1
                timed = (t_s, 0.0)
            else:
                self.timed_writes += 1
            chunks.append((timed[0], timed[1], data[offset:offset + size]))
            offset += size
        if offset < len(data):
            chunks.append((t_s, 0.0, data[offset:]))
            self.untimed_writes += 1
        for t, sigma, chunk in chunks:
            for ramp in self.replay.on_write(t, chunk, sigma):
                self.ramps.setdefault(ramp.joint, deque(maxlen=RAMPS_KEPT)).append(ramp)

    def on_state(self, names: Sequence[str], position_rad: Sequence[float]) -> None:
        """A joint_states message: measured angles, the start of a joint's first ramp."""
        if self.replay is None:
            return
        for name, value in zip(names, position_rad):
            if name not in self.replay.last:
                self.replay.observe(name, math.degrees(value))

    def command_time(self, joint: str, start: float, end: float) -> float:
        """When the board acted on the first frame for ``joint`` in [start, end) (s, NaN if none)."""
        return next((r.t_command for r in self.ramps.get(joint, ())
                     if start <= r.t_command < end), math.nan)

    def arrival(self, joint: str, start: float, end: float, target_rad: float,
                t: np.ndarray, position_rad: np.ndarray) -> tuple[Arrival | None, float]:
        """(arrival, worst deviation of the samples from the ramp in deg) of ``joint`` at its
        target in the move [start, end); (None, NaN) when no ramp reaches the target."""
        target = math.degrees(target_rad)
        run = []
        for ramp in self.ramps.get(joint, ()):
            if ramp.t_command < start:
                continue
            if abs(ramp.target_deg - target) <= TARGET_MATCH_DEG:
                run.append(ramp)
            elif run:
                break   # the next target: this move's ramps are over
        if not run:
            return None, math.nan
        last = run[-1]
        deviation = _deviation(run, t, position_rad, end)
        if last.superseded:
            return Arrival(math.nan, math.nan, f'{BOARD_RAMP}: superseded before arrival'), deviation
        speed = last.speed_deg_s
        sigma = math.hypot(WIRE_START_SIGMA_S, last.sigma_s)
        method = BOARD_RAMP
        if not last.start_known and speed > 0:
            # Started from a measured angle: its resolution joins the uncertainty.
            sigma = math.hypot(sigma, math.radians(POSITION_RESOLUTION_DEG) /
                               math.radians(speed) / math.sqrt(12.0))
            method += ' (start measured)'
        return Arrival(last.t_arrival, sigma, method), deviation


def _write_time(label: str, origin_ns: int) -> tuple[float, float] | None:
    """(when the device got the bytes, 1σ) in s since the bag's start, from a
    'write_ns=before,after' label: the call's start (a long call is, as a rule, the writer
    preempted by the reader it woke, its bytes already handed over), 1σ a uniform over it."""
    if not label.startswith(contract.WRITE_LABEL_PREFIX):
        return None
    before, _, after = label[len(contract.WRITE_LABEL_PREFIX):].partition(',')
    try:
        b, a = int(before), int(after)
    except ValueError:
        return None
    if a < b:
        return None
    return (b - origin_ns) / 1e9, (a - b) / 1e9 / math.sqrt(12.0)


def _deviation(run: list[Any], t: np.ndarray, position_rad: np.ndarray, end: float) -> float:
    """Largest |measured - predicted| (deg) over the samples from the run's first command."""
    worst = 0.0
    k = 0
    for ts, p in zip(t, position_rad):
        if ts < run[0].t_command or ts >= end or not math.isfinite(p):
            continue
        while k + 1 < len(run) and run[k + 1].t_command <= ts:
            k += 1
        worst = max(worst, abs(math.degrees(p) - run[k].angle_at(float(ts))))
    return worst
