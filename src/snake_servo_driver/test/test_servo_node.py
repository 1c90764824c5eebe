"""servo_driver and board_sim as real processes on an isolated ROS graph."""

import math
import signal
import threading

from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt8MultiArray

from snake_msgs_py import contract, messages, qos
from snake_msgs_py.testing import wait_until

from snake_servo_driver.sc16a import protocol
from snake_servo_driver.sim.pty import read_events
from snake_servo_driver.testing.ros import Topics, call_service


def test_target_to_joint_states_through_board_sim(ros_probe, processes, tmp_path):
    env, probe = ros_probe
    events = tmp_path / 'events.jsonl'
    sim, path = processes.board_sim(env, '--events', str(events))
    drv = processes.servo_driver(env, f'port:={path}')
    try:
        t = Topics(probe.node, path)
        wait_until(lambda: t.latest_deg() is not None, 60, 'joint_states from servo_driver')
        assert t.states[-1].name == list(contract.JOINT_NAMES)
        target = [-45.0, 45.0, -45.0, 45.0]
        # Keep publishing until the driver has taken one (discovery may lag behind).
        wait_until(lambda: (t.publish_deg(contract.JOINT_NAMES, target, [95.0] * 4),
                            any(e['kind'] == 'frame' for e in read_events(events)))[1],
                   60, 'frames at board_sim', interval_s=0.2)
        wait_until(lambda: all(abs(a - b) < 0.2 for a, b in zip(t.latest_deg(), target)),
                   60, 'joint_states to converge on the target')
        level, message, values = wait_until(
            lambda: (v := t.diag_values()) and int(v[2]['frames_sent']) >= 4 and v, 30, 'diagnostics')
        assert level == b'\x00', message
        assert values['port'] == path
    finally:
        assert drv.stop(signal.SIGINT) == 0, drv.stderr()
        assert sim.stop(signal.SIGINT) == 0, sim.stderr()
    assert 'Traceback' not in sim.stderr() + drv.stderr()
    ev = read_events(events)
    rx = b''.join(bytes.fromhex(e['hex']) for e in ev if e['kind'] == 'rx')
    # servo_commands carried exactly the bytes the board received (the probe joined late).
    assert len(t.commands) > 16 and bytes(t.commands) in rx
    frames = protocol.CommandDecoder().feed(rx)
    positions = {f.channel: f.position for f in frames if isinstance(f, protocol.PositionFrame)}
    assert positions == {1: 420, 2: 1202, 3: 420, 4: 1202}


def test_board_sim_stops_cleanly_on_sigterm(processes):
    from snake_msgs_py.testing import isolated_env
    sim, path = processes.board_sim(isolated_env())
    assert path.startswith('/dev/')
    assert sim.stop(signal.SIGTERM) == 0
    assert sim.stderr() == ''


def test_unknown_port_reports_error_and_keeps_running(ros_probe, processes, tmp_path):
    env, probe = ros_probe
    port = str(tmp_path / 'no-such-port')
    drv = processes.servo_driver(env, f'port:={port}')
    t = Topics(probe.node, port)
    level, message, values = wait_until(t.diag_values, 60, 'diagnostics from servo_driver')
    assert level == b'\x02' and 'cannot open' in message and 'no-such-port' in message
    t.publish_deg(contract.JOINT_NAMES, [0, 0, 0, 0])
    wait_until(lambda: int(t.diag_values()[2]['targets_received']) >= 1 or t.publish_deg(
        contract.JOINT_NAMES, [0, 0, 0, 0]), 30, 'the target to be counted', interval_s=0.2)
    assert drv.alive()
    assert drv.stop(signal.SIGINT) == 0
    assert 'Traceback' not in drv.stderr()
    assert 'cannot open' in drv.stderr()


