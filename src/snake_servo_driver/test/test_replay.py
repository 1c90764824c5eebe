"""replay: the driver's bytes replayed as the boards' own models move their servos (no I/O).

The same timed bytes go into the simulators' models (board_model.BoardModel, dxl_bus.DxlBus)
and into the replay; every arrival must agree to well under a microsecond, on both boards,
with writes that queue behind bytes still on the line, follow-up frames that change a
servo's speed on its way, and moves that supersede unfinished ones.
"""

from __future__ import annotations

import json
import random

import pytest

from snake_servo_driver.dynamixel import packet as dxl_packet
from snake_servo_driver.dynamixel import table as T
from snake_servo_driver.dynamixel.move import move_block
from snake_servo_driver.errors import ServoConfigurationError
from snake_servo_driver.sc16a import protocol
from snake_servo_driver.sc16a.calibration import PAPER_POSITION_TABLE, PAPER_SPEED_TABLE
from snake_servo_driver.sim import replay
from snake_servo_driver.sim.dynamixel_bus import DxlBus
from snake_servo_driver.sim.dynamixel_servo import DxlMove
from snake_servo_driver.sim.sc16a_board import BoardModel, Move

NAMES = ['joint_1', 'joint_2', 'joint_3', 'joint_4']
CHANNELS = [3, 1, 7, 2]   # not joint i = channel i: the map comes from the configuration


def _sc16a_config(baud: int) -> dict:
    return {'board': 'sc16a', 'baudrate': baud, 'sync_mode': 'synchronised',
            'joints': [{'name': n, 'channel': c, 'position': [list(p) for p in PAPER_POSITION_TABLE],
                        'speed': [list(p) for p in PAPER_SPEED_TABLE]}
                       for n, c in zip(NAMES, CHANNELS)]}


@pytest.mark.parametrize('baud', [9600, 115200])
def test_sc16a_replay_matches_the_board_model(baud: int) -> None:
    rng = random.Random(baud)
    done: list[Move] = []
    model = BoardModel(baud=baud, listener=lambda kind, item: done.append(item)
                       if kind == 'arrival' and isinstance(item, Move) else None)
    board = replay.replay_for(replay.parse_configuration(json.dumps(_sc16a_config(baud))))
    for name in NAMES:
        board.observe(name, 0.0)   # the model's servos start at 0°
    ramps = []
    t = 1.0
    for _ in range(40):
        # A burst of frames (and a request) for some channels, sometimes while the line is busy.
        chunk = b''.join(protocol.encode_position(c, rng.randrange(420, 1203), rng.randrange(1, 64))
                         for c in rng.sample(CHANNELS, rng.randrange(1, 5)))
        chunk += protocol.encode_request(rng.choice(CHANNELS))
        model.feed(chunk, t)
        model.advance(t)
        ramps += board.on_write(t, chunk)
        t += rng.choice([0.001, 0.01, 0.2, 0.6])
    model.advance(t + 10.0)
    by_channel = {c: n for n, c in zip(NAMES, CHANNELS)}
    truth = sorted((by_channel[m.channel], round(m.t_command, 9)) for m in done)
    assert len(ramps) == len(done) > 40
    for ramp in ramps:
        match = [m for m in done if by_channel[m.channel] == ramp.joint
                 and abs(m.t_command - ramp.t_command) < 1e-9]
        assert len(match) == 1, (ramp, truth[:5])
        move = match[0]
        assert ramp.superseded == move.superseded
        assert ramp.target_deg == pytest.approx(move.target_deg, abs=1e-9)
        assert ramp.start_deg == pytest.approx(move.start_deg, abs=1e-6)
        assert ramp.t_arrival == pytest.approx(move.t_arrival, abs=1e-7)


def _dxl_write(dxl_id: int, register: T.Register, value: int) -> bytes:
    params = bytes((register.address & 0xFF, register.address >> 8)) + T.encode_value(value, register.size)
    return dxl_packet.build_packet(dxl_id, dxl_packet.INST_WRITE, params)


