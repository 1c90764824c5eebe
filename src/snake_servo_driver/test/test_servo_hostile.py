"""The driver core against hostile devices: an impostor on the old path, spoiled replies."""

import math
import time

import pytest

from snake_msgs_py.testing import wait_until

from snake_servo_driver.sc16a import protocol
from snake_servo_driver.common.report import ERROR, OK, WARN
from snake_servo_driver.testing.cores import NAMES, make_core, pump_until, true_angle_deg
from snake_servo_driver.testing.serial import HostileProxy, Impostor
from snake_servo_driver.testing.ros import Topics, call_service


def _frames(data: bytes) -> list:
    return [i for i in protocol.CommandDecoder().feed(data) if isinstance(i, protocol.PositionFrame)]


@pytest.mark.parametrize('mode', ['silent', 'garbage'])
def test_impostor_on_the_old_path_gets_no_frame_and_a_port_change_finds_the_board(make_board, tmp_path, mode):
    link = str(tmp_path / 'by-id-link')
    board_a = make_board(link=link)
    core = make_core(link, reconnect_min_s=0.05, reconnect_max_s=0.2)
    pump_until(core, lambda: core.checked and core.positions_rad(time.monotonic()) is not None, what='checked')
    assert core.counters.checks_passed == 1 and core.check_s is not None
    assert core.submit_target(NAMES, [math.radians(3.0)] * 4, [], time.monotonic()) == ''
    pump_until(core, lambda: len(board_a.model.frames) >= 4, what='frames at the first board')
    # The board goes away; another program's pseudo-terminal takes the path.
    board_a.board.request_drop(600.0)
    pump_until(core, lambda: not core.link.is_open, what='the driver to see the board gone')
    impostor = Impostor(mode, link=link, seed=7)
    try:
        pump_until(core, lambda: core.link.is_open and core.counters.reconnects == 1, what='reopen of the path')
        assert core.device == impostor.path
        # Valid targets keep arriving while the impostor is on the line (one per service call).
        k = 0

        def target_and_wait():
            nonlocal k
            k += 1
            assert core.submit_target(NAMES, [math.radians(5.0 + k % 10)] * 4, [], time.monotonic()) == ''
            return k >= 300 and len(impostor.received()) >= 40
        pump_until(core, target_and_wait, what='requests at the impostor')
        level, message = core.status(time.monotonic())
        assert level == ERROR and 'no position frame until every joint answers plausibly' in message
        assert not core.checked and core.counters.moves_sent == 1   # only the one before the drop
        rx = impostor.received()
        items = protocol.CommandDecoder().feed(rx)
        assert items and all(isinstance(i, protocol.PositionRequest) for i in items)
        assert _frames(rx) == []
        # The board turns up on another path: a port change, no restart.
        board_b = make_board(initial_deg=-10.0)
        core.set_port(board_b.path)
        pump_until(core, lambda: core.checked, what='the start-up check on the new port')
        assert core.status(time.monotonic()) == (OK, "running") and core.counters.checks_passed == 2
        assert core.submit_target(NAMES, [math.radians(12.0)] * 4, [], time.monotonic()) == ''
        pump_until(core, lambda: len(board_b.model.frames) >= 4, what='frames at the new board')
        assert _frames(impostor.received()) == []
    finally:
        impostor.close()
        core.close()


def _truth_error_deg(board, core) -> float:
    """Largest distance of a measured angle from its servo's true angle while the board read it."""
    worst = 0.0
    with board.lock:
        moves = list(board.model.moves)
        initial = board.model.initial_deg
    for name, ch in zip(NAMES, (1, 2, 3, 4)):
        m = core.measured[name]
        # The board read the position after the request was written and before the reply
        # came back: the truth is the servo's angle somewhere in that interval.
        t0, t1 = m.t_sample - 0.005, max(m.t, m.t_sample)
        ts = [t0 + (t1 - t0) * k / 40 for k in range(41)]
        worst = max(worst, min(abs(true_angle_deg(moves, ch, t, initial) - m.angle_deg) for t in ts))
    return worst


