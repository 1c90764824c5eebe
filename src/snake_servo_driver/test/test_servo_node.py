"""servo_driver and board_sim as real processes on an isolated ROS graph."""

import math
import signal
import threading

from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt8MultiArray

from snake_msgs_py import contract, messages, qos
from snake_msgs_py.testing import wait_until

from snake_servo_driver import protocol
from snake_servo_driver.board_sim import read_events


class Topics:
    """Collects joint_states, servo_commands and /diagnostics on the probe."""

    def __init__(self, node) -> None:
        self.lock = threading.Lock()
        self.states: list[JointState] = []
        self.commands = bytearray()
        self.diags: list = []
        node.create_subscription(JointState, contract.JOINT_STATES, self._state, qos.STATES)
        node.create_subscription(UInt8MultiArray, contract.SERVO_COMMANDS, self._cmd, qos.COMMANDS)
        node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._diag, qos.DIAGNOSTICS)
        self.pub = node.create_publisher(JointState, contract.JOINT_TARGETS, qos.COMMANDS)
        self.node = node

    def _state(self, msg):
        with self.lock:
            self.states.append(msg)

    def _cmd(self, msg):
        with self.lock:
            self.commands += bytes(msg.data)

    def _diag(self, msg):
        with self.lock:
            self.diags += [s for s in msg.status if 'servo_driver' in s.name]

    def latest_deg(self):
        with self.lock:
            if not self.states:
                return None
            return [math.degrees(p) for p in self.states[-1].position]

    def diag_values(self):
        with self.lock:
            if not self.diags:
                return None
            s = self.diags[-1]
            return s.level, s.message, {kv.key: kv.value for kv in s.values}

    def publish_deg(self, names, angles_deg, speeds_deg_s=()):
        self.pub.publish(messages.joint_state(self.node.get_clock().now().to_msg(), names,
                                              [math.radians(a) for a in angles_deg],
                                              [math.radians(v) for v in speeds_deg_s]))


def test_target_to_joint_states_through_board_sim(ros_probe, processes, tmp_path):
    env, probe = ros_probe
    events = tmp_path / 'events.jsonl'
    sim, path = processes.board_sim(env, '--events', str(events))
    drv = processes.servo_driver(env, f'port:={path}')
    try:
        t = Topics(probe.node)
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
