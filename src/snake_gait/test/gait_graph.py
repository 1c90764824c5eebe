"""Test helper: an in-process rclpy node in its own isolated graph (domain), spun in a thread."""

from __future__ import annotations


import pytest

from snake_msgs_py.testing import GraphProbe, NodeProcess, executable, isolated_env, wait_until



def exit_code(proc: NodeProcess, timeout_s: float, what: str) -> int:
    """Wait (with a deadline) for ``proc`` to exit by itself; its exit code. Stopped either way."""
    try:
        wait_until(lambda: not proc.alive(), timeout_s, what)
    finally:
        code = proc.stop()
    return code


class GaitProbe(GraphProbe):
    """A test node in an isolated ROS graph, spinning from construction; ``env`` for node processes."""

    def __init__(self) -> None:
        super().__init__(isolated_env(), 'gait_test_probe')
        self.__enter__()


@pytest.fixture
def graph():
    """A GaitProbe for one test, closed after it."""
    g = GaitProbe()
    yield g
    g.close()


class FakeServo:
    """A stand-in for servo_driver: follows joint_targets at their speeds and echoes joint_states.

    ``frozen`` stops the joints (joint_states keep coming); ``silent`` stops joint_states.
    """

    def __init__(self, graph: GaitProbe, start_deg, rate_hz: float = 50.0) -> None:
        import math
        import time

        from sensor_msgs.msg import JointState

        from snake_msgs_py import contract, messages, qos

        self._math, self._time = math, time
        self._graph = graph
        self.pose_rad = [math.radians(v) for v in start_deg]
        self.names = contract.joint_names(len(self.pose_rad))
        self.goal_rad = list(self.pose_rad)
        self.speed_rad_s = [0.0] * len(self.pose_rad)
        self.targets: list = []
        self.frozen = False
        self.silent = False
        self._last = time.monotonic()
        self._messages = messages
        node = graph.node
        self._pub = node.create_publisher(JointState, contract.JOINT_STATES,
                                          qos.for_topic(contract.JOINT_STATES))
        node.create_subscription(JointState, contract.JOINT_TARGETS, self._on_target,
                                 qos.for_topic(contract.JOINT_TARGETS))
        node.create_timer(1.0 / rate_hz, self._on_tick)

    def _on_target(self, msg) -> None:
        with self._graph.lock:
            # The joints ran on the previous target until this one came (a servo does not
            # take a command before it arrives).
            self._advance(self._time.monotonic())
            self.targets.append(msg)
            self.goal_rad = list(msg.position)
            self.speed_rad_s = list(msg.velocity)

    def _advance(self, now: float) -> None:
        dt, self._last = now - self._last, now
        if self.frozen:
            return
        for j, (p, g, v) in enumerate(zip(self.pose_rad, self.goal_rad, self.speed_rad_s)):
            step = v * dt
            self.pose_rad[j] = g if abs(g - p) <= step else p + self._math.copysign(step, g - p)

    def _on_tick(self) -> None:
        with self._graph.lock:
            self._advance(self._time.monotonic())
            if self.silent:
                return
            msg = self._messages.joint_state(self._graph.node.get_clock().now().to_msg(),
                                             self.names, self.pose_rad)
        self._pub.publish(msg)


class Collector:
    """Collects every message of a topic (thread-safe snapshot via .items())."""

    def __init__(self, graph: GaitProbe, msg_type, topic: str, qos_profile) -> None:
        self._graph = graph
        self._items: list = []
        graph.node.create_subscription(msg_type, topic, self._on_msg, qos_profile)

    def _on_msg(self, msg) -> None:
        with self._graph.lock:
            self._items.append(msg)

    def items(self) -> list:
        """A copy of what arrived so far."""
        with self._graph.lock:
            return list(self._items)


def gait_status(diag_msg) -> dict | None:
    """The gait planner's status of a DiagnosticArray as a dict (level, message, values)."""
    for status in diag_msg.status:
        if 'gait planner' in status.name:
            out = {kv.key: kv.value for kv in status.values}
            out['_level'] = int.from_bytes(status.level, 'little') if isinstance(
                status.level, bytes) else int(status.level)
            out['_message'] = status.message
            return out
    return None


def call_trigger(graph: GaitProbe, service: str, timeout_s: float = 20.0):
    """Call a std_srvs/Trigger service of the graph; the response."""
    from std_srvs.srv import Trigger

    from snake_msgs_py.testing import wait_until

    client = graph.node.create_client(Trigger, service)
    wait_until(lambda: client.service_is_ready(), timeout_s, f'service {service}')
    future = client.call_async(Trigger.Request())
    wait_until(future.done, timeout_s, f'reply of {service}')
    graph.node.destroy_client(client)
    return future.result()


def set_parameters(graph: GaitProbe, node_name: str, **values):
    """Set parameters on a remote node; the list of SetParametersResult."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    from snake_msgs_py.testing import call_service, wait_until

    client = graph.node.create_client(SetParameters, f'/{node_name}/set_parameters')
    wait_until(lambda: client.service_is_ready(), 20.0, f'{node_name} parameter service')
    request = SetParameters.Request()
    request.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
    # Setting the same values twice is harmless: a lost reply is answered by a resend.
    reply = call_service(client, request, f'{node_name} set_parameters reply', timeout_s=20.0)
    graph.node.destroy_client(client)
    return list(reply.results)