def test_spoiled_replies_never_put_a_position_3_deg_off_and_health_is_graded(make_board):
    board = make_board(initial_deg=0.0)
    proxy = HostileProxy(board.path, random_rate=0.1, truncate_rate=0.1, forge_rate=0.1, seed=11)
    core = make_core(proxy.path)
    worst, levels, published = 0.0, set(), 0
    last = None
    try:
        def watch():
            nonlocal worst, published, last
            now = time.monotonic()
            levels.add(core.status(now)[0])
            if core.positions_rad(now) is not None:
                stamp = tuple(core.measured[n].t for n in NAMES)
                if stamp != last:
                    last = stamp
                    published += 1
                    worst = max(worst, _truth_error_deg(board, core))
        # Moves like the gait's: ±30°, at full speed and slower.
        rows = [(30, -30, 30, -30, 95), (-30, 30, -30, 30, 95), (10, 20, -20, -10, 40),
                (0, 0, 0, 0, 95), (25, -25, 0, 15, 20), (-30, -30, 30, 30, 95)]
        pump_until(core, lambda: watch() or core.checked, what='the start-up check through the noise')
        for *angles, speed in rows:
            assert core.submit_target(NAMES, [math.radians(a) for a in angles], [math.radians(speed)] * 4,
                                      time.monotonic()) == ''

            def arrived():
                watch()
                p = core.positions_rad(time.monotonic())
                return p is not None and all(abs(math.degrees(x) - a) < 0.3 for x, a in zip(p, angles))
            pump_until(core, arrived, 30, what=f'arrival at {angles}')
        print(f'spoiled replies: {proxy.counts}; {published} published, worst {worst:.2f}° from the servo;'
              f' {core.counters.implausible_replies} discarded, {core.counters.timeouts} lost')
        # Enough fresh rounds to judge every move by (how many is the machine's speed, not a
        # property of the driver: a busy machine polls fewer rounds in the same move time).
        assert published >= 5 * len(rows), f'only {published} fresh rounds over {len(rows)} moves'
        assert worst <= 3.0, f'a published position {worst:.2f}° from the servo'
        c = core.counters
        assert c.implausible_replies > 0 and c.timeouts > 0 and proxy.counts['forged'] > 20
        assert WARN in levels, 'lost and discarded replies above the share must show as WARN'
        # The board stops answering: joint_states stop, ERROR.
        proxy.mute = True
        pump_until(core, lambda: core.status(time.monotonic())[0] == ERROR, what='ERROR when replies stop')
        assert 'joint_states stopped' in core.status(time.monotonic())[1]
        assert core.positions_rad(time.monotonic()) is None
    finally:
        proxy.close()
        core.close()


def test_clean_board_stays_ok_and_health_counts_nothing_bad(make_board):
    board = make_board(initial_deg=5.0)
    core = make_core(board.path)
    pump_until(core, lambda: core.checked, what='the start-up check')
    for angles in ((30, -30, 30, -30), (-30, 30, -30, 30)):
        core.submit_target(NAMES, [math.radians(a) for a in angles], [math.radians(95)] * 4, time.monotonic())
        pump_until(core, lambda: (p := core.positions_rad(time.monotonic())) is not None and
                   all(abs(math.degrees(x) - a) < 0.3 for x, a in zip(p, angles)), 30, what='arrival')
    assert core.counters.implausible_replies == 0 and core.counters.jumps_confirmed == 0
    assert core.status(time.monotonic())[0] == OK
    assert core.bad_reply_share(time.monotonic())[0] <= 0.05


def _oversized_targets():
    """The hostile-input probes: each must be rejected, cheaply, with a short reason.

    Messages, and serialised bytes that are not a valid JointState (published raw, as any
    DDS writer could send them).
    """
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    names = list(NAMES)
    valid = serialize_message(JointState(name=names, position=[0.0] * 4, velocity=[1.0] * 4))
    no_nul = bytearray(valid)
    no_nul[valid.index(names[0].encode()) + len(names[0])] = ord('X')   # the first name runs on
    return [
        ('1e5 duplicate names', JointState(name=['joint_1'] * 100_000, position=[0.0] * 100_000)),
        ('1e5 unique names', JointState(name=[f'joint_{i}' for i in range(100_000)], position=[0.0] * 100_000)),
        ('1e6-element arrays', JointState(name=names, position=[0.0] * 1_000_000, velocity=[1.0] * 1_000_000)),
        ('a 1 MB name', JointState(name=['x' * 1_000_000] + names[1:], position=[0.0] * 4)),
        ('bytes cut short', valid[:40]),
        ('a name without its NUL', bytes(no_nul)),
        ('big-endian bytes', b'\x00\x00' + valid[2:]),
    ]