def _hostile_targets(rng):
    names = list(contract.JOINT_NAMES)
    nan, inf = float('nan'), float('inf')
    fixed = [
        (names, [nan, 0, 0, 0], []), (names, [0, inf, 0, 0], []), (names, [0, 0, -inf, 0], []),
        (names, [1e9, 0, 0, 0], []), (names, [0, 0, 0, 0.79], []), (names, [-0.6, 0, 0, 0], []),
        (names[:3], [0, 0, 0], []), (names + ['joint_5'], [0] * 5, []), (['joint_1'] * 4, [0] * 4, []),
        (['j1', 'j2', 'j3', 'j4'], [0] * 4, []), ([], [], []), (names, [0, 0, 0], []),
        (names, [0] * 5, []), (names, [0] * 4, [1.0, 1.0]), (names, [0] * 4, [1.0, -1.0, 1.0, 1.0]),
        (names, [0] * 4, [nan, 1.0, 1.0, 1.0]), (names, [0] * 4, [inf] * 4),
        (names, [0.5236] * 4, []),   # 30° exactly is allowed
    ]
    out = list(fixed)
    for _ in range(150):
        kind = rng.random()
        if kind < 0.4:   # valid within ±30°
            out.append((names, [rng.uniform(-0.52, 0.52) for _ in names], [rng.uniform(0, 1.7) for _ in names]))
        elif kind < 0.7:  # within ±45° but outside the configured ±30°
            pos = [rng.uniform(-0.5, 0.5) for _ in names]
            pos[rng.randrange(4)] = rng.choice([-1, 1]) * rng.uniform(0.53, 0.78)
            out.append((names, pos, []))
        else:            # shuffled names with a poisoned value
            perm = rng.sample(names, 4)
            pos = [rng.uniform(-0.5, 0.5) for _ in names]
            pos[rng.randrange(4)] = rng.choice([nan, inf, -inf, 3.0, -7.0])
            out.append((perm, pos, []))
    rng.shuffle(out)
    return out


def test_flood_of_hostile_targets_never_puts_bad_bytes_on_the_wire(ros_probe, processes, tmp_path):
    import random
    env, probe = ros_probe
    events = tmp_path / 'events.jsonl'
    sim, path = processes.board_sim(env, '--events', str(events))
    drv = processes.servo_driver(env, f'port:={path}', 'joint_limit_deg:=30.0', 'diagnostics_period_s:=0.1')
    t = Topics(probe.node, path)
    wait_until(lambda: t.latest_deg() is not None, 60, 'joint_states from servo_driver')
    wait_until(lambda: t.pub.get_subscription_count() > 0, 30, 'the driver to subscribe')
    rng = random.Random(42)
    sent = 0
    for names, pos, vel in _hostile_targets(rng):
        msg = JointState(name=names, position=pos, velocity=vel)
        msg.header.stamp = probe.node.get_clock().now().to_msg()
        t.pub.publish(msg)
        sent += 1
        if sent % 4 == 0:   # bursts shallower than the keep-last queues, so none is dropped
            wait_until(lambda: (v := t.diag_values()) and int(v[2]['targets_received']) >= sent, 30,
                       f'the driver to count {sent} targets')
    # Keep-last QoS may drop part of a flood; a sentinel target seen at the board marks its end.
    sentinel = round(811 + 391 / 45 * 7.0)
    wait_until(lambda: (t.publish_deg(contract.JOINT_NAMES, [7.0] * 4),
                        any(e['kind'] == 'frame' and e['position'] == sentinel for e in read_events(events)))[1],
               60, 'the sentinel target at board_sim', interval_s=0.2)
    level, message, values = t.diag_values()
    assert int(values['targets_rejected']) > 70 and int(values['targets_accepted']) > 40
    assert int(values['targets_received']) == (int(values['targets_accepted']) + int(values['targets_rejected']))
    assert drv.alive()
    assert drv.stop(signal.SIGINT) == 0
    assert sim.stop(signal.SIGINT) == 0
    ev = read_events(events)
    rx = b''.join(bytes.fromhex(e['hex']) for e in ev if e['kind'] == 'rx')
    dec = protocol.CommandDecoder()
    items = dec.feed(rx)
    assert dec.pending == 0 and (dec.garbage_bytes, dec.resyncs, dec.invalid) == (0, 0, 0)
    assert sum(len(bytes.fromhex(e['hex'])) for e in ev if e['kind'] == 'rx') == len(rx)
    frames = [f for f in items if isinstance(f, protocol.PositionFrame)]
    assert frames, 'some valid targets must have reached the board'
    lo, hi = round(811 - 391 / 45 * 30), round(811 + 391 / 45 * 30)
    for f in frames:
        assert f.channel in (1, 2, 3, 4)
        assert lo <= f.position <= hi, f
        assert 1 <= f.speed <= 63, f
    # Every byte is part of a frame or request: their sizes add up to the stream.
    assert sum(4 if isinstance(i, protocol.PositionFrame) else 2 for i in items) == len(rx)
    assert 'Traceback' not in drv.stderr()
    assert 'target rejected' in drv.stderr()


