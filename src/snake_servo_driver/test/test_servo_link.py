"""The serial link and the driver core against board_sim's model on a real pseudo-terminal."""

import math
import time

import pytest

from snake_msgs_py.testing import wait_until

from snake_servo_driver.common.reconnect import Backoff
from snake_servo_driver.sc16a.link import SerialLink
from snake_servo_driver.errors import LinkError
from snake_servo_driver.sc16a import protocol
from snake_servo_driver.sc16a.calibration import default_calibration
from snake_servo_driver.common.report import ERROR, OK, WARN
from snake_servo_driver.sc16a.config import SC16AConfig
from snake_servo_driver.sc16a.core import SC16ACore
from snake_servo_driver.testing.cores import NAMES, make_core, pump_until


def test_link_writes_frames_and_reads_replies(make_board):
    board = make_board()
    link = SerialLink(board.path, 9600)
    link.open()
    link.write(protocol.encode_position(1, 1202, 63) + protocol.encode_request(2))
    dec = protocol.ReplyDecoder()
    replies = []
    wait_until(lambda: replies.extend(dec.feed(link.read())) or replies, 10, 'a reply')
    assert replies == [protocol.PositionReply(2, 811)]
    with board.lock:
        assert bytes(board.model.rx) == protocol.encode_position(1, 1202, 63) + protocol.encode_request(2)
        assert [f for _, f in board.model.frames] == [protocol.PositionFrame(1, 1202, 63)]
    link.close()


def test_link_line_model_and_missing_port(tmp_path):
    link = SerialLink(str(tmp_path / 'nope'), 9600)
    with pytest.raises(LinkError, match='cannot open .*nope'):
        link.open()
    with pytest.raises(LinkError, match='not open'):
        link.write(b'\x40\x41')
    b = Backoff(0.2, 1.0)
    assert b.failed(0.0) == 0.2 and b.failed(0.2) == 0.4 and b.failed(0.6) == 0.8 and b.failed(1.4) == 1.0
    assert not b.due(2.0) and b.due(2.4)
    b.succeeded()
    assert b.due(0.0) and b.failed(5.0) == 0.2


def test_link_sees_the_port_vanish(make_board):
    board = make_board()
    link = SerialLink(board.path, 9600)
    link.open()
    board.board.request_drop(60.0)
    wait_until(lambda: not board.board.is_open, 10, 'the board to drop its port')
    with pytest.raises(LinkError):
        for _ in range(100):
            link.write(protocol.encode_request(1))
            link.read()
    assert not link.is_open


def test_core_moves_servos_and_reports_positions(make_board):
    board = make_board()
    core = make_core(board.path)
    target = [math.radians(a) for a in (-45, 45, -45, 45)]
    speeds = [math.radians(95)] * 4
    pump_until(core, lambda: core.positions_rad(time.monotonic()) is not None, what='first positions')
    assert core.submit_target(['joint_4', 'joint_3', 'joint_2', 'joint_1'], target[::-1], speeds, time.monotonic()) == ''
    pump_until(core, lambda: all(abs(a - b) < math.radians(0.2) for a, b in
                                 zip(core.positions_rad(time.monotonic()) or [9] * 4, target)),
               what='positions to reach the target')
    # positions_rad is each report moved on by its plan to now; the reports themselves say
    # where the board read the servos: once they are there, so is every servo.
    pump_until(core, lambda: all(abs(core.measured[f'joint_{k + 1}'].angle_deg - math.degrees(a)) < 0.2
                                 for k, a in enumerate(target)), what='reports at the target')
    with board.lock:
        frames = [f for _, f in board.model.frames]
        angles = board.model.angles_deg(time.monotonic())
    assert {(f.channel, f.position) for f in frames} == {(1, 420), (2, 1202), (3, 420), (4, 1202)}
    # Equal moves at full speed: all but the last joint get a slow start and a follow-up at 63.
    last = {f.channel: f.speed for f in frames}
    assert last == {1: 63, 2: 63, 3: 63, 4: 63}
    assert angles == pytest.approx({1: -45, 2: 45, 3: -45, 4: 45})
    assert core.counters.frames_sent == len(frames) and core.counters.replies > 4
    assert core.status(time.monotonic())[0] == OK
    written = b''.join(core.take_written())
    wait_until(lambda: len(board.model.rx) >= len(written), 10, 'the last bytes at the board')
    with board.lock:
        assert bytes(board.model.rx) == written


