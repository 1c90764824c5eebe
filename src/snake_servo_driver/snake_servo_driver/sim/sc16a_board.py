"""The SC16A board and its servos as a model in explicit time (no I/O): the board simulator's core.

Bytes fed in take their wire time (line.ByteLine: 10 bits each at the baud rate, back to
back while the line is busy); a frame acts when its last byte has arrived. Each servo moves at the speed
its frame commands (Table 3 read backwards) towards its target, within the servo's range
0–1463; arrival times are computed exactly, not sampled. Replies go out on the return wire
with the same byte timing. Faults (no reply, garbage, truncated replies) are switches.

Memory is bounded whatever the run's length: the model keeps only a recent history of what
it received (``history`` frames, moves and requests, ``rx_history_bytes`` bytes); whoever
needs everything (board_sim's event log and arrivals file) takes each event from
``listener`` as it happens and streams it out.
"""

from __future__ import annotations

import random
from collections import deque
from dataclasses import dataclass, field

from snake_servo_driver.sc16a import motion, protocol
from snake_servo_driver.sc16a.calibration import JointCalibration, joint_calibration
from snake_servo_driver.sim.line import ByteLine, Listener

POSITION_INITIAL = 811  # 0° by Table 2
HISTORY = 1000               # frames, moves and requests a model keeps by default
RX_HISTORY_BYTES = 1 << 16   # received bytes a model keeps by default


@dataclass(slots=True)
class Move:
    """One commanded move of a servo (times in the model's clock, seconds)."""

    channel: int
    t_command: float       # last byte of the frame arrived
    start_deg: float
    target_deg: float
    position: int          # commanded position value
    speed: int             # commanded speed value (0 is recorded but treated as fastest)
    speed_deg_s: float
    t_arrival: float       # when the servo reaches target_deg at that speed
    superseded: bool = False


# What the model tells its listener (line.Listener), as it happens: ('rx', (t, bytes)),
# ('frame', (t, frame)), ('move', Move), ('request', (t, channel)), and ('arrival', Move) once
# a move is over: when time passes its t_arrival, or when a newer frame supersedes it first
# (superseded=True).


@dataclass
class SimServo:
    """One servo: angle as a function of time from its latest move."""

    channel: int
    calibration: JointCalibration
    angle0_deg: float
    move: Move | None = None

    def angle_at(self, t: float) -> float:
        """Angle in degrees at time ``t`` (t not before the latest move's command)."""
        m = self.move
        if m is None:
            return self.angle0_deg
        if t >= m.t_arrival:
            return m.target_deg
        return motion.toward(m.start_deg, m.target_deg, motion.distance_deg(t - m.t_command, m.speed_deg_s))

    def value_at(self, t: float) -> int:
        """Position value the board reports at ``t``."""
        value = round(self.calibration.position.to_value(self.angle_at(t)))
        return min(max(value, protocol.POSITION_MIN), protocol.POSITION_MAX)


@dataclass
class Faults:
    """Fault switches of the simulated board."""

    mute: bool = False            # requests get no reply
    garbage_rate: float = 0.0     # probability a reply is preceded by 1-4 random bytes
    truncate_rate: float = 0.0    # probability a reply loses its last 1-2 bytes
    silent: frozenset[int] = frozenset()   # channels whose requests get no reply (a dead servo)


