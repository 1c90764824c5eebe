"""board_sim as a process: the --arrivals ground truth, in the bags' epoch."""

import os
import time

from snake_msgs_py.testing import wait_until

from snake_servo_driver.sc16a import protocol
from snake_servo_driver.sim.pty import read_arrivals
from snake_servo_driver.sim.sc16a_sim import ARRIVALS_HEADER

TAU_NS = 10 / 9600 * 1e9   # one byte on the wire at 9600 baud


def test_arrivals_file_gives_exact_arrival_in_epoch_ns(processes, tmp_path):
    out = tmp_path / 'arrivals.csv'
    sim, path = processes.board_sim(dict(os.environ), '--arrivals', str(out))
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
    try:
        before_ns = time.time_ns()
        # Channel 1: 0° -> +45° at speed 63 (95 °/s). Channel 2: -> +45° at 13 °/s, then at
        # once back to 0° at 95 °/s, so its first move is superseded.
        os.write(fd, protocol.encode_position(1, 1202, 63) + protocol.encode_position(2, 1202, 10)
                 + protocol.encode_position(2, 811, 63))
        rows = wait_until(lambda: len(r := read_arrivals(out)) == 3 and r, 30, 'three arrival rows')
        seen_ns = time.time_ns()
    finally:
        os.close(fd)
    assert out.read_text().splitlines()[0] == ','.join(ARRIVALS_HEADER)
    by = {(r['channel'], r['position'], r['speed']): r for r in rows}
    one, slow, back = by[(1, 1202, 63)], by[(2, 1202, 10)], by[(2, 811, 63)]
    # The clock is the epoch: each command lands after we wrote it, each arrival before we read it.
    for r in rows:
        assert before_ns < r['command_time_ns'] < seen_ns
    assert one['arrival_time_ns'] < seen_ns and back['arrival_time_ns'] < seen_ns
    # Arrival = command + distance / speed, to the nanosecond of rounding (the difference of
    # the two epoch times first: a float near 1.8e18 ns holds only every 256th nanosecond).
    assert abs((one['arrival_time_ns'] - one['command_time_ns']) - 45 / 95 * 1e9) <= 2
    assert one['superseded'] == 0
    assert slow['superseded'] == 1 and slow['arrival_time_ns'] is None
    # Frames follow each other by at least their 4 bytes of wire time (more if the board read
    # the write in two pieces); the servo turned back from where 13 °/s had taken it by then.
    assert slow['command_time_ns'] - one['command_time_ns'] >= 4 * TAU_NS - 2
    assert back['command_time_ns'] - slow['command_time_ns'] >= 4 * TAU_NS - 2
    travelled_deg = 13 * (back['command_time_ns'] - slow['command_time_ns']) / 1e9
    assert abs(back['arrival_time_ns'] - back['command_time_ns'] - travelled_deg / 95 * 1e9) <= 2
    assert back['superseded'] == 0
    assert sim.stop() == 0