@pytest.mark.parametrize('names, positions, velocities, match', [
    (['joint_1', 'joint_2', 'joint_3'], [0, 0, 0], [], 'missing'),
    (['joint_1', 'joint_2', 'joint_3', 'joint_9'], [0, 0, 0, 0], [], 'unknown'),
    (['joint_1', 'joint_2', 'joint_3', 'joint_4'], [0, math.nan, 0, 0], [], 'finite'),
    (['joint_1', 'joint_2', 'joint_3', 'joint_4'], [0, 0, math.inf, 0], [], 'finite'),
    (['joint_1', 'joint_2', 'joint_3', 'joint_4'], [0, 0, 0], [], 'positions for 4'),
    (['joint_1', 'joint_2', 'joint_3', 'joint_4'], [0, 0, 0, 0.8], [], 'outside the joint limit'),
    (['joint_1', 'joint_2', 'joint_3', 'joint_4'], [0, 0, 0, 0], [1, 1, -1, 1], 'velocity'),
    (['joint_1', 'joint_2', 'joint_3', 'joint_4'], [0, 0, 0, 0], [1, 1], 'velocities for 4'),
])
def test_bad_targets_rejected_whole_nothing_written(make_board, names, positions, velocities, match):
    board = make_board()
    core = make_core(board.path, poll_rate_hz=0.0, check_replies=0)
    core.service()
    reason = core.submit_target(names, positions, velocities, time.monotonic())
    assert match in reason
    for _ in range(20):
        core.service()
    assert core.take_written() == [] and core.counters.targets_rejected == 1
    assert core.status(time.monotonic())[0] == WARN
    with board.lock:
        assert board.model.rx == bytearray()


def test_a_target_refused_unread_is_counted_and_keeps_the_pending_one(make_board):
    board = make_board()
    core = make_core(board.path, poll_rate_hz=0.0, check_replies=0)
    now = time.monotonic()
    assert core.submit_target(NAMES, [0.1] * 4, [], now) == ''
    reason = core.refuse_target('joint_targets of 9000000 bytes; expected at most 688', now)
    assert reason.startswith('target rejected: joint_targets of 9000000 bytes')
    c = core.counters
    assert (c.targets_received, c.targets_rejected, c.targets_accepted) == (2, 1, 1)
    assert core.targets.pending is not None and core.targets.last_reject == reason


def test_port_missing_at_start_then_appears_and_drops(make_board, tmp_path):
    link = str(tmp_path / 'board')
    core = make_core(link, reconnect_min_s=0.05, reconnect_max_s=0.2)
    core.service()
    assert core.status(time.monotonic())[0] == ERROR
    assert 'cannot open' in core.status(time.monotonic())[1]
    board = make_board(link=link)
    pump_until(core, lambda: core.positions_rad(time.monotonic()) is not None, what='connection')
    assert core.counters.reconnects == 0
    board.board.request_drop(0.5)
    pump_until(core, lambda: not core.link.is_open, what='the driver to see the port gone')
    assert core.status(time.monotonic())[0] == ERROR
    pump_until(core, lambda: core.counters.reconnects == 1 and core.counters.replies > 0
               and core.positions_rad(time.monotonic()) is not None, what='reconnection')
    assert core.status(time.monotonic())[0] == OK


def test_no_reply_is_stale_with_timeouts(make_board):
    board = make_board()
    board.model.faults.mute = True
    core = make_core(board.path, stale_after_s=0.2)
    pump_until(core, lambda: core.counters.timeouts >= 8, what='timeouts')
    level, message = core.status(time.monotonic())
    # A mute board never passes the start-up check: ERROR, and no frame is written.
    assert level == ERROR and 'no position frame until every joint answers plausibly' in message
    assert core.positions_rad(time.monotonic()) is None
    board.model.faults.mute = False
    pump_until(core, lambda: core.status(time.monotonic())[0] == OK, what='recovery')


def test_garbage_and_truncated_replies_are_survived(make_board):
    board = make_board(seed=5, initial_deg=10.0)
    board.model.faults.garbage_rate = 0.3
    board.model.faults.truncate_rate = 0.2
    core = make_core(board.path)
    seen = []

    def check():
        p = core.positions_rad(time.monotonic())
        if p is not None:
            seen.append(p)
        return core.counters.resyncs + core.counters.garbage_bytes > 20 and core.counters.replies > 40
    pump_until(core, check, what='replies through noise')
    # Line noise never shows as a position: every published angle is the servos' 10°.
    assert all(abs(math.degrees(a) - 10.0) < 0.2 for p in seen for a in p)


