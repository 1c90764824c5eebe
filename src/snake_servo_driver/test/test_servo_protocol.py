"""SC16A frames: known bytes, full round trips, and decoders resynchronising on bit 6."""

import random

import pytest

from snake_servo_driver.common import wire
from snake_servo_driver.errors import ProtocolError
from snake_servo_driver.sc16a import protocol
from snake_servo_driver.sc16a.protocol import (CommandDecoder, PositionFrame, PositionReply,
                                         PositionRequest, ReplyDecoder)


def test_known_frame_bytes():
    assert protocol.encode_position(1, 811, 63) == bytes([0x41, 0x0C, 0x2B, 0x3F])
    assert protocol.encode_position(32, 1463, 1) == bytes([0x60, 0x16, 0x37, 0x01])
    assert protocol.encode_request(4) == bytes([0x40, 0x44])
    assert protocol.encode_reply(2, 420) == bytes([0x42, 0x06, 0x24])


@pytest.mark.parametrize('args', [(0, 811, 10), (33, 811, 10), (1, -1, 10), (1, 1464, 10),
                                  (1, 811, 0), (1, 811, 64), (1, 811.5, 10), (True, 811, 10)])
def test_encoder_refuses_out_of_range(args):
    with pytest.raises(ProtocolError):
        protocol.encode_position(*args)


def test_wire_time():
    assert wire.wire_time_s(4, 9600) == pytest.approx(4.1667e-3, rel=1e-4)
    assert wire.wire_time_s(16, 9600) == pytest.approx(16.667e-3, rel=1e-4)


def test_round_trip_every_channel_position_speed():
    dec = CommandDecoder()
    rdec = ReplyDecoder()
    stream = bytearray()
    expected = []
    replies = bytearray()
    expected_replies = []
    for ch in range(1, 33):
        for pos in range(0, 1464):
            speed = 1 + (pos + ch) % 63
            stream += protocol.encode_position(ch, pos, speed)
            expected.append(PositionFrame(ch, pos, speed))
            replies += protocol.encode_reply(ch, pos)
            expected_replies.append(PositionReply(ch, pos))
        stream += protocol.encode_request(ch)
        expected.append(PositionRequest(ch))
    for speed in range(1, 64):
        stream += protocol.encode_position(7, 100, speed)
        expected.append(PositionFrame(7, 100, speed))
    assert dec.feed(bytes(stream)) == expected
    assert rdec.feed(bytes(replies)) == expected_replies
    assert (dec.resyncs, dec.garbage_bytes, dec.invalid) == (0, 0, 0)
    assert (rdec.resyncs, rdec.garbage_bytes, rdec.invalid) == (0, 0, 0)


def test_reply_decoder_any_split():
    data = b''.join(protocol.encode_reply(ch, 100 * ch) for ch in range(1, 9))
    want = [PositionReply(ch, 100 * ch) for ch in range(1, 9)]
    rng = random.Random(1)
    for _ in range(200):
        dec = ReplyDecoder()
        cuts = sorted(rng.sample(range(1, len(data)), rng.randint(1, 10)))
        got = []
        for a, b in zip([0] + cuts, cuts + [len(data)]):
            got += dec.feed(data[a:b])
        assert got == want


def test_reply_decoder_resyncs_after_garbage_and_cut_frames():
    dec = ReplyDecoder()
    good = protocol.encode_reply(3, 811)
    data = (b'\x00\x15\xff' + good + good[:2] + good + b'\x80' + good[:1] + good)
    assert dec.feed(data) == [PositionReply(3, 811)] * 3
    assert dec.resyncs == 2           # the two cut replies
    assert dec.garbage_bytes == 3 + 1  # leading noise and the stray 0x80


def test_reply_decoder_truncated_tail_waits_then_resyncs():
    dec = ReplyDecoder()
    reply = protocol.encode_reply(5, 1000)
    assert dec.feed(reply[:2]) == []
    assert dec.pending == 2
    assert dec.feed(reply) == [PositionReply(5, 1000)]
    assert dec.resyncs == 1


def test_reply_decoder_rejects_impossible_fields():
    dec = ReplyDecoder()
    assert dec.feed(bytes([0x41, 0x3F, 0x3F])) == []   # position 4095 > 1463
    assert dec.feed(bytes([0x40, 0x01, 0x01])) == []   # channel 0
    assert dec.invalid == 2


def test_command_decoder_garbage_and_cuts():
    # (A bare 0x40 marker directly followed by a frame's first byte reads as a request:
    # the protocol cannot tell them apart, so that case is not a resync.)
    dec = CommandDecoder()
    frame = protocol.encode_position(2, 500, 30)
    req = protocol.encode_request(2)
    data = b'\x01\x02' + frame[:3] + frame + req[:1] + b'\x05' + frame + b'\xc0' + req + b'\x40\x05' + frame
    assert dec.feed(data) == [PositionFrame(2, 500, 30), PositionFrame(2, 500, 30),
                              PositionRequest(2), PositionFrame(2, 500, 30)]
    assert dec.resyncs == 3
    # Leading noise, the data byte after a bare marker, 0xC0, the 0x05 after 0x40.
    assert dec.garbage_bytes == 2 + 1 + 1 + 1


def test_random_noise_never_crashes_and_good_frames_after_it_decode():
    rng = random.Random(7)
    for _ in range(50):
        dec = ReplyDecoder()
        dec.feed(bytes(rng.randrange(256) for _ in range(rng.randint(0, 50))))
        assert dec.feed(protocol.encode_reply(9, 1234)) == [PositionReply(9, 1234)]
