"""dxl_sim as a process, driven by ROBOTIS's own dynamixel_sdk (PortHandler, PacketHandler 2.0,
GroupSyncWrite, GroupSyncRead): the simulator checked against the reference client.

The SDK times out 34 ms after the expected reply (its LATENCY_TIMER) and busy-waits; on a
loaded machine a healthy exchange can miss that, so calls that must succeed are retried
until a deadline, and calls that must fail are checked never to succeed.
"""

import os
import signal
import time

import pytest
from dynamixel_sdk import (COMM_RX_CORRUPT, COMM_RX_TIMEOUT, COMM_SUCCESS, GroupSyncRead,
                           GroupSyncWrite, PacketHandler, PortHandler)
from snake_msgs_py.testing import wait_until

from snake_servo_driver.dynamixel import table as tbl
from snake_servo_driver.sim.dynamixel_sim import DXL_ARRIVALS_HEADER
from snake_servo_driver.sim.pty import read_arrivals, read_events

BAUD = 57600
DEADLINE_S = 20.0
TRANSIENT = (COMM_RX_TIMEOUT, COMM_RX_CORRUPT)


def until_ok(call, *args):
    """``call(*args)`` (an SDK call returning (..., result, error) or result) until COMM_SUCCESS."""
    deadline = time.monotonic() + DEADLINE_S
    while True:
        out = call(*args)
        result = out if isinstance(out, int) else out[-2]
        if result == COMM_SUCCESS or result not in TRANSIENT or time.monotonic() > deadline:
            assert result == COMM_SUCCESS, f'{call.__name__}{args[1:]} gave {result}'
            return out


class Bus:
    """An SDK port on a dxl_sim process."""

    def __init__(self, path: str) -> None:
        self.port = PortHandler(path)
        assert self.port.setBaudRate(BAUD)
        self.ph = PacketHandler(2.0)

    def close(self) -> None:
        self.port.closePort()


@pytest.fixture
def dxl(processes):
    """Start dxl_sim with the given options; (process, Bus)."""
    buses = []

    def start(*args: str):
        proc, path = processes.dxl_sim(dict(os.environ), '--baud', str(BAUD), *args)
        bus = Bus(path)
        buses.append(bus)
        return proc, bus
    yield start
    for b in buses:
        b.close()


def test_ping_read_write_through_the_sdk(dxl):
    proc, b = dxl('--ids', '1-3')
    port, ph = b.port, b.ph
    for i in (1, 2, 3):
        model, _, error = until_ok(ph.ping, port, i)
        assert (model, error) == (1060, 0)
    assert ph.ping(port, 7)[1] == COMM_RX_TIMEOUT
    found = wait_until(lambda: (r := ph.broadcastPing(port))[1] == COMM_SUCCESS and r[0], DEADLINE_S,
                       'a broadcast ping')
    assert found == {1: [1060, 46], 2: [1060, 46], 3: [1060, 46]}
    # 1, 2 and 4-byte registers, EEPROM while torque is off.
    assert until_ok(ph.write2ByteTxRx, port, 2, tbl.MAX_VOLTAGE_LIMIT.address, 130)[1] == 0
    assert until_ok(ph.read2ByteTxRx, port, 2, tbl.MAX_VOLTAGE_LIMIT.address)[:1] == (130,)
    assert until_ok(ph.write4ByteTxRx, port, 2, tbl.MAX_POSITION_LIMIT.address, 2560)[1] == 0
    assert until_ok(ph.write1ByteTxRx, port, 2, tbl.TORQUE_ENABLE.address, 1)[1] == 0
    assert until_ok(ph.read1ByteTxRx, port, 2, tbl.TORQUE_ENABLE.address)[::2] == (1, 0)
    assert until_ok(ph.read4ByteTxRx, port, 2, tbl.PRESENT_POSITION.address)[::2] == (2048, 0)
    # The servo's own refusals, in the SDK's error numbers.
    assert until_ok(ph.write1ByteTxRx, port, 2, tbl.ID.address, 9)[1] == tbl.ERR_ACCESS
    assert until_ok(ph.write4ByteTxRx, port, 2, tbl.GOAL_POSITION.address, 3000)[1] == tbl.ERR_DATA_LIMIT
    assert 'limit' in ph.getRxPacketError(tbl.ERR_DATA_LIMIT)
    assert until_ok(ph.write4ByteTxRx, port, 2, tbl.GOAL_POSITION.address, 2500)[1] == 0
    assert proc.stop(signal.SIGTERM) == 0


