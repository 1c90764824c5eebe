"""The simulated bus in explicit time: who answers what, when (wire timing), faults, Reboot."""

import pytest

from snake_servo_driver.dynamixel import packet as pkt
from snake_servo_driver.dynamixel import table as tbl
from snake_servo_driver.dynamixel.packet import PacketDecoder
from snake_servo_driver.sim.dynamixel_bus import DxlBus, DxlFaults

BAUD = 57600
BYTE_S = 10 / BAUD
DELAY_S = 250 * 2e-6      # factory Return Delay Time


def exchange(bus, packet, t):
    """Feed ``packet`` at ``t``; (status packets, time each one's last byte left) until idle."""
    bus.feed(packet, t)
    end = t + len(packet) * bus.byte_s
    bus.advance(end)   # the instruction acts; its status packets are still on the wire
    timed = list(bus._tx.pending)
    bus.advance(end + 10.0)
    dec = PacketDecoder()
    out = []
    for tb, b in timed:
        p = dec.feed_byte(b, tb)
        if p is not None:
            out.append((p, tb))
    return out


def write(dxl_id, register, value):
    return pkt.build_packet(dxl_id, pkt.INST_WRITE, tbl.encode_value(register.address, 2)
                            + tbl.encode_value(value, register.size))


def read(dxl_id, register):
    return pkt.build_packet(dxl_id, pkt.INST_READ, tbl.encode_value(register.address, 2)
                            + tbl.encode_value(register.size, 2))


def test_ping_answers_after_return_delay_and_wire_time():
    bus = DxlBus(baud=BAUD)
    ping = pkt.build_packet(2, pkt.INST_PING)
    [(status, t_end)] = exchange(bus, ping, 1.0)
    assert (status.dxl_id, status.instruction, status.params) == (2, pkt.INST_STATUS, bytes([0, 0x24, 0x04, 46]))
    assert t_end == pytest.approx(1.0 + len(ping) * BYTE_S + DELAY_S + 14 * BYTE_S)


def test_broadcast_ping_answers_in_id_order_back_to_back():
    bus = DxlBus([4, 1, 3], baud=BAUD)
    got = exchange(bus, pkt.build_packet(tbl.BROADCAST_ID, pkt.INST_PING), 0.0)
    assert [p.dxl_id for p, _ in got] == [1, 3, 4]
    for (_, a), (_, b) in zip(got, got[1:]):
        assert b - a == pytest.approx(DELAY_S + 14 * BYTE_S)


def test_status_return_level_and_broadcast():
    bus = DxlBus(baud=BAUD)
    assert exchange(bus, write(1, tbl.STATUS_RETURN_LEVEL, 1), 0.0) == []   # the new level applies
    assert exchange(bus, write(1, tbl.LED, 1), 1.0) == []                    # level 1: no Write status
    assert exchange(bus, read(1, tbl.LED), 2.0)[0][0].params == b'\x00\x01'
    assert exchange(bus, write(1, tbl.STATUS_RETURN_LEVEL, 0), 3.0) == []
    assert exchange(bus, read(1, tbl.LED), 4.0) == []                        # level 0: Ping only
    assert len(exchange(bus, pkt.build_packet(1, pkt.INST_PING), 5.0)) == 1
    assert exchange(bus, write(tbl.BROADCAST_ID, tbl.LED, 1), 6.0) == []
    assert all(s.get('LED') == 1 for s in bus.servos)
    assert exchange(bus, read(tbl.BROADCAST_ID, tbl.LED), 7.0) == []


def test_errors_in_status_packets():
    bus = DxlBus(baud=BAUD)
    assert exchange(bus, write(1, tbl.TORQUE_ENABLE, 1), 0.0)[0][0].params == b'\x00'
    assert exchange(bus, write(1, tbl.ID, 9), 0.1)[0][0].params == bytes([tbl.ERR_ACCESS])
    assert exchange(bus, pkt.build_packet(1, 0x8A, b''), 0.2)[0][0].params == bytes([tbl.ERR_INSTRUCTION])
    assert exchange(bus, pkt.build_packet(1, pkt.INST_READ, b'\x84\x00'), 0.3)[0][0].params == \
        bytes([tbl.ERR_DATA_LENGTH])
    bad = bytearray(pkt.build_packet(1, pkt.INST_PING))
    bad[-2] ^= 0xFF
    assert exchange(bus, bytes(bad), 0.4)[0][0].params == bytes([tbl.ERR_CRC])
    bus.servo(1).inject_hardware_error(tbl.HW_ERROR_OVERHEATING, 0.5)
    [(status, _)] = exchange(bus, read(1, tbl.HARDWARE_ERROR_STATUS), 0.6)
    assert status.params == bytes([tbl.STATUS_ALERT, tbl.HW_ERROR_OVERHEATING])


def test_sync_read_answers_in_list_order_each_after_the_previous():
    bus = DxlBus(baud=BAUD)
    params = tbl.encode_value(tbl.PRESENT_POSITION.address, 2) + tbl.encode_value(4, 2) + bytes([3, 1, 4])
    got = exchange(bus, pkt.build_packet(tbl.BROADCAST_ID, pkt.INST_SYNC_READ, params), 0.0)
    assert [p.dxl_id for p, _ in got] == [3, 1, 4]
    assert all(p.params == b'\x00' + tbl.encode_value(2048, 4) for p, _ in got)
    for (_, a), (_, b) in zip(got, got[1:]):
        assert b - a == pytest.approx(DELAY_S + 15 * BYTE_S)


