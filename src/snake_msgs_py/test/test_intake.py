"""intake: a flood reaches Python about ``keep`` times a slot, on the EventsExecutor too; the owner gets the newest."""

from __future__ import annotations

import threading
import time
from typing import Iterator

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist, Vector3
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from snake_msgs_py import contract, qos
from snake_msgs_py.intake import Batch, Intake, max_takes_per_slot
from snake_msgs_py.testing import wait_until

PERIOD_S = 0.05


@pytest.fixture
def owner(context: Context) -> Iterator[Node]:
    """A node on rclpy's EventsExecutor (which would run a callback per message of its own
    subscriptions), spun in short slices as runtime.spin does: a timer reset from another
    thread while rclpy 7.1's EventsExecutor.spin() waits blocks for good."""
    node = Node('gait_planner', namespace='/snake', context=context, start_parameter_services=False)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    stop = threading.Event()

    def slices() -> None:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    spin = threading.Thread(target=slices, daemon=True)
    spin.start()
    yield node
    stop.set()
    spin.join(2.0)
    executor.shutdown(timeout_sec=2.0)
    node.destroy_node()


def _flood(publish, seconds: float) -> int:
    """Call publish(i) for i = 0, 1, … as fast as possible for ``seconds``; the count."""
    t0, sent = time.monotonic(), 0
    while time.monotonic() - t0 < seconds:
        publish(sent)
        sent += 1
    return sent


def test_a_flood_reaches_python_once_per_slot_and_the_owner_gets_the_newest(context, owner):
    got: list[float] = []
    batches: list[int] = []

    def on_batch(batch: Batch) -> None:
        batches.append(len(batch))
        got.append(deserialize_message(batch[-1], Twist).linear.x)

    intake = Intake(owner)
    inlet = intake.subscribe(Twist, contract.CMD_VEL, PERIOD_S, on_batch)
    talker = Node('teleop', namespace='/snake', context=context, start_parameter_services=False)
    pub = talker.create_publisher(Twist, contract.CMD_VEL, qos.for_topic(contract.CMD_VEL))
    try:
        assert inlet.topic == '/snake/cmd_vel'
        wait_until(lambda: pub.get_subscription_count() > 0, 30, 'the intake subscribed')
        names = owner.get_node_names_and_namespaces()
        assert ('_gait_planner_intake', '/snake') in names   # hidden: ros2 node list omits it
        t0 = time.monotonic()
        sent = _flood(lambda i: pub.publish(Twist(linear=Vector3(x=float(i)))), 1.0)
        last = float(sent - 1)
        # The newest command arrives (within a slot or two of the flood's end).
        wait_until(lambda: got and got[-1] == last, 30, 'the newest command handed over')
        slots = (time.monotonic() - t0) / PERIOD_S + 2
        assert sent > 10 * slots, (sent, slots)   # a flood, well over the slots' rate
        # A few messages a slot reached Python, whatever the rate.
        assert inlet.messages_seen <= max_takes_per_slot(1) * slots, (inlet.messages_seen, sent, slots)
        assert len(got) <= slots and set(batches) == {1}, (len(got), slots, set(batches))
    finally:
        intake.close()
        talker.destroy_node()
    assert not intake.running


def _report(name: str, i: int) -> DiagnosticArray:
    return DiagnosticArray(status=[DiagnosticStatus(name=name, message=str(i))])


def test_keep_hands_over_a_slots_messages_oldest_first_so_a_flood_does_not_hide_a_rare_one(context, owner):
    keep = contract.QOS_DIAGNOSTICS.depth
    seen: list[tuple[str, int]] = []
    sizes: list[int] = []

    def on_batch(batch: Batch) -> None:
        sizes.append(len(batch))
        for raw in batch:
            s = deserialize_message(raw, DiagnosticArray).status[0]
            seen.append((s.name, int(s.message)))

    intake = Intake(owner)
    inlet = intake.subscribe(DiagnosticArray, contract.DIAGNOSTICS, PERIOD_S, on_batch, keep=keep)
    talker = Node('others', context=context, start_parameter_services=False)
    pub = talker.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, qos.for_topic(contract.DIAGNOSTICS))
    try:
        wait_until(lambda: pub.get_subscription_count() > 0, 30, 'the intake subscribed')
        # A few reports at once, fewer than keep: every one is handed over, in order.
        for i in range(keep - 2):
            pub.publish(_report('driver', i))
        wait_until(lambda: len(seen) == keep - 2, 30, 'the burst handed over')
        assert seen == [('driver', i) for i in range(keep - 2)]
        # A flood from another node, then one report of the driver's: it is handed over.
        t0 = time.monotonic()
        sent = _flood(lambda i: pub.publish(_report('flood', i)), 1.0)
        pub.publish(_report('driver', 999))
        wait_until(lambda: ('driver', 999) in seen, 30, "the driver's report after the flood")
        slots = (time.monotonic() - t0) / PERIOD_S + 2
        assert sent > 10 * keep * slots, (sent, slots)
        assert max(sizes) <= keep
        assert inlet.messages_seen <= max_takes_per_slot(keep) * slots + keep, (inlet.messages_seen, slots)
        flood = [i for name, i in seen if name == 'flood']
        assert flood == sorted(flood)   # oldest first within and across slots
    finally:
        intake.close()
        talker.destroy_node()
    assert not intake.running


def test_keep_must_be_at_least_one(context, owner):
    intake = Intake(owner)
    try:
        with pytest.raises(ValueError, match='keep 0'):
            intake.subscribe(Twist, contract.CMD_VEL, PERIOD_S, lambda batch: None, keep=0)
    finally:
        intake.close()


@pytest.mark.parametrize('kind', ['events', 'python'])
def test_an_exception_in_on_batch_reaches_the_owners_spin_on_either_executor(context, kind):
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String
    node = Node('planner', context=context, start_parameter_services=False)
    executor = EventsExecutor(context=context) if kind == 'events' else SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def boom(batch: Batch) -> None:
        raise RuntimeError(f'on_batch failed on {len(batch)} message(s)')

    intake = Intake(node)
    intake.subscribe(String, contract.SERVO_CONFIG, PERIOD_S, boom)
    pub = node.create_publisher(String, contract.SERVO_CONFIG, qos.for_topic(contract.SERVO_CONFIG))
    pub.publish(String(data='{}'))   # latched: the intake gets it once matched
    try:
        # Not a crash of the process (a task's exception would make rclpy 7.1's
        # EventsExecutor segfault): the spinner sees it, as a callback's.
        with pytest.raises(RuntimeError, match=r'on_batch failed on 1 message\(s\)'):
            wait_until(lambda: executor.spin_once(timeout_sec=0.05), 30, 'the exception')
    finally:
        intake.close()
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()