@pytest.mark.parametrize('baud', [57600, 1_000_000])
def test_dynamixel_replay_matches_the_bus_model(baud: int) -> None:
    rng = random.Random(baud)
    ids = [4, 2, 9, 1]
    done: list[DxlMove] = []
    bus = DxlBus(ids=ids, baud=baud, listener=lambda kind, item: done.append(item)
                 if kind == 'arrival' and isinstance(item, DxlMove) else None)
    config = {'board': 'dynamixel', 'baudrate': baud, 'profile': 'time',
              'joints': [{'name': n, 'id': i, 'direction': d, 'zero_offset_deg': o}
                         for n, i, d, o in zip(NAMES, ids, [1, -1, 1, 1], [0.0, 5.0, -3.0, 0.0])]}
    board = replay.replay_for(replay.parse_configuration(json.dumps(config)))
    t = 0.5
    for dxl_id in ids:   # time-based profile, torque on, as the driver's start-up does
        for packet in (_dxl_write(dxl_id, T.DRIVE_MODE, T.DRIVE_MODE_TIME_BASED),
                       _dxl_write(dxl_id, T.TORQUE_ENABLE, 1)):
            bus.feed(packet, t)
            t += 0.01
            bus.advance(t)
    for name in NAMES:
        board.observe(name, 0.0)
    ramps = []
    for _ in range(30):
        blocks = {i: move_block(rng.choice([0, 20]), rng.randrange(50, 900), rng.randrange(1548, 2548))
                  for i in rng.sample(ids, rng.randrange(1, 5))}
        params = bytes((T.MOVE_BLOCK_ADDRESS & 0xFF, T.MOVE_BLOCK_ADDRESS >> 8,
                        T.MOVE_BLOCK_SIZE & 0xFF, T.MOVE_BLOCK_SIZE >> 8))
        params += b''.join(bytes((i,)) + block for i, block in blocks.items())
        chunk = dxl_packet.build_packet(T.BROADCAST_ID, dxl_packet.INST_SYNC_WRITE, params)
        bus.feed(chunk, t)
        bus.advance(t)
        ramps += board.on_write(t, chunk)
        t += rng.choice([0.002, 0.05, 0.3, 1.0])
    bus.advance(t + 10.0)
    name_of = dict(zip(ids, NAMES))
    moves = done   # the start-up writes move nothing
    assert len(ramps) == len(moves) > 30
    for ramp in ramps:
        match = [m for m in moves if name_of[m.dxl_id] == ramp.joint
                 and abs(m.t_command - ramp.t_command) < 1e-9]
        assert len(match) == 1, ramp
        assert ramp.superseded == match[0].superseded
        assert ramp.t_arrival == pytest.approx(match[0].t_arrival, abs=1e-7)


def test_a_bad_recorded_configuration_is_refused_with_the_reason() -> None:
    with pytest.raises(ServoConfigurationError, match='characters'):
        replay.parse_configuration('x' * (replay.MAX_CONFIGURATION_CHARS + 1))
    with pytest.raises(ServoConfigurationError, match='no board'):
        replay.parse_configuration('{"board": "pca9685"}')
    with pytest.raises(ServoConfigurationError, match='nested too deep'):
        replay.parse_configuration('{"board": ' * 5_000)
    with pytest.raises(ServoConfigurationError, match='expected an object'):
        replay.parse_configuration('["sc16a"]')
    with pytest.raises(ServoConfigurationError, match='baudrate'):
        replay.parse_configuration('{"board": "sc16a", "joints": [{"name": "joint_1"}]}')
    with pytest.raises(ServoConfigurationError, match='KeyError'):
        replay.replay_for(replay.parse_configuration(
            '{"board": "sc16a", "baudrate": 9600, "joints": [{"name": "joint_1"}]}'))
