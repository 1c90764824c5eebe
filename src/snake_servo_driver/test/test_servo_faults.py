"""Port and line faults injected by board_sim options; servo_driver reports and recovers."""

import math
import signal
import threading

from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from snake_msgs_py import contract, qos
from snake_msgs_py.testing import wait_until

OK, ERROR = b'\x00', b'\x02'


class Watch:
    """Latest /diagnostics status of servo_driver and joint_states count."""

    def __init__(self, node, port: str) -> None:
        self.port = port   # /diagnostics of this test's driver only (hardware_id = port)
        self.lock = threading.Lock()
        self.status = None
        self.states = 0
        self.last_state = None
        node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._diag, qos.DIAGNOSTICS)
        node.create_subscription(JointState, contract.JOINT_STATES, self._state, qos.STATES)

    def _diag(self, msg):
        for s in msg.status:
            if 'servo_driver' in s.name and s.hardware_id == self.port:
                with self.lock:
                    self.status = (s.level, s.message, {kv.key: kv.value for kv in s.values})

    def _state(self, msg):
        with self.lock:
            self.states += 1
            self.last_state = list(msg.position)

    def level(self, want, **at_least):
        with self.lock:
            st = self.status
        if st is None or st[0] != want:
            return None
        return all(float(st[2][k]) >= v for k, v in at_least.items()) and st

    def states_since(self, n):
        with self.lock:
            return self.states > n + 5


def test_port_missing_dropped_board_restarted_and_mute(ros_probe, processes, tmp_path):
    env, probe = ros_probe
    link = str(tmp_path / 'board-link')
    drv = processes.servo_driver(env, f'port:={link}', 'diagnostics_period_s:=0.1')
    w = Watch(probe.node, link)
    _, message, _ = wait_until(lambda: w.level(ERROR), 60, 'ERROR while the port is missing')
    assert 'cannot open' in message and link in message
    # The board appears: the driver opens it and reports.
    sim_a, _ = processes.board_sim(env, '--link', link, '--down-s', '1.0')
    wait_until(lambda: w.level(OK, replies=8), 60, 'OK once the board is there')
    # The board drops its pseudo-terminal for a second, then comes back under the same link.
    sim_a.proc.send_signal(signal.SIGUSR1)
    wait_until(lambda: w.level(ERROR), 60, 'ERROR while the port is gone')
    n = w.states
    wait_until(lambda: w.level(OK, reconnects=1) and w.states_since(n), 60, 'recovery after the drop')
    # The board process exits; a new, mute one takes its place.
    assert sim_a.stop(signal.SIGTERM) == 0
    wait_until(lambda: w.level(ERROR), 60, 'ERROR after board_sim exited')
    sim_b, _ = processes.board_sim(env, '--link', link, '--mute')
    # A mute board never passes the start-up check: ERROR saying why, no frame written.
    _, message, values = wait_until(lambda: w.level(ERROR, reconnects=2, timeouts=4), 60, 'ERROR with no replies')
    assert 'no position frame until every joint answers plausibly' in message
    sim_b.proc.send_signal(signal.SIGUSR2)   # un-mute
    n = w.states
    wait_until(lambda: w.level(OK) and w.states_since(n), 60, 'OK once replies return')
    assert drv.alive()
    assert drv.stop(signal.SIGINT) == 0
    assert sim_b.stop(signal.SIGINT) == 0
    assert 'Traceback' not in drv.stderr()


def test_garbage_and_truncated_replies(ros_probe, processes):
    env, probe = ros_probe
    sim, path = processes.board_sim(env, '--garbage-rate', '0.3', '--truncate-rate', '0.2',
                                    '--initial-deg', '-20', '--seed', '3')
    drv = processes.servo_driver(env, f'port:={path}', 'diagnostics_period_s:=0.1')
    w = Watch(probe.node, path)
    _, _, values = wait_until(lambda: w.level(OK, resyncs=5, garbage_bytes=5, replies=40) or
                              w.level(b'\x01', resyncs=5, garbage_bytes=5, replies=40), 60,
                              'replies through the noise, counted')
    assert int(values['timeouts']) > 0          # truncated replies never complete
    # The probe may match the driver's joint_states after its /diagnostics: wait for one.
    wait_until(lambda: w.last_state is not None, 30, 'joint_states through the noise')
    assert all(abs(math.degrees(p) + 20.0) < 0.2 for p in w.last_state)
    assert drv.stop(signal.SIGINT) == 0 and sim.stop(signal.SIGINT) == 0