@dataclass
class BoardModel:
    """The board: byte timing, decoder, servos, replies and a bounded recent history."""

    baud: int = 9600
    initial_deg: float = 0.0
    calibration: JointCalibration = field(default_factory=lambda: joint_calibration('servo'))
    faults: Faults = field(default_factory=Faults)
    seed: int = 0
    history: int = HISTORY
    rx_history_bytes: int = RX_HISTORY_BYTES
    listener: Listener | None = None

    def __post_init__(self) -> None:
        if self.history < 1 or self.rx_history_bytes < 1:
            raise ValueError(f'history {self.history} and rx_history_bytes {self.rx_history_bytes} '
                             'must be at least 1')
        self._rx = ByteLine(self.baud)   # host -> board
        self._tx = ByteLine(self.baud)   # board -> host
        self.byte_s = self._rx.byte_s
        self.decoder = protocol.CommandDecoder()
        self.servos: dict[int, SimServo] = {}
        # The latest bytes received, in order: at most twice rx_history_bytes, cut back to
        # rx_history_bytes when full, so that trimming costs O(1) per byte. rx_total counts
        # every byte ever received.
        self.rx = bytearray()
        self.rx_total = 0
        self.rx_log: deque[tuple[float, bytes]] = deque(maxlen=self.history)   # (t fed, chunk)
        self.moves: deque[Move] = deque(maxlen=self.history)
        # (t last byte, frame)
        self.frames: deque[tuple[float, protocol.PositionFrame]] = deque(maxlen=self.history)
        self.requests: deque[tuple[float, int]] = deque(maxlen=self.history)
        self.counts = {'frames': 0, 'moves': 0, 'requests': 0, 'arrivals': 0, 'superseded': 0}
        self.replies_sent = 0
        self._running: dict[int, Move] = {}   # channel -> its move, until it arrives or is superseded
        self._rng = random.Random(self.seed)

    # ---- input ---------------------------------------------------------------------------
    def feed(self, data: bytes, t: float) -> None:
        """Bytes that reached the board's UART input at ``t`` (each then takes its wire time)."""
        if not data:
            return
        data = bytes(data)
        self.rx.extend(data)
        self.rx_total += len(data)
        if len(self.rx) > 2 * self.rx_history_bytes:
            del self.rx[:len(self.rx) - self.rx_history_bytes]
        self.rx_log.append((t, data))
        self._emit('rx', (t, data))
        self._rx.send(data, t)

    def advance(self, t: float) -> bytes:
        """Act on every byte complete by ``t``; returns reply bytes whose wire time ended by ``t``."""
        for t_byte, b in self._rx.due(t):
            item = self.decoder.feed_byte(b)
            if isinstance(item, protocol.PositionFrame):
                self._command(item, t_byte)
            elif isinstance(item, protocol.PositionRequest):
                self._request(item.channel, t_byte)
        self._report_arrivals(t)
        return self._tx.take(t)

    def next_event_time(self) -> float | None:
        """Time of the next byte completion in either direction (None if idle)."""
        times = [x for x in (self._rx.next_time(), self._tx.next_time()) if x is not None]
        return min(times) if times else None

    def rx_backlog_s(self, t: float) -> float:
        """Wire time (s) still needed at ``t`` for the bytes received so far (0 when idle)."""
        return self._rx.backlog_s(t)

    # ---- behaviour -----------------------------------------------------------------------
    def servo(self, channel: int) -> SimServo:
        """The servo on ``channel`` (created at the initial angle on first use)."""
        if channel not in self.servos:
            self.servos[channel] = SimServo(channel, self.calibration, self.initial_deg)
        return self.servos[channel]

    def _emit(self, kind: str, item: object) -> None:
        if self.listener is not None:
            self.listener(kind, item)

    def _report_arrivals(self, t: float) -> None:
        for ch in [ch for ch, mv in self._running.items() if mv.t_arrival <= t]:
            self._finish_move(self._running.pop(ch))

    def _finish_move(self, move: Move) -> None:
        self.counts['superseded' if move.superseded else 'arrivals'] += 1
        self._emit('arrival', move)

    def _command(self, frame: protocol.PositionFrame, t: float) -> None:
        self.frames.append((t, frame))
        self.counts['frames'] += 1
        self._emit('frame', (t, frame))
        servo = self.servo(frame.channel)
        start = servo.angle_at(t)
        previous = self._running.pop(frame.channel, None)
        if previous is not None:
            previous.superseded = previous.t_arrival > t
            self._finish_move(previous)
        target = self.calibration.angle_deg(frame.position)
        # Speed 0 is "no speed control": the servo runs flat out (and would oscillate).
        speed_deg_s = self.calibration.speed_deg_s(frame.speed if frame.speed else protocol.SPEED_MAX)
        move = Move(frame.channel, t, start, target, frame.position, frame.speed, speed_deg_s,
                    t + motion.travel_s(abs(target - start), speed_deg_s))
        servo.move = move
        self.moves.append(move)
        self.counts['moves'] += 1
        self._emit('move', move)
        self._running[frame.channel] = move

    def _request(self, channel: int, t: float) -> None:
        self.requests.append((t, channel))
        self.counts['requests'] += 1
        self._emit('request', (t, channel))
        if self.faults.mute or channel in self.faults.silent:
            return
        reply = bytearray(protocol.encode_reply(channel, self.servo(channel).value_at(t)))
        if self.faults.garbage_rate and self._rng.random() < self.faults.garbage_rate:
            reply[:0] = bytes(self._rng.randrange(256) for _ in range(self._rng.randint(1, 4)))
        if self.faults.truncate_rate and self._rng.random() < self.faults.truncate_rate:
            del reply[-self._rng.randint(1, 2):]
        self.replies_sent += 1
        self._tx.send(bytes(reply), t)

    def reset_line(self) -> None:
        """Drop bytes in flight both ways (the port went away)."""
        self._rx.clear()
        self._tx.clear()
        self.decoder.reset()

    # ---- state for tests -----------------------------------------------------------------
    def angles_deg(self, t: float) -> dict[int, float]:
        """Angle of every servo that exists, at ``t``."""
        return {ch: s.angle_at(t) for ch, s in sorted(self.servos.items())}

    def errors(self) -> dict[str, int]:
        """Decoder error counters of the board's input."""
        d = self.decoder
        return {'garbage_bytes': d.garbage_bytes, 'resyncs': d.resyncs, 'invalid': d.invalid}
