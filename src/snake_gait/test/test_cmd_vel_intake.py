"""intake.CmdVelIntake: a cmd_vel flood reaches Python about once per slot, on the EventsExecutor too."""

from __future__ import annotations

import threading
import time
from typing import Iterator

import pytest
import rclpy
from geometry_msgs.msg import Twist
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from snake_msgs_py import contract, qos
from snake_msgs_py.testing import isolated_env, wait_until

from snake_gait.intake import CmdVelIntake

PERIOD_S = 0.05


@pytest.fixture
def context() -> Iterator[Context]:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(isolated_env()['ROS_DOMAIN_ID']))
    yield ctx
    ctx.try_shutdown()


def test_a_flood_reaches_python_once_per_slot_and_the_owner_gets_the_newest(context):
    # The owner on rclpy's EventsExecutor, which would deliver every message to a callback
    # of its own node: the intake's node and executor keep the flood out of it.
    owner = Node('gait_planner', namespace='/snake', context=context,
                 start_parameter_services=False)
    executor = EventsExecutor(context=context)
    executor.add_node(owner)
    got: list[float] = []
    ready = owner.create_timer(0.0001, lambda: (ready.cancel(), _take()), autostart=False)
    intake = CmdVelIntake(owner, Twist, PERIOD_S, ready.reset)

    def _take() -> None:
        raw = intake.take()
        if raw is not None:
            got.append(deserialize_message(raw, Twist).linear.x)

    # Short slices, as runtime.spin does (a timer reset from another thread while rclpy 7.1's
    # EventsExecutor.spin() waits blocks for good).
    stop = threading.Event()

    def slices() -> None:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    spin = threading.Thread(target=slices, daemon=True)
    spin.start()
    talker = Node('teleop', namespace='/snake', context=context, start_parameter_services=False)
    pub = talker.create_publisher(Twist, contract.CMD_VEL, qos.for_topic(contract.CMD_VEL))
    try:
        assert intake.topic == '/snake/cmd_vel'
        wait_until(lambda: pub.get_subscription_count() > 0, 30, 'the intake subscribed')
        names = owner.get_node_names_and_namespaces()
        assert ('_gait_planner_cmd_vel', '/snake') in names   # hidden: ros2 node list omits it
        t0 = time.monotonic()
        sent = 0
        while time.monotonic() - t0 < 1.0:
            msg = Twist()
            msg.linear.x = float(sent)
            pub.publish(msg)
            sent += 1
        last = float(sent - 1)
        # The newest command arrives (within a slot or two of the flood's end).
        wait_until(lambda: got and got[-1] == last, 30, 'the newest command handed over')
        elapsed = time.monotonic() - t0
        slots = elapsed / PERIOD_S + 2
        assert sent > 10 * slots, (sent, slots)   # a flood, well over the slots' rate
        # About one message a slot reached Python (at most MAX_TAKES when taken at a slot).
        assert intake.messages_seen <= 4 * slots, (intake.messages_seen, sent, slots)
        assert len(got) <= slots, (len(got), slots)
    finally:
        intake.close()
        stop.set()
        spin.join(2.0)
        executor.shutdown(timeout_sec=2.0)
        talker.destroy_node()
        owner.destroy_node()
    assert not intake._thread.is_alive()
