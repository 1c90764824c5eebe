"""servo_driver as a managed node: configure opens and checks, activate lets frames through,
deactivate writes nothing, cleanup closes, shutdown from any state; autostart as before."""

from __future__ import annotations

import signal

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState

from snake_msgs_py import contract
from snake_msgs_py.testing import wait_until

from snake_servo_driver.testing.ros import Topics, call_service


def _state(probe) -> str:
    return call_service(probe, GetState, '/servo_driver/get_state', GetState.Request()).current_state.label


def _change(probe, transition: int) -> bool:
    request = ChangeState.Request()
    request.transition.id = transition
    return call_service(probe, ChangeState, '/servo_driver/change_state', request).success


def _diag_after(t: Topics, seen: int, state: str):
    """The values of a /diagnostics report newer than the first ``seen`` ones, in lifecycle ``state``."""
    def newer():
        with t.lock:
            fresh = t.diags[seen:]
        for status in reversed(fresh):
            values = {kv.key: kv.value for kv in status.values}
            if values.get('lifecycle') == state:
                return values
        return None
    return wait_until(newer, 60, f'/diagnostics in lifecycle state {state}')


def test_lifecycle_transitions_gate_the_port(ros_probe, processes):
    env, probe = ros_probe
    sim, path = processes.board_sim(env)
    drv = processes.servo_driver(env, f'port:={path}', 'autostart:=false', 'diagnostics_period_s:=0.1')
    t = Topics(probe.node, path)
    target = [20.0, -20.0, 20.0, -20.0]
    try:
        values = _diag_after(t, 0, 'unconfigured')
        assert int(values['requests_sent']) == 0 and int(values['frames_sent']) == 0   # port untouched
        assert _state(probe) == 'unconfigured'
        assert _change(probe, Transition.TRANSITION_CONFIGURE)
        assert _state(probe) == 'inactive'
        assert 'configured: port' in drv.stderr() and int(_diag_after(t, 0, 'inactive')['checks_passed']) == 1
        assert _change(probe, Transition.TRANSITION_ACTIVATE)
        wait_until(lambda: (t.publish_deg(contract.JOINT_NAMES, target, [95.0] * 4),
                            (d := t.latest_deg()) and all(abs(a - b) < 0.5 for a, b in zip(d, target)))[1],
                   60, 'the joints at the target while active', interval_s=0.2)

        # Inactive: targets are refused and nothing is written, not even polls.
        assert _change(probe, Transition.TRANSITION_DEACTIVATE)
        with t.lock:
            seen = len(t.diags)
        before = _diag_after(t, seen, 'inactive')
        wait_until(lambda: (t.publish_deg(contract.JOINT_NAMES, [0.0] * 4, [95.0] * 4),
                            'inactive: target not taken' in drv.stderr())[1],
                   60, 'a target refused while inactive', interval_s=0.2)
        with t.lock:
            seen = len(t.diags)
        after = _diag_after(t, seen, 'inactive')
        for key in ('bytes_sent', 'frames_sent', 'requests_sent', 'targets_accepted'):
            assert after[key] == before[key], (key, before[key], after[key])

        # Active again: the next target moves the joints.
        assert _change(probe, Transition.TRANSITION_ACTIVATE)
        wait_until(lambda: (t.publish_deg(contract.JOINT_NAMES, [0.0] * 4, [95.0] * 4),
                            (d := t.latest_deg()) and all(abs(a) < 0.5 for a in d))[1],
                   60, 'the joints back at 0 once active again', interval_s=0.2)

        # Cleanup closes the port; configure opens and checks it again.
        assert _change(probe, Transition.TRANSITION_DEACTIVATE)
        assert _change(probe, Transition.TRANSITION_CLEANUP)
        assert _state(probe) == 'unconfigured' and 'cleaned up: port' in drv.stderr()
        assert _change(probe, Transition.TRANSITION_CONFIGURE)
        assert int(_diag_after(t, 0, 'inactive')['checks_passed']) >= 1
        assert _change(probe, Transition.TRANSITION_INACTIVE_SHUTDOWN)
        assert _state(probe) == 'finalized'
        assert drv.alive()
    finally:
        assert drv.stop(signal.SIGINT) == 0, drv.stderr()
        assert sim.stop(signal.SIGINT) == 0
    assert 'Traceback' not in drv.stderr()


def test_configure_fails_without_a_device_and_autostart_reaches_active(ros_probe, processes, tmp_path):
    env, probe = ros_probe
    link = str(tmp_path / 'board-link')
    drv = processes.servo_driver(env, f'port:={link}', 'autostart:=false', 'configure_timeout_s:=0.5')
    try:
        assert not _change(probe, Transition.TRANSITION_CONFIGURE)
        assert _state(probe) == 'unconfigured' and 'configure failed' in drv.stderr()
    finally:
        assert drv.stop(signal.SIGINT) == 0, drv.stderr()
    # autostart (the default): the board comes later, the driver goes to active by itself.
    auto = processes.servo_driver(env, f'port:={link}')
    sim, _ = processes.board_sim(env, '--link', link)
    try:
        wait_until(lambda: _state(probe) == 'active', 60, 'autostart to reach active')
        assert 'active: target frames allowed' in auto.stderr()
    finally:
        assert auto.stop(signal.SIGINT) == 0, auto.stderr()
        assert sim.stop(signal.SIGINT) == 0
