"""servo_driver (board dynamixel) and dxl_sim as real processes: moves, limits, faults, e-stop, replug."""

import math
import os
import signal

from std_srvs.srv import SetBool, Trigger

from snake_msgs_py import contract
from snake_msgs_py.testing import wait_until

from snake_servo_driver.sim.pty import read_arrivals
from snake_servo_driver.testing.ros import Topics, call_service

NAMES = contract.JOINT_NAMES
ERROR, WARN, OK = b'\x02', b'\x01', b'\x00'


def _driver(processes, env, path, *params):
    return processes.servo_driver(env, f'port:={path}', 'board:=dynamixel', *params)


def _send_until(t, target_deg, speeds_deg_s, arrivals, goals, what):
    """Publish the target until the simulator's truth shows every joint arrived at ``goals``."""
    def arrived():
        rows = read_arrivals(arrivals) if arrivals.exists() else []
        done = {r['id'] for r in rows if r['goal_position'] == goals.get(r['id']) and not r['superseded']}
        if done != set(goals):
            t.publish_deg(NAMES, target_deg, speeds_deg_s)
            return None
        return rows
    return wait_until(arrived, 60, what, interval_s=0.3)


def _diag(t, predicate, what):
    return wait_until(lambda: (v := t.diag_values()) and predicate(*v) and v, 60, what)


def test_targets_move_every_joint_in_one_packet_and_joint_states_are_si(ros_probe, processes, tmp_path):
    env, probe = ros_probe
    arrivals = tmp_path / 'arrivals.csv'
    sim, path = processes.dxl_sim(env, '--arrivals', str(arrivals))
    drv = _driver(processes, env, path)
    t = Topics(probe.node, path)
    wait_until(lambda: t.latest_deg() is not None, 60, 'joint_states from servo_driver')
    msg = t.states[-1]
    assert list(msg.name) == list(NAMES) and len(msg.velocity) == 4 and len(msg.effort) == 4
    goals = {1: 1536, 2: 2560, 3: 1536, 4: 2560}   # ∓45° = 2048 ∓ 512
    rows = _send_until(t, [-45.0, 45.0, -45.0, 45.0], [95.0] * 4, arrivals, goals, 'the first move')
    move = [r for r in rows if r['goal_position'] == goals[r['id']]][:4]
    # One Sync Write: the same command time and the same move time on every servo.
    assert len({r['command_time_ns'] for r in move}) == 1
    assert {r['profile_velocity'] for r in move} == {round(45 / 95 * 1e3)}
    assert all(r['time_based'] == 1 for r in move)
    wait_until(lambda: all(abs(a - b) < 0.2 for a, b in zip(t.latest_deg(), [-45, 45, -45, 45])),
               30, 'joint_states at the target')
    level, message, values = _diag(t, lambda lv, m, v: int(v['moves_sent']) >= 1, 'diagnostics')
    assert level == OK, message
    assert values['joint_3.id'] == '3' and values['joint_1.model'] == 'XL430-W250'
    # A target beyond the limit is refused before the bus; nothing new arrives.
    n = len(read_arrivals(arrivals))
    t.publish_deg(NAMES, [50.0, 0, 0, 0])
    _diag(t, lambda lv, m, v: 'limit' in v.get('last_reject', '') or 'outside' in v.get('last_reject', ''),
          'the rejection on /diagnostics')
    assert len(read_arrivals(arrivals)) == n
    assert t.commands, 'servo_commands carried the packets'
    assert drv.stop(signal.SIGTERM) == 0, drv.stderr()
    assert sim.stop(signal.SIGTERM) == 0, sim.stderr()
    assert 'Traceback' not in drv.stderr() + sim.stderr()


def test_hardware_error_holds_the_gait_until_reboot(ros_probe, processes, tmp_path):
    env, probe = ros_probe
    arrivals = tmp_path / 'arrivals.csv'
    sim, path = processes.dxl_sim(env, '--arrivals', str(arrivals), '--hw-error', '2:overload',
                                  '--fault-after', '100000')
    drv = _driver(processes, env, path)
    t = Topics(probe.node, path)
    _send_until(t, [10.0] * 4, [95.0] * 4, arrivals, dict.fromkeys((1, 2, 3, 4), 2048 + 114), 'a first move')
    os.kill(sim.proc.pid, signal.SIGUSR2)   # the overload comes on
    level, message, values = _diag(t, lambda lv, m, v: lv == ERROR and 'ID 2' in m, 'the fault on /diagnostics')
    assert 'overload' in message and 'gait held' in message, message
    wait_until(lambda: 'ID 2 (joint_2)' in drv.stderr() and 'overload' in drv.stderr(), 30,
               'the overload in the driver log')
    assert 'overload' in values['joint_2.fault']
    n = len(read_arrivals(arrivals))
    for _ in range(5):
        t.publish_deg(NAMES, [-10.0] * 4, [95.0] * 4)
    _diag(t, lambda lv, m, v: int(v['targets_held_fault']) >= 1, 'targets held')
    assert len(read_arrivals(arrivals)) == n
    os.kill(sim.proc.pid, signal.SIGUSR2)   # the cause is gone; the servo still needs a reboot
    # The simulator takes the signal in its own time; on a loaded machine its answer to a
    # reboot can miss the read margin: ask again until it answers (a deadline, not a sleep).
    reply = wait_until(lambda: (r := call_service(probe, Trigger, contract.SERVO_REBOOT,
                                                  Trigger.Request())).success and r, 60,
                       'a reboot the servo answers', interval_s=0.5)
    assert 'ID 2' in reply.message, reply.message
    _diag(t, lambda lv, m, v: lv == OK, 'OK after the reboot')
    _send_until(t, [-10.0] * 4, [95.0] * 4, arrivals, dict.fromkeys((1, 2, 3, 4), 2048 - 114), 'moves again')
    assert drv.stop(signal.SIGTERM) == 0, drv.stderr()
    assert 'Traceback' not in drv.stderr()