@pytest.mark.parametrize('board', ['sc16a', 'dynamixel'])
def test_oversized_targets_rejected_while_states_and_diagnostics_flow_and_sigterm_exits(ros_probe, processes, board):
    import signal
    env, probe = ros_probe
    sim, path = processes.board_sim(env) if board == 'sc16a' else processes.dxl_sim(env)
    drv = processes.servo_driver(env, f'port:={path}', 'diagnostics_period_s:=0.1', f'board:={board}')
    t = Topics(probe.node, path)
    wait_until(lambda: t.latest_deg() is not None, 60, 'joint_states from servo_driver')
    wait_until(lambda: t.pub.get_subscription_count() > 0, 30, 'the driver to subscribe')
    rejected = 0
    for what, msg in _oversized_targets():
        with t.lock:
            n_states, n_diags = len(t.states), len(t.diags)
        t.pub.publish(msg)
        rejected += 1
        level, message, values = wait_until(
            lambda: (v := t.diag_values()) and int(v[2]['targets_rejected']) >= rejected and v, 60,
            f'the driver to reject {what}')
        assert int(values['targets_accepted']) == 0, what
        # The reason says what was wrong and how big, not the content.
        assert 0 < len(values['last_reject']) <= 300, (what, len(values['last_reject']))
        # Both outputs keep flowing after the message.
        wait_until(lambda: len(t.states) > n_states + 10 and len(t.diags) > n_diags + 3, 30,
                   f'joint_states and /diagnostics after {what}')
    assert max(len(line) for line in drv.stderr().splitlines()) <= 400
    # A flood of small wrong ones: taken a slot at a time (bounded by the time it took, not
    # by the messages), while joint_states and /diagnostics keep flowing.
    from sensor_msgs.msg import JointState
    from snake_msgs_py import contract
    from snake_msgs_py.intake import max_takes_per_slot
    from snake_servo_driver.node import TARGETS_MIN_PERIOD_S
    depth = contract.QOS_COMMANDS.depth
    before = int(t.diag_values()[2]['joint_targets_taken'])
    wrong = JointState(name=['a', 'b', 'c', 'd'], position=[0.0] * 4)
    t0 = time.monotonic()
    for _ in range(3000):
        t.pub.publish(wrong)
    with t.lock:
        n_states, n_diags = len(t.states), len(t.diags)
    wait_until(lambda: len(t.states) > n_states + 10 and len(t.diags) > n_diags + 3, 60,
               'joint_states and /diagnostics after the flood')
    taken = int(t.diag_values()[2]['joint_targets_taken']) - before
    slots = (time.monotonic() - t0) / TARGETS_MIN_PERIOD_S + 2
    assert 0 < taken <= max_takes_per_slot(depth) * slots and taken < 3000, (taken, slots)
    # A burst of them, and SIGTERM in the middle of it: the driver exits within 2 s.
    for _, msg in _oversized_targets() * 3:
        t.pub.publish(msg)
    assert drv.stop(signal.SIGTERM, timeout_s=2.0) == 0, drv.stderr()[-2000:]
    assert 'Traceback' not in drv.stderr()
    assert sim.stop(signal.SIGINT) == 0


def test_port_parameter_moves_the_driver_off_an_impostor_without_a_restart(ros_probe, processes, tmp_path):
    import signal
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from snake_servo_driver.sim.pty import read_events
    env, probe = ros_probe
    link = str(tmp_path / 'usb-board-link')
    sim_a, _ = processes.board_sim(env, '--link', link)
    drv = processes.servo_driver(env, f'port:={link}', 'diagnostics_period_s:=0.1')
    t = Topics(probe.node, link)
    wait_until(lambda: t.latest_deg() is not None, 60, 'joint_states through the link')

    def set_param(name, value):
        v = (ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value) if isinstance(value, str)
             else ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))
        return call_service(probe, SetParameters, '/servo_driver/set_parameters',
                           SetParameters.Request(parameters=[Parameter(name=name, value=v)])).results[0]

    refused = set_param('poll_rate_hz', 0.0)
    assert not refused.successful and 'poll_rate_hz' in refused.reason
    # The board process dies; another program's pseudo-terminal takes the path.
    assert sim_a.stop(signal.SIGTERM) == 0
    impostor = Impostor('garbage', link=link, seed=3)
    try:
        level, message, _ = wait_until(
            lambda: (v := t.diag_values()) and v[0] == ERROR.to_bytes(1, 'little')
            and 'every joint answers plausibly' in v[1] and int(v[2]['reconnects']) >= 1 and v, 60,
            'ERROR: the device on the path is not checked')
        n = len(impostor.received())
        wait_until(lambda: (t.publish_deg(NAMES, [8.0] * 4), len(impostor.received()) > n + 40)[1], 30,
                   'valid targets while the impostor is on the line', interval_s=0.1)
        assert int(t.diag_values()[2]['targets_accepted']) >= 1
        assert _frames(impostor.received()) == []
        # The board is back on a new path: moving the driver needs no restart.
        events = tmp_path / 'events_b.jsonl'
        sim_b, path_b = processes.board_sim(env, '--events', str(events))
        missing = set_param('port', str(tmp_path / 'no-such-device'))
        assert not missing.successful and 'does not exist' in missing.reason
        assert set_param('port', path_b).successful
        t_b = Topics(probe.node, path_b)
        wait_until(lambda: (v := t_b.diag_values()) and v[0] == b'\x00' and v, 60, 'OK on the new port')
        wait_until(lambda: (t.publish_deg(NAMES, [12.0] * 4),
                            any(e['kind'] == 'frame' for e in read_events(events)))[1],
                   60, 'frames at the new board', interval_s=0.2)
        assert _frames(impostor.received()) == []
        assert drv.alive() and drv.stop(signal.SIGINT) == 0
        assert 'Traceback' not in drv.stderr()
        assert sim_b.stop(signal.SIGINT) == 0
    finally:
        impostor.close()