def test_enable_service_and_parameters(ros_probe, processes, tmp_path):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from std_srvs.srv import SetBool
    env, probe = ros_probe
    events = tmp_path / 'events.jsonl'
    sim, path = processes.board_sim(env, '--events', str(events))
    processes.servo_driver(env, f'port:={path}', 'joint_limit_deg:=40.0', 'diagnostics_period_s:=0.1')
    t = Topics(probe.node, path)
    wait_until(lambda: t.latest_deg() is not None, 60, 'joint_states')

    def set_param(name, value):
        p = Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))
        return call_service(probe, SetParameters, '/servo_driver/set_parameters',
                     SetParameters.Request(parameters=[p])).results[0]

    loosen = set_param('joint_limit_deg', 45.0)
    assert not loosen.successful and 'loosen' in loosen.reason
    assert set_param('joint_limit_deg', 20.0).successful
    port = call_service(probe, SetParameters, '/servo_driver/set_parameters', SetParameters.Request(parameters=[
        Parameter(name='port', value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value='/dev/x'))]))
    assert not port.results[0].successful and 'does not exist' in port.results[0].reason   # kept the current port

    def frames():
        return [e for e in read_events(events) if e['kind'] == 'frame']

    assert call_service(probe, SetBool, 'servo/enable', SetBool.Request(data=False)).success
    wait_until(lambda: (v := t.diag_values()) and v[0] == b'\x01' and 'disabled' in v[1], 30, 'WARN disabled')
    for _ in range(3):
        t.publish_deg(contract.JOINT_NAMES, [10.0] * 4)
    wait_until(lambda: int(t.diag_values()[2]['targets_ignored_disabled']) >= 1, 30, 'ignored targets')
    assert call_service(probe, SetBool, 'servo/enable', SetBool.Request(data=True)).success
    n = int(t.diag_values()[2]['requests_sent'])
    wait_until(lambda: int(t.diag_values()[2]['requests_sent']) > n + 20, 30, 'polling after enabling')
    assert frames() == []                                # enabling replayed nothing
    wait_until(lambda: (t.publish_deg(contract.JOINT_NAMES, [25.0] * 4), t.diag_values()[2]['last_reject'])[1],
               30, 'a target beyond the tightened limit to be rejected', interval_s=0.2)
    assert '20.00°' in t.diag_values()[2]['last_reject']
    wait_until(lambda: (t.publish_deg(contract.JOINT_NAMES, [15.0] * 4), frames())[1], 30,
               'frames of an allowed target', interval_s=0.2)
    assert {f['position'] for f in frames()} == {round(811 + 391 / 45 * 15)}


