"""Protocol 2.0 framing: the e-manual's example packets, ROBOTIS's CRC and stuffing, a decoder
that resynchronises on garbage with bounded memory."""

import random

import pytest
from dynamixel_sdk import PacketHandler

from snake_servo_driver.dynamixel import packet as pkt
from snake_servo_driver.dynamixel.packet import Packet, PacketDecoder
from snake_servo_driver.errors import DxlError

SDK = PacketHandler(2.0)

# docs/en/dxl/protocol2.md: the examples of Ping, Read, Write, Reboot, Sync Read and Sync Write.
EMANUAL = [
    ((1, pkt.INST_PING, b''), 'fffffd0001030001194e'),
    ((0xFE, pkt.INST_PING, b''), 'fffffd00fe0300013142'),
    ((1, pkt.INST_READ, bytes([0x84, 0, 4, 0])), 'fffffd0001070002840004001d15'),
    ((1, pkt.INST_WRITE, bytes([0x74, 0, 0, 2, 0, 0])), 'fffffd0001090003740000020000ca89'),
    ((1, pkt.INST_REBOOT, b''), 'fffffd00010300082f4e'),
    ((0xFE, pkt.INST_SYNC_READ, bytes([0x84, 0, 4, 0, 1, 2])), 'fffffd00fe090082840004000102cefa'),
    ((0xFE, pkt.INST_SYNC_WRITE, bytes([0x74, 0, 4, 0, 1, 0x96, 0, 0, 0, 2, 0xAA, 0, 0, 0])),
     'fffffd00fe11008374000400019600000002aa0000008287'),
]


@pytest.mark.parametrize('args,expected', EMANUAL)
def test_e_manual_instruction_packets(args, expected):
    assert pkt.build_packet(*args).hex() == expected


def test_e_manual_status_packets():
    assert pkt.build_status(1, 0, bytes([0x06, 0x04, 0x26])).hex() == 'fffffd000107005500060426655d'
    assert pkt.build_status(2, 0, bytes([0x06, 0x04, 0x26])).hex() == 'fffffd0002070055000604266f6d'
    assert pkt.build_status(1, 0, bytes([0xA6, 0, 0, 0])).hex() == 'fffffd000108005500a60000008cc0'
    assert pkt.build_status(2, 0, bytes([0x1F, 0x08, 0, 0])).hex() == 'fffffd0002080055001f080000babe'
    assert pkt.build_status(1, 0).hex() == 'fffffd000104005500a10c'


def test_crc_matches_robotis_sdk():
    rng = random.Random(1)
    for n in (0, 1, 2, 7, 100, 1000):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert pkt.crc16(data) == SDK.updateCRC(0, list(data), n)


def test_stuffing_matches_robotis_sdk_and_round_trips():
    rng = random.Random(2)
    for _ in range(300):
        params = bytes(rng.choice((0xFF, 0xFD, 0x00, rng.randrange(256))) for _ in range(rng.randrange(1, 40)))
        ours = pkt.build_packet(3, pkt.INST_WRITE, params)
        # The SDK's own stuffing and CRC of the same packet (txPacket without a port).
        raw = [0xFF, 0xFF, 0xFD, 0x00, 3, (len(params) + 3) & 0xFF, (len(params) + 3) >> 8, pkt.INST_WRITE,
               *params, 0, 0]
        raw = SDK.addStuffing(raw)
        total = (raw[5] | raw[6] << 8) + 7
        crc = SDK.updateCRC(0, raw, total - 2)
        raw[total - 2:total] = [crc & 0xFF, crc >> 8]
        assert ours == bytes(raw[:total])
        assert pkt.unstuff(pkt.stuff(params)) == params
        assert PacketDecoder().feed(ours) == [Packet(3, pkt.INST_WRITE, params)]


def test_stuffed_header_inside_parameters():
    params = bytes([0xFF, 0xFF, 0xFD, 0x01])
    assert pkt.stuff(params) == bytes([0xFF, 0xFF, 0xFD, 0xFD, 0x01])
    packet = pkt.build_packet(1, pkt.INST_WRITE, params)
    assert packet[5] == 3 + len(params) + 1   # the length counts the stuffed byte


def test_build_refuses_bad_id_and_size():
    with pytest.raises(DxlError, match='253'):
        pkt.build_packet(0xFD, pkt.INST_PING)
    with pytest.raises(DxlError, match='length'):
        pkt.build_packet(1, pkt.INST_WRITE, bytes(pkt.MAX_LENGTH))


def test_decoder_resyncs_after_garbage_and_split_feeds():
    packets = [pkt.build_packet(i, pkt.INST_READ, bytes([132, 0, 4, 0])) for i in (1, 2, 3)]
    garbage = [b'\xff', b'\xff\xff', b'\xff\xff\xfd', b'\xff\xff\xfd\xfd', b'\x01\x55\xfd', b'\xff\xff\xff']
    stream = garbage[0] + packets[0] + garbage[3] + garbage[5] + packets[1] + garbage[2] + garbage[4] + packets[2]
    for cut in range(len(stream)):
        dec = PacketDecoder()
        got = dec.feed(stream[:cut]) + dec.feed(stream[cut:])
        assert [p.dxl_id for p in got] == [1, 2, 3], cut
        assert all(p.crc_ok for p in got)


def test_decoder_flags_bad_crc_and_drops_bad_length():
    good = pkt.build_packet(1, pkt.INST_PING)
    bad = bytearray(good)
    bad[-1] ^= 1
    dec = PacketDecoder()
    got = dec.feed(bytes(bad) + good)
    assert [p.crc_ok for p in got] == [False, True] and dec.crc_errors == 1
    too_long = pkt.HEADER + bytes([1, 0xFF, 0xFF])
    too_short = pkt.HEADER + bytes([1, 2, 0])
    got = dec.feed(too_long + too_short + good)
    assert got == [Packet(1, pkt.INST_PING, b'')] and dec.bad_length == 2


def test_decoder_abandons_a_stalled_packet():
    good = pkt.build_packet(2, pkt.INST_PING)
    dec = PacketDecoder(gap_s=0.02)
    assert dec.feed(good[:6], t=0.0) == []
    assert dec.feed(good, t=1.0) == [Packet(2, pkt.INST_PING, b'')]
    assert dec.abandoned == 1


def test_decoder_memory_bounded_on_hostile_stream():
    rng = random.Random(3)
    dec = PacketDecoder()
    good = pkt.build_packet(1, pkt.INST_PING)
    seen = 0
    for i in range(20000):
        chunk = bytes(rng.choice((0xFF, 0xFD, 0x00, rng.randrange(256))) for _ in range(rng.randrange(1, 64)))
        for b in chunk + (good if i % 100 == 0 else b''):
            p = dec.feed_byte(b, 0.0)
            seen += p is not None and p.crc_ok and p.dxl_id == 1 and p.instruction == pkt.INST_PING
            assert len(dec._buf) <= pkt.PREFIX_BYTES + pkt.MAX_LENGTH
    # Garbage may swallow a following packet (as on a real bus), but most get through.
    assert seen >= 150
