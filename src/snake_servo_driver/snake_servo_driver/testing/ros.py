"""ROS-side test support of snake_servo_driver (its node tests; not used at run time)."""

from __future__ import annotations

import math
import threading

from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt8MultiArray

from snake_msgs_py import contract, messages, qos
from snake_msgs_py import testing
from snake_msgs_py.testing import wait_until


class Topics:
    """Collects joint_states, servo_commands and /diagnostics on the probe."""

    def __init__(self, node, port: str) -> None:
        self.port = port   # /diagnostics of this test's driver only (hardware_id = port)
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
            self.diags += [s for s in msg.status if 'servo_driver' in s.name and s.hardware_id == self.port]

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


def call_service(probe, srv_type, name, request):
    """Call service ``name`` from the probe's node and wait for its reply."""
    client = probe.node.create_client(srv_type, name)
    wait_until(lambda: client.service_is_ready(), 60, f'service {name}')
    return testing.call_service(client, request, f'reply of {name}')