def test_calibration_file_parameter(ros_probe, processes, tmp_path):
    env, probe = ros_probe
    cal = tmp_path / 'cal.yaml'
    # joint_3's servo mounted the other way round.
    cal.write_text('joints:\n  joint_3:\n    position: [[-45, 1202], [0, 811], [45, 420]]\n')
    events = tmp_path / 'events.jsonl'
    sim, path = processes.board_sim(env, '--events', str(events))
    processes.servo_driver(env, f'port:={path}', f'sc16a.calibration_file:={cal}')
    t = Topics(probe.node, path)
    wait_until(lambda: t.latest_deg() is not None, 60, 'joint_states')
    wait_until(lambda: (t.publish_deg(contract.JOINT_NAMES, [20.0] * 4),
                        len({e['channel'] for e in read_events(events) if e['kind'] == 'frame'}) == 4)[1],
               60, 'frames for all four joints', interval_s=0.2)
    wait_until(lambda: all(abs(a - 20.0) < 0.2 for a in t.latest_deg()), 60, 'joint_states at 20°')
    first = {}
    for e in read_events(events):
        if e['kind'] == 'frame':
            first.setdefault(e['channel'], e['position'])
    assert first == {1: 985, 2: 985, 3: 637, 4: 985}   # 811 ± 391/45 * 20


def test_invalid_calibration_file_exits_2_naming_it_and_writes_nothing(ros_probe, processes, tmp_path):
    env, _ = ros_probe
    cal = tmp_path / 'bad.yaml'
    cal.write_text('default:\n  speed: [[2, 1], [50, 0]]\n')
    events = tmp_path / 'events.jsonl'
    sim, path = processes.board_sim(env, '--events', str(events))
    drv = processes.servo_driver(env, f'port:={path}', f'sc16a.calibration_file:={cal}')
    wait_until(lambda: not drv.alive(), 60, 'servo_driver to exit on its bad calibration')
    err = drv.stderr()
    assert drv.stop() == 2, err
    assert 'sc16a.calibration_file' in err and 'speed[1]' in err and 'outside 1–63' in err, err
    assert not [e for e in read_events(events) if e['kind'] == 'rx']


def test_bad_channels_exit_2_naming_the_parameter(processes):
    from snake_msgs_py.testing import isolated_env
    drv = processes.servo_driver(isolated_env(), 'port:=/dev/null', 'sc16a.channels:=[1, 2, 2, 4]')
    wait_until(lambda: not drv.alive(), 60, 'servo_driver to exit on repeated channels')
    err = drv.stderr()
    assert drv.stop() == 2, err
    assert 'sc16a.channels' in err and 'repeat a channel' in err, err


def test_tiny_parameters_are_refused_and_a_limit_that_rejects_every_target_is_an_error(ros_probe, processes):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    env, probe = ros_probe
    sim, path = processes.board_sim(env)
    processes.servo_driver(env, f'port:={path}', 'diagnostics_period_s:=0.1')
    t = Topics(probe.node, path)
    wait_until(lambda: t.latest_deg() is not None, 60, 'joint_states')

    def set_param(name, value):
        p = Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))
        return call_service(probe, SetParameters, '/servo_driver/set_parameters',
                            SetParameters.Request(parameters=[p])).results[0]

    for name in ('poll_rate_hz', 'joint_limit_deg', 'sc16a.speed_tolerance', 'sc16a.max_bad_reply_share',
                 'sc16a.reply_tolerance_deg', 'sc16a.max_move_stretch'):
        for value in (1e-300, 0.0):
            result = set_param(name, value)
            assert not result.successful and name in result.reason, (name, value, result.reason)
    assert set_param('poll_rate_hz', 5.0).successful and set_param('poll_rate_hz', 30.0).successful
    n = len(t.states)
    wait_until(lambda: len(t.states) > n + 10, 30, 'joint_states going on after the rate changes')
    # A limit the gait's rows do not fit: every target refused, said as ERROR with the reason
    # for as long as it lasts (not only for the 2 s after a rejection).
    assert set_param('joint_limit_deg', 10.0).successful
    for _ in range(2):
        t.publish_deg(contract.JOINT_NAMES, [44.0] * 4)
    level, message, values = wait_until(
        lambda: (v := t.diag_values()) and v[0] == b'\x02' and 'in a row rejected' in v[1] and v,
        30, 'ERROR: every target rejected')
    assert '(10.00°)' in message and '(10.00°)' in values['last_reject']