def test_sync_write_starts_every_servo_in_the_same_instant():
    bus = DxlBus(baud=BAUD)
    moves = []
    bus.listener = lambda kind, item: moves.append(item) if kind == 'arrival' else None
    exchange(bus, write(tbl.BROADCAST_ID, tbl.DRIVE_MODE, tbl.DRIVE_MODE_TIME_BASED), 0.0)
    exchange(bus, write(tbl.BROADCAST_ID, tbl.TORQUE_ENABLE, 1), 0.1)
    body = b''
    for i, goal in ((1, 1000), (2, 2000), (3, 3000), (4, 4000)):
        body += bytes([i]) + b''.join(tbl.encode_value(v, 4) for v in (100, 500, goal))
    packet = pkt.build_packet(tbl.BROADCAST_ID, pkt.INST_SYNC_WRITE,
                              tbl.encode_value(tbl.MOVE_BLOCK_ADDRESS, 2) + tbl.encode_value(12, 2) + body)
    assert exchange(bus, packet, 1.0) == []
    t_cmd = 1.0 + len(packet) * BYTE_S
    assert [(m.dxl_id, m.goal_position) for m in moves] == [(1, 1000), (2, 2000), (3, 3000), (4, 4000)]
    assert [m.t_command for m in moves] == pytest.approx([t_cmd] * 4)
    assert [m.t_arrival for m in moves] == pytest.approx([t_cmd + 0.5] * 4)
    assert len({m.t_arrival for m in moves}) == 1


def test_reboot_answers_then_is_deaf_for_boot_time():
    bus = DxlBus(baud=BAUD, boot_s=0.05)
    bus.servo(2).inject_hardware_error(tbl.HW_ERROR_OVERLOAD, 0.0)
    [(status, t_end)] = exchange(bus, pkt.build_packet(2, pkt.INST_REBOOT), 1.0)
    assert status.params == bytes([tbl.STATUS_ALERT])
    assert exchange(bus, pkt.build_packet(2, pkt.INST_PING), t_end + 0.01) == []
    [(status, _)] = exchange(bus, pkt.build_packet(2, pkt.INST_PING), t_end + 0.06)
    assert status.params[0] == 0 and bus.servo(2).hardware_error == 0


def test_faults_silent_and_bad_crc():
    bus = DxlBus(baud=BAUD, faults=DxlFaults(silent={2}, bad_crc={3}))
    assert exchange(bus, pkt.build_packet(2, pkt.INST_PING), 0.0) == []
    [(status, _)] = exchange(bus, pkt.build_packet(3, pkt.INST_PING), 1.0)
    assert status.dxl_id == 3 and not status.crc_ok


def test_new_id_and_new_baud_rate():
    bus = DxlBus(baud=BAUD)
    exchange(bus, write(1, tbl.ID, 9), 0.0)
    assert exchange(bus, pkt.build_packet(1, pkt.INST_PING), 1.0) == []
    assert exchange(bus, pkt.build_packet(9, pkt.INST_PING), 2.0)[0][0].dxl_id == 9
    exchange(bus, write(9, tbl.BAUD_RATE, 3), 3.0)          # now listens at 1 Mbps, not this bus
    assert exchange(bus, pkt.build_packet(9, pkt.INST_PING), 4.0) == []


def test_hostile_input_never_raises_and_the_bus_recovers():
    import random
    rng = random.Random(5)
    bus = DxlBus(baud=1_000_000)
    t = 0.0
    instructions = (pkt.INST_PING, pkt.INST_READ, pkt.INST_WRITE, pkt.INST_REBOOT, pkt.INST_SYNC_READ,
                    pkt.INST_SYNC_WRITE, 0x04, 0x06, 0x8A, 0x92, 0x55)
    for _ in range(3000):
        kind = rng.random()
        if kind < 0.3:
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 80)))
        else:
            # Well-framed packets with random contents: any ID, instruction, address, length.
            params = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 40)))
            if rng.random() < 0.5 and len(params) >= 4:
                params = tbl.encode_value(rng.randrange(0, 160), 2) + params[2:]
            data = pkt.build_packet(rng.choice((1, 2, 3, 4, 5, 0xFE)), rng.choice(instructions), params)
        bus.feed(data, t)
        t += len(data) * 10 / 1_000_000 + rng.random() * 1e-3
        bus.advance(t)
    assert bus.decoder.garbage_bytes > 0 and bus.counts['packets'] > 1000
    # Whatever the fuzz left behind (IDs, baud codes, levels), a factory-fresh servo answers.
    fresh = DxlBus([7], baud=1_000_000)
    fresh.feed(b'\xff\xfd' * 5000, 0.0)
    got = exchange(fresh, pkt.build_packet(7, pkt.INST_PING), 1.0)
    assert [p.dxl_id for p, _ in got] == [7]