def _written_over(core, offset, seconds, step_s=0.004):
    """Service the core while its injected clock moves ``seconds`` on; the bytes it wrote."""
    out = bytearray()
    for _ in range(round(seconds / step_s)):
        offset[0] += step_s
        core.service()
        out += b''.join(core.take_written())
    return bytes(out)


def test_emergency_stop_writes_no_frame_and_does_not_replay(make_board):
    board = make_board()
    offset = [0.0]   # the core's clock runs ahead of wall time by this much (s)
    core = make_core(board.path, clock=lambda: time.monotonic() + offset[0])
    pump_until(core, lambda: core.positions_rad(core.clock()) is not None, what='positions')
    core.set_enabled(False)
    assert core.submit_target(NAMES, [0.3] * 4, [], core.clock()).startswith('servo output disabled')
    core.take_written()
    disabled = _written_over(core, offset, 0.3)
    assert core.status(core.clock())[0] == WARN
    core.set_enabled(True)
    enabled = _written_over(core, offset, 0.3)
    items = protocol.CommandDecoder().feed(disabled + enabled)
    # The target sent while disabled never went out; polling went on.
    assert not [i for i in items if isinstance(i, protocol.PositionFrame)]
    assert len([i for i in items if isinstance(i, protocol.PositionRequest)]) > 0
    assert core.submit_target(NAMES, [0.1] * 4, [], core.clock()) == ''
    pump_until(core, lambda: len(board.model.frames) == 4, what='frames after enabling')
    assert {f.position for _, f in board.model.frames} == {round(811 + 391 / 45 * math.degrees(0.1))}


def test_limits_only_tighten():
    core = make_core('/dev/null-not-a-port', limit_deg=30.0)
    with pytest.raises(Exception, match='loosen'):
        core.set_limit_deg(40.0)
    core.set_limit_deg(20.0)
    assert 'outside the joint limit' in core.submit_target(NAMES, [math.radians(25)] + [0] * 3, [], 0.0)
    with pytest.raises(Exception, match=r'\[1, 45\]'):
        make_core('/x', limit_deg=50.0)


def test_target_waits_for_the_line_newest_wins(make_board):
    board = make_board()
    core = make_core(board.path, poll_rate_hz=0.0, sync_mode='paper', check_replies=0)
    core.service()
    now = time.monotonic()
    for k in range(50):
        core.submit_target(NAMES, [math.radians(k * 0.5)] * 4, [], now)
        core.service(now)   # same instant: the line is busy after the first burst
    assert core.counters.moves_sent == 1 and core.counters.targets_coalesced == 48
    pump_until(core, lambda: core.counters.moves_sent == 2, what='the newest target')
    pump_until(core, lambda: len(board.model.frames) == 8, what='its frames at the board')
    with board.lock:
        positions = [f.position for _, f in board.model.frames]
    assert positions[4:] == [round(811 + 391 / 45 * 24.5)] * 4


def test_target_goes_out_behind_a_poll_round_not_after_it(make_board):
    # A poll round (8 bytes, 8.3 ms at 9600 baud) on the wire: the target's burst is written
    # behind it at once, so it leaves as the line frees; a second one waits (no backlog).
    board = make_board()
    core = make_core(board.path, poll_rate_hz=30.0, sync_mode='paper', check_replies=0)
    now = time.monotonic()
    core.service(now)
    assert core.counters.requests_sent == 4 and core.counters.moves_sent == 0
    poll_done = core.link.line_free_at
    now = time.monotonic()
    assert poll_done - now > 4 * core.byte_s   # most of the round still on the wire
    assert core.submit_target(NAMES, [0.1] * 4, [], now) == ''
    core.service(now)
    assert core.counters.moves_sent == 1
    assert core.link.line_free_at == pytest.approx(poll_done + 16 * core.byte_s, abs=1e-3)
    assert core.tracker._t0 == pytest.approx(poll_done, abs=1e-3)   # the burst starts then
    now = time.monotonic()
    assert core.submit_target(NAMES, [0.2] * 4, [], now) == ''
    core.service(now)
    assert core.counters.moves_sent == 1


def test_waiting_target_checked_against_a_limit_tightened_meanwhile(make_board):
    board = make_board()
    core = make_core(board.path, poll_rate_hz=0.0, sync_mode='paper', check_replies=0)
    core.service()
    now = time.monotonic()
    assert core.submit_target(NAMES, [0.0] * 4, [], now) == ''
    core.service(now)                                   # on the wire: the line is now busy
    assert core.submit_target(NAMES, [math.radians(40)] * 4, [], now) == ''
    core.set_limit_deg(30.0)
    pump_until(core, lambda: core.counters.targets_rejected == 1, what='the waiting target to be dropped')
    assert core.counters.moves_sent == 1 and 'tightened' in core.last_reject