def test_sync_write_time_based_moves_arrive_together(dxl, tmp_path):
    arrivals = tmp_path / 'arrivals.csv'
    proc, b = dxl('--ids', '1-4', '--arrivals', str(arrivals))
    port, ph = b.port, b.ph
    ids = (1, 2, 3, 4)
    for i in ids:
        until_ok(ph.write1ByteTxRx, port, i, tbl.DRIVE_MODE.address, tbl.DRIVE_MODE_TIME_BASED)
        until_ok(ph.write1ByteTxRx, port, i, tbl.TORQUE_ENABLE.address, 1)
    goals = {1: 1024, 2: 2100, 3: 3000, 4: 2048 + 700}
    move_ms, ramp_ms = 400, 100
    sw = GroupSyncWrite(port, ph, tbl.MOVE_BLOCK_ADDRESS, tbl.MOVE_BLOCK_SIZE)
    for i, g in goals.items():
        assert sw.addParam(i, list(b''.join(tbl.encode_value(v, 4) for v in (ramp_ms, move_ms, g))))
    sent_ns = time.time_ns()
    assert sw.txPacket() == COMM_SUCCESS
    start, size = tbl.MOVING.address, tbl.PRESENT_POSITION.end - tbl.MOVING.address
    sr = GroupSyncRead(port, ph, start, size)
    for i in ids:
        assert sr.addParam(i)

    def stopped():
        if sr.txRxPacket() != COMM_SUCCESS:
            return False
        return all(sr.isAvailable(i, start, size) and sr.getData(i, tbl.MOVING.address, 1) == 0 for i in ids)
    wait_until(stopped, DEADLINE_S, 'every servo to stop moving')
    assert {i: sr.getData(i, tbl.PRESENT_POSITION.address, 4) for i in ids} == goals
    rows = wait_until(lambda: len(r := read_arrivals(arrivals)) == 4 and r, DEADLINE_S, 'four arrivals')
    assert arrivals.read_text().splitlines()[0] == ','.join(DXL_ARRIVALS_HEADER)
    assert {r['id']: r['goal_position'] for r in rows} == goals
    # One Sync Write: one command instant, one arrival instant, exactly the move time later.
    assert len({r['command_time_ns'] for r in rows}) == 1
    assert len({r['arrival_time_ns'] for r in rows}) == 1
    r = rows[0]
    assert r['command_time_ns'] > sent_ns
    assert abs(r['arrival_time_ns'] - r['command_time_ns'] - move_ms * 1e6) <= 2
    assert all((x['time_based'], x['profile_velocity'], x['profile_acceleration'], x['superseded'])
               == (1, move_ms, ramp_ms, 0) for x in rows)
    assert proc.stop() == 0


def test_faults_seen_by_the_sdk(dxl):
    proc, b = dxl('--ids', '1-4', '--silent', '2', '--bad-crc', '3', '--hw-error', '4:overload')
    port, ph = b.port, b.ph
    until_ok(ph.ping, port, 1)
    assert ph.ping(port, 2)[1] == COMM_RX_TIMEOUT
    crc = []
    wait_until(lambda: crc.append(ph.ping(port, 3)[1]) or COMM_RX_CORRUPT in crc, DEADLINE_S, 'a corrupt reply')
    assert COMM_SUCCESS not in crc
    _, _, error = until_ok(ph.ping, port, 4)
    assert error & tbl.STATUS_ALERT
    hw, _, error = until_ok(ph.read1ByteTxRx, port, 4, tbl.HARDWARE_ERROR_STATUS.address)
    assert tbl.decode_hardware_error(hw) == ('overload error',) and error == tbl.STATUS_ALERT
    # Torque stays off after the shutdown; Reboot clears it.
    until_ok(ph.write1ByteTxRx, port, 4, tbl.TORQUE_ENABLE.address, 1)
    assert until_ok(ph.read1ByteTxRx, port, 4, tbl.TORQUE_ENABLE.address)[0] == 0
    until_ok(ph.reboot, port, 4)
    wait_until(lambda: ph.ping(port, 4)[1] == COMM_SUCCESS, DEADLINE_S, 'servo 4 back from reboot')
    assert until_ok(ph.read1ByteTxRx, port, 4, tbl.HARDWARE_ERROR_STATUS.address)[::2] == (0, 0)
    assert until_ok(ph.write1ByteTxRx, port, 4, tbl.TORQUE_ENABLE.address, 1)[1] == 0
    assert until_ok(ph.read1ByteTxRx, port, 4, tbl.TORQUE_ENABLE.address)[0] == 1
    # A Sync Read stops at the silent servo.
    sr = GroupSyncRead(port, ph, tbl.PRESENT_POSITION.address, 4)
    for i in (1, 2):
        sr.addParam(i)
    assert sr.txRxPacket() == COMM_RX_TIMEOUT
    assert proc.stop() == 0


def test_link_port_drop_and_fault_toggle_signals(dxl, tmp_path):
    link, events = tmp_path / 'dxl', tmp_path / 'events.jsonl'
    proc, b = dxl('--link', str(link), '--events', str(events), '--silent', '1', '--fault-after', '3600',
                  '--down-s', '0.2')
    until_ok(b.ph.ping, b.port, 1)                    # faults not armed yet
    def faults():
        return [e['on'] for e in read_events(events) if e['kind'] == 'faults']
    os.kill(proc.proc.pid, signal.SIGUSR2)
    wait_until(lambda: faults() == [True], DEADLINE_S, 'the faults to come on')
    assert b.ph.ping(b.port, 1)[1] == COMM_RX_TIMEOUT
    os.kill(proc.proc.pid, signal.SIGUSR2)
    wait_until(lambda: faults() == [True, False], DEADLINE_S, 'the faults to go off')
    until_ok(b.ph.ping, b.port, 1)
    b.close()
    os.kill(proc.proc.pid, signal.SIGUSR1)
    opened = wait_until(lambda: len(o := [e for e in read_events(events) if e['kind'] in ('open', 'close')]) == 3
                        and o, DEADLINE_S, 'the port to drop and come back')
    assert [e['kind'] for e in opened] == ['open', 'close', 'open']
    path = wait_until(lambda: link.exists() and os.readlink(link), DEADLINE_S, 'the link to the new port')
    assert path == opened[2]['path']
    b2 = Bus(path)
    try:
        until_ok(b2.ph.ping, b2.port, 2)
    finally:
        b2.close()
    assert proc.stop(signal.SIGTERM) == 0
    assert not link.exists()