def test_silent_servo_is_named_and_the_driver_keeps_running(ros_probe, processes, tmp_path):
    env, probe = ros_probe
    sim, path = processes.dxl_sim(env, '--silent', '3', '--bad-crc', '4', '--fault-after', '100000')
    drv = _driver(processes, env, path)
    t = Topics(probe.node, path)
    _diag(t, lambda lv, m, v: lv == OK, 'OK before the faults')
    os.kill(sim.proc.pid, signal.SIGUSR2)
    level, message, values = _diag(t, lambda lv, m, v: 'ID 3' in m and 'ID 4' in m, 'both faults named')
    assert level == ERROR and 'no answer' in values['joint_3.fault'] and 'corrupt' in values['joint_4.fault']
    # Logged by the node that sees it, once per episode, with the ID, joint and reason.
    wait_until(lambda: 'ID 3 (joint_3)' in drv.stderr() and 'ID 4 (joint_4)' in drv.stderr(), 30,
               'the faults in the driver log')
    os.kill(sim.proc.pid, signal.SIGUSR2)
    _diag(t, lambda lv, m, v: lv == OK, 'OK once they answer again')
    assert drv.alive()
    assert drv.stop(signal.SIGTERM) == 0, drv.stderr()


def test_enable_false_turns_torque_off_and_writes_no_goal(ros_probe, processes, tmp_path):
    env, probe = ros_probe
    arrivals = tmp_path / 'arrivals.csv'
    sim, path = processes.dxl_sim(env, '--arrivals', str(arrivals))
    drv = _driver(processes, env, path)
    t = Topics(probe.node, path)
    _diag(t, lambda lv, m, v: lv == OK, 'OK')
    assert call_service(probe, SetBool, contract.SERVO_ENABLE, SetBool.Request(data=False)).success
    level, message, values = _diag(t, lambda lv, m, v: lv == WARN, 'the e-stop on /diagnostics')
    assert values['torque'] == 'off' and 'torque off' in message
    for _ in range(5):
        t.publish_deg(NAMES, [20.0] * 4, [95.0] * 4)
    _diag(t, lambda lv, m, v: int(v['targets_ignored_disabled']) >= 1, 'targets ignored')
    assert not arrivals.exists() or read_arrivals(arrivals) == [] or all(
        r['goal_position'] != 2048 + 228 for r in read_arrivals(arrivals))
    assert call_service(probe, SetBool, contract.SERVO_ENABLE, SetBool.Request(data=True)).success
    _send_until(t, [20.0] * 4, [95.0] * 4, arrivals, dict.fromkeys((1, 2, 3, 4), 2048 + 228), 'moves after enable')
    assert drv.stop(signal.SIGTERM) == 0, drv.stderr()


def test_bus_unplugged_and_back_is_reopened(ros_probe, processes, tmp_path):
    env, probe = ros_probe
    link = tmp_path / 'ttyDXL'
    sim, _ = processes.dxl_sim(env, '--link', str(link), '--down-s', '1.5')
    drv = _driver(processes, env, str(link))
    t = Topics(probe.node, str(link))
    _diag(t, lambda lv, m, v: lv == OK, 'OK')
    os.kill(sim.proc.pid, signal.SIGUSR1)   # the port goes away for 1.5 s
    _diag(t, lambda lv, m, v: lv == ERROR, 'the lost bus on /diagnostics')
    level, message, values = _diag(t, lambda lv, m, v: lv == OK and int(v['reconnects']) >= 1, 'reopened')
    assert drv.alive()
    assert drv.stop(signal.SIGTERM) == 0, drv.stderr()
    assert 'Traceback' not in drv.stderr()


def test_bad_board_configuration_exits_2_naming_the_parameter(processes, tmp_path):
    from snake_msgs_py.testing import isolated_env
    env = isolated_env()
    for params, name in ((('board:=dynamixel', 'dynamixel.ids:=[1, 1, 2, 3]'), 'dynamixel.ids'),
                         (('board:=dynamixel', 'dynamixel.directions:=[1, 1, 1]'), 'dynamixel.directions'),
                         (('board:=dynamixel', 'dynamixel.baudrate:=12345'), 'dynamixel.baudrate'),
                         # an old name's value is taken, so its refusal names the new one
                         (('board:=dynamixel', 'dxl_baudrate:=12345'), 'dynamixel.baudrate'),
                         (('board:=can',), 'board')):
        drv = processes.servo_driver(env, 'port:=/dev/null', *params)
        wait_until(lambda: not drv.alive(), 60, f'servo_driver to refuse {params}')
        assert drv.stop() == 2, drv.stderr()
        assert f'parameter {name}' in drv.stderr() and 'Traceback' not in drv.stderr(), drv.stderr()