def test_link_loss_forgets_follow_ups(make_board):
    board = make_board()
    core = make_core(board.path)
    pump_until(core, lambda: core.positions_rad(time.monotonic()) is not None, what='positions')
    core.submit_target(NAMES, [math.radians(a) for a in (45, 45, 45, 45)], [math.radians(95)] * 4, time.monotonic())
    core.service()
    assert core._followups, 'equal full-speed moves need follow-up frames'
    board.board.request_drop(30.0)
    pump_until(core, lambda: not core.link.is_open, what='the port to vanish')
    assert not core._followups


@pytest.mark.parametrize('kw, match', [
    ({'channels': (1, 2, 3)}, '3 channels for 4 joints'),
    ({'channels': (0, 2, 3, 4)}, 'joint_1 channel 0 is outside 1–32'),
    ({'channels': (1, 2, 2, 4)}, 'repeat a channel'),
    ({'limit_deg': 0.0}, r'\[1, 45\]'),
    ({'limit_deg': 1e-300}, r'\[1, 45\]'),
    ({'sync_mode': 'fast'}, "sync_mode 'fast'"),
])
def test_bad_configuration_is_named(kw, match):
    args = {'channels': (1, 2, 3, 4), **kw}
    with pytest.raises(Exception, match=match):
        SC16ACore(SC16AConfig(port='/x', joint_names=NAMES, calibration=default_calibration(NAMES), **args),
                        time.monotonic)


def test_poll_resumes_at_once_when_a_tiny_rate_is_raised_again(make_board):
    # A rate of 1e-300 Hz put the next round 1e300 s ahead; raising the rate must not wait for it.
    board = make_board()
    core = make_core(board.path, poll_rate_hz=30.0, check_replies=0)
    pump_until(core, lambda: core.counters.requests_sent >= 8, what='two poll rounds')
    core.config.poll_rate_hz = 1e-300
    pump_until(core, lambda: core._next_poll_at > time.monotonic() + 1e6, what='the next round far ahead')
    sent = core.counters.requests_sent
    core.config.poll_rate_hz = 30.0
    pump_until(core, lambda: core.counters.requests_sent >= sent + 8, what='polling to resume at 30 Hz')


def test_two_rejected_targets_in_a_row_are_an_error_until_one_is_accepted():
    from snake_servo_driver.common.report import reject_status, reject_values
    core = make_core('/dev/null-not-a-port')
    outside = [math.radians(44.0)] * 4
    core.set_limit_deg(1.0)
    assert core.submit_target(NAMES, outside, [], 100.0)
    assert reject_status(core.targets, 100.1)[0] == WARN    # one bad message: a warning
    assert core.submit_target(NAMES, outside, [], 100.2)
    level, message = reject_status(core.targets, 200.0)      # long after: still said, with the reason
    assert level == ERROR and '2 targets in a row rejected' in message and '(1.00°)' in message
    assert '(1.00°)' in reject_values(core.targets, 200.0)['last_reject']
    assert core.submit_target(NAMES, [0.0] * 4, [], 200.1) == ''
    assert reject_status(core.targets, 200.2) is None and not core.targets.rejecting


def test_replies_read_later_than_the_line_allows_move_the_read_time_by_as_much():
    # No port needed: the outstanding requests as _register_request leaves them
    # (channel, expected arrival + reply_timeout_s, request's last byte on the wire).
    core = make_core('/nonexistent')
    timeout = core.config.reply_timeout_s
    core._outstanding.extend([(1, 0.010 + timeout, 0.002), (2, 0.020 + timeout, 0.004)])
    # A round is read once, at the last awaited reply's expected arrival: on time, no lateness,
    # however early the first reply came (the reads of both stay at their requests' times).
    assert core._lateness_s(2, 0.020) == 0.0
    assert core._lateness_s(2, 0.015) == 0.0
    # Read 5 ms after the line allows: the board took the requests 5 ms late.
    assert core._lateness_s(2, 0.025) == pytest.approx(0.005)
    assert core._lateness_s(9, 0.025) == 0.0     # not awaited: no evidence either way
    taken = []
    core.replies.accept = lambda name, m, now: taken.append((name, m))   # what the checks get
    core._accept_reply(1, 811, 0.0, 0.025, 0.020, 0.005)
    name, m = taken[0]
    assert name == 'joint_1'
    assert (m.t_sample, m.t_read, m.t_latest) == pytest.approx((0.002, 0.007, 0.020))
