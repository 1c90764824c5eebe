"""The board simulator's model: wire timing, servo speed from Table 3 read backwards, replies."""

import pytest

from snake_servo_driver.sc16a import protocol
from snake_servo_driver.sc16a.protocol import ReplyDecoder
from snake_servo_driver.sim.sc16a_board import BoardModel, Faults

TAU = 10 / 9600


def test_frame_acts_after_its_wire_time_and_moves_at_table3_speed():
    m = BoardModel(baud=9600)
    m.feed(protocol.encode_position(1, 1202, 63), t=0.0)   # to +45° at 95 °/s
    m.advance(3.9 * TAU)
    assert not m.frames                                     # 4th byte not complete yet
    m.advance(1.0)
    (t_cmd, frame), = m.frames
    assert t_cmd == pytest.approx(4 * TAU)
    move = m.moves[0]
    assert move.speed_deg_s == 95.0
    assert move.t_arrival == pytest.approx(4 * TAU + 45 / 95)
    assert m.servos[1].angle_at(4 * TAU + 0.1) == pytest.approx(9.5)
    assert m.servos[1].angle_at(10.0) == 45.0


def test_slow_speed_value_and_back_to_back_bytes():
    m = BoardModel(baud=9600)
    m.feed(protocol.encode_position(1, 420, 10) + protocol.encode_position(2, 420, 30), t=0.0)
    m.advance(1.0)
    (t1, _), (t2, _) = m.frames
    assert t2 - t1 == pytest.approx(4 * TAU)   # the second frame waits for the first
    assert m.moves[0].speed_deg_s == 13.0      # value 10 -> 13 °/s
    assert m.moves[1].speed_deg_s == 43.0      # value 30 -> 43 °/s
    assert m.moves[0].t_arrival == pytest.approx(t1 + 45 / 13)


def test_new_frame_supersedes_a_move_from_where_the_servo_is():
    m = BoardModel(baud=9600)
    m.feed(protocol.encode_position(3, 1202, 63), t=0.0)
    m.advance(0.1)
    m.feed(protocol.encode_position(3, 811, 63), t=0.2)
    m.advance(0.3)
    first, second = m.moves
    assert first.superseded
    assert second.start_deg == pytest.approx(95 * (0.2 + 4 * TAU - 4 * TAU))


def test_reply_reports_position_with_wire_timing():
    m = BoardModel(baud=9600, initial_deg=-45.0)
    m.feed(protocol.encode_request(2), t=0.0)
    assert m.advance(1.9 * TAU) == b''          # the request is not complete yet
    head = m.advance(2 * TAU + 2.9 * TAU)       # reply bytes leave one by one
    assert len(head) == 2
    out = head + m.advance(2 * TAU + 3 * TAU)
    assert ReplyDecoder().feed(out) == [protocol.PositionReply(2, 420)]


def test_faults_mute_garbage_truncate():
    m = BoardModel(faults=Faults(mute=True))
    m.feed(protocol.encode_request(1) * 3, 0.0)
    assert m.advance(1.0) == b'' and len(m.requests) == 3
    m = BoardModel(faults=Faults(garbage_rate=1.0, truncate_rate=1.0), seed=3)
    m.feed(protocol.encode_request(1) * 20, 0.0)
    dec = ReplyDecoder()
    dec.feed(m.advance(1.0))
    assert dec.replies < 20 and dec.resyncs + dec.garbage_bytes > 0


def test_a_silent_channel_never_replies_and_the_others_do():
    m = BoardModel(faults=Faults(silent=frozenset({2})))
    m.feed(b''.join(protocol.encode_request(ch) for ch in (1, 2, 3, 4)), 0.0)
    dec = ReplyDecoder()
    replies = dec.feed(m.advance(1.0))
    assert sorted(r.channel for r in replies) == [1, 3, 4] and len(m.requests) == 4


def test_board_counts_its_input_errors():
    m = BoardModel()
    m.feed(b'\x01\x02' + protocol.encode_position(1, 811, 5)[:2] + protocol.encode_position(1, 811, 5), 0.0)
    m.advance(1.0)
    assert len(m.frames) == 1
    assert m.errors() == {'garbage_bytes': 2, 'resyncs': 1, 'invalid': 0}


def test_listener_hears_each_move_arrive_or_be_superseded():
    heard = []
    m = BoardModel(baud=9600, listener=lambda kind, item: heard.append((kind, item)))
    m.feed(protocol.encode_position(1, 1202, 10) + protocol.encode_position(2, 1202, 63), t=0.0)
    m.advance(0.5)   # channel 2 (45° at 95 °/s) has arrived, channel 1 (13 °/s) has not
    arrived = [mv for kind, mv in heard if kind == 'arrival']
    assert [(mv.channel, mv.superseded) for mv in arrived] == [(2, False)]
    assert arrived[0].t_arrival == pytest.approx(8 * TAU + 45 / 95)
    m.feed(protocol.encode_position(1, 811, 63), t=1.0)   # channel 1 turns back mid-move
    m.advance(2.0)
    arrived = [mv for kind, mv in heard if kind == 'arrival']
    assert [(mv.channel, mv.superseded) for mv in arrived] == [(2, False), (1, True), (1, False)]
    back = arrived[-1]
    assert back.t_arrival == pytest.approx(back.t_command + 13 / 95)   # from 13° (1 s at 13 °/s)
    assert [k for k, _ in heard].count('frame') == 3 and [k for k, _ in heard].count('move') == 3
    assert m.counts == {'frames': 3, 'moves': 3, 'requests': 0, 'arrivals': 2, 'superseded': 1}


def test_stores_stay_bounded_after_many_frames():
    m = BoardModel(baud=115200, history=50, rx_history_bytes=256)
    t = 0.0
    burst = b''.join(protocol.encode_position(ch, 811 + (ch * 37) % 300, 63) + protocol.encode_request(ch)
                     for ch in range(1, 5))
    for k in range(5000):
        m.feed(burst, t)
        t += 0.01
        m.advance(t)
    assert m.counts['frames'] == 20000 and m.counts['requests'] == 20000 and m.rx_total == 5000 * len(burst)
    assert len(m.frames) == len(m.moves) == len(m.requests) == len(m.rx_log) == 50
    assert 256 <= len(m.rx) <= 512 and bytes(m.rx).endswith(burst)
    assert len(m.servos) == 4 and len(m._running) <= 4
    assert not m._rx.pending and not m._tx.pending
    # The recent history is the latest: the last frames are the last burst's.
    assert [f.channel for _, f in list(m.frames)[-4:]] == [1, 2, 3, 4]
    # Defaults bound a model too.
    d = BoardModel()
    for k in range(3000):
        d.feed(protocol.encode_request(1), k * 0.01)
        d.advance(k * 0.01 + 0.005)
    assert len(d.requests) <= 1000 and d.counts['requests'] == 3000