def test_last_reject_is_capped_and_reported_only_while_recent():
    from snake_msgs_py import contract
    from snake_servo_driver.common.report import REJECT_REPORT_S
    core = make_core('/dev/null-not-a-port')
    reason = core.submit_target([f'n{i}' for i in range(100_000)], [0.0] * 100_000, [], 100.0)
    assert reason and len(reason) <= contract.MAX_REASON_CHARS + 40
    assert core.values(100.5)['last_reject'] == reason
    assert core.values(100.0 + REJECT_REPORT_S + 0.1)['last_reject'] == ''


def test_hostile_board_published_joint_states_within_3_deg_and_levels(ros_probe, processes, make_board):
    import signal
    import threading as _threading
    from sensor_msgs.msg import JointState
    from snake_msgs_py import qos
    from snake_msgs_py import contract as _contract
    env, probe = ros_probe
    board = make_board(initial_deg=0.0)
    proxy = HostileProxy(board.path, random_rate=0.1, truncate_rate=0.1, forge_rate=0.1, seed=5)
    # joint_states stamps are ROS (wall clock) time; the board model runs on the monotonic clock.
    wall_minus_mono = time.time() - time.monotonic()
    got, lock = [], _threading.Lock()

    def on_state(msg):
        with lock:
            got.append((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9 - wall_minus_mono,
                        [math.degrees(p) for p in msg.position]))
    probe.node.create_subscription(JointState, _contract.JOINT_STATES, on_state, qos.STATES)
    try:
        drv = processes.servo_driver(env, f'port:={proxy.path}', 'diagnostics_period_s:=0.1')
        t = Topics(probe.node, proxy.path)
        wait_until(lambda: t.latest_deg() is not None, 60, 'joint_states through the hostile board')
        levels = set()
        for angles in ((30, -30, 30, -30), (-30, 30, -30, 30), (10, 20, -20, -10), (0, 0, 0, 0)) * 2:
            def arrived():
                v = t.diag_values()
                if v:
                    levels.add(v[0])
                p = t.latest_deg()
                return p is not None and all(abs(x - a) < 0.5 for x, a in zip(p, angles))
            wait_until(lambda: (t.publish_deg(NAMES, angles, [95.0] * 4), arrived())[1] if not arrived() else True,
                       60, f'joint_states at {angles}', interval_s=0.3)
        with board.lock:
            moves = list(board.model.moves)
        with lock:
            states = list(got)
        worst = 0.0
        for (t_prev, _), (t_now, pos) in zip(states, states[1:]):
            # Every report in a message came after the previous message's reports.
            ts = [t_prev - 0.02 + (t_now - t_prev + 0.02) * k / 40 for k in range(41)]
            for ch, angle in zip((1, 2, 3, 4), pos):
                worst = max(worst, min(abs(true_angle_deg(moves, ch, x) - angle) for x in ts))
        print(f'hostile board: {len(states)} joint_states, worst {worst:.2f}° from the servo; {proxy.counts}')
        assert len(states) > 40 and worst <= 3.0
        assert b'\x01' in levels, 'lost and discarded replies above the share must show as WARN'
        assert int(t.diag_values()[2]['implausible_replies']) > 0
        proxy.mute = True
        wait_until(lambda: (v := t.diag_values()) and v[0] == b'\x02' and 'joint_states stopped' in v[1], 30,
                   'ERROR when the replies stop')
        assert drv.stop(signal.SIGINT) == 0 and 'Traceback' not in drv.stderr()
    finally:
        proxy.close()
