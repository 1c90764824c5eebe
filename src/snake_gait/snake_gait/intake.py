"""The planner's cmd_vel intake: the newest command at most once per slot, whatever the executor.

rclpy's EventsExecutor (the robot process's) ignores callback groups and queues one event per
message, so there a cmd_vel flood costs a callback per message, and a process short of CPU
is left with a queue that delays every other callback in it (joint_states, the serial port)
for longer than the flood lasted (``benchmarks/cmd_vel_flood.py``). The intake subscribes on
a hidden node of its own (same namespace and topic, no parameters, no rosout), spun by a
SingleThreadedExecutor in its own thread behind a ``wake.Gate``: between the rate limit's
slots the subscription is out of the wait set and DDS keeps only the newest message (depth
1), so a flood costs one take per slot. Each slot's command is handed to the planner's
executor by ``notify`` (the planner resets a stopped timer, which wakes either executor).
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from snake_msgs_py import contract, qos
from snake_msgs_py.wake import Gate, OneShot, RateGate

# Most messages taken at a slot: the QoS keeps the newest only (one), and one that arrives
# while taking; a bound, so a slot never loops on a fast publisher.
MAX_TAKES = 4
# How long close() waits for the intake's thread (s).
JOIN_S = 2.0


class CmdVelIntake:
    """cmd_vel of ``owner``'s topic, serialised, handed over at most once per ``min_period_s``."""

    def __init__(self, owner: Node, msg_type: Any, min_period_s: float,
                 notify: Callable[[], None]) -> None:
        self._msg_type = msg_type
        self._notify = notify
        self._lock = threading.Lock()
        self._newest: bytes | None = None
        self.messages_seen = 0   # messages that reached Python (a flood: about one per slot)
        # The owner's resolved topic (its remappings and namespace); the intake's own node
        # takes no command-line arguments, so a node-name remap meant for the planner does
        # not rename this one too.
        topic = owner.resolve_topic_name(contract.CMD_VEL)
        self._node = rclpy.create_node(f'_{owner.get_name()}_cmd_vel', namespace=owner.get_namespace(),
                                       context=owner.context, use_global_arguments=False,
                                       start_parameter_services=False, enable_rosout=False)
        self._gate = Gate()
        self._slots = RateGate(min_period_s)
        self._sub = self._node.create_subscription(msg_type, topic, self._on_message,
                                                   qos.for_topic(contract.CMD_VEL), raw=True,
                                                   callback_group=self._gate)
        self._wake = OneShot(self._node, self._on_slot)
        self._executor = SingleThreadedExecutor(context=owner.context)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, name='cmd-vel-intake', daemon=True)
        self._thread.start()

    @property
    def topic(self) -> str:
        """The absolute topic name taken."""
        return str(self._sub.topic_name)

    def take(self) -> bytes | None:
        """The newest command not yet taken (serialised), or None."""
        with self._lock:
            raw, self._newest = self._newest, None
        return raw

    def close(self) -> None:
        """Stop the thread and destroy the intake's node (idempotent)."""
        if self._thread.is_alive():
            self._executor.shutdown(timeout_sec=JOIN_S)
            self._thread.join(JOIN_S)
        self._node.destroy_node()

    def _spin(self) -> None:
        try:
            self._executor.spin()
        except ExternalShutdownException:
            pass   # the context was shut down (Ctrl-C, SIGTERM): the planner is ending too

    def _on_message(self, raw: bytes) -> None:
        """A message the subscription delivered (the gate was open): offer it."""
        with self._lock:
            self._newest = raw
            self.messages_seen += 1
        self._offer()

    def _offer(self) -> None:
        """Hand the newest over now if the slot is open, then close the gate until the next slot."""
        now = time.monotonic()
        if self._slots.open(now):
            self._notify()
        self._gate.is_open = False
        self._wake.at_latest(self._slots.next_s, now)

    def _on_slot(self) -> None:
        """The next slot: take the newest message that waited in DDS, if any, and hand it over."""
        taken = None
        for _ in range(MAX_TAKES):
            with self._sub.handle:
                got = self._sub.handle.take_message(self._msg_type, True)
            if got is None:
                break
            taken = got[0]
        self._gate.is_open = True
        with self._lock:
            if taken is not None:
                self._newest = taken
                self.messages_seen += 1
            waiting = self._newest
        if waiting is not None:
            self._offer()
