"""A node's subscriptions that other nodes can flood, taken off its executor and handed over per slot.

rclpy's EventsExecutor (the robot process's) ignores callback groups and queues one event
per message, so a flood on any one topic costs a callback per message, and a process short of
CPU is left with a queue that delays every other callback in it (the servo driver's serial
port, the planner's feedback) for longer than the flood lasted (``scripts/bench_flood.py``).
An ``Intake`` subscribes on a hidden node of its own (the owner's namespace and resolved
topic names, no parameters, no rosout), spun by a SingleThreadedExecutor in its own thread.
Each topic is an ``Inlet`` behind a ``wake.Gate``: a message within its rate limit is handed
over as it comes; one that comes sooner closes the gate until the next slot, and meanwhile
the subscription is out of the wait set and DDS keeps only the newest messages (the topic's
QoS depth), so a flood costs at most ``keep`` takes per slot. A slot's messages are handed to
the owner on the owner's executor: the inlet resets a stopped timer of the owner's (which
wakes either executor) and the timer's callback gets them, oldest first.
"""

from __future__ import annotations

import copy
import threading
import time
from collections import deque
from typing import Any, Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from snake_msgs_py import qos
from snake_msgs_py.wake import Gate, OneShot, RateGate

# How long close() waits for the intake's thread (s).
JOIN_S = 2.0
# The owner's hand-over timer period (s): it runs once per reset, as soon as it can.
HAND_OVER_DELAY_S = 0.0001
# Takes at a slot beyond ``keep``: messages that arrive while taking; a bound, so a slot
# never loops on a fast publisher.
EXTRA_TAKES = 2

Batch = list[bytes]


class Inlet:
    """One topic of an Intake: its messages (serialised), at most ``keep`` per slot, to ``on_batch``."""

    def __init__(self, intake: 'Intake', msg_type: Any, topic: str, min_period_s: float,
                 on_batch: Callable[[Batch], None], keep: int) -> None:
        # ``topic`` is the contract's name (for its QoS); the owner resolves it (namespace,
        # remappings).
        if keep < 1:
            raise ValueError(f'keep {keep}: expected at least 1 message a slot')
        self._msg_type = msg_type
        self._on_batch = on_batch
        self._keep = keep
        self._lock = threading.Lock()
        self._waiting: deque[bytes] = deque(maxlen=keep)
        self.messages_seen = 0   # messages that reached Python (a flood: about ``keep`` a slot)
        self._gate = Gate()
        self._slots = RateGate(min_period_s)
        node = intake.node
        # The contract's QoS with a depth of ``keep`` (depth takes no part in matching): what
        # waits in DDS while the gate is closed is the newest ``keep``.
        profile = copy.copy(qos.for_topic(topic))
        profile.depth = keep
        self._sub = node.create_subscription(msg_type, intake.owner.resolve_topic_name(topic),
                                             self._on_message, profile, raw=True,
                                             callback_group=self._gate)
        self._wake = OneShot(node, self._on_slot)
        self._hand_over = intake.owner.create_timer(HAND_OVER_DELAY_S, self._deliver, autostart=False)

    @property
    def topic(self) -> str:
        """The absolute topic name taken."""
        return str(self._sub.topic_name)

    def take(self) -> Batch:
        """The messages not yet handed over (serialised, oldest first), at most ``keep``."""
        with self._lock:
            batch = list(self._waiting)
            self._waiting.clear()
        return batch

    def _deliver(self) -> None:
        """On the owner's executor: hand the waiting messages over."""
        self._hand_over.cancel()
        batch = self.take()
        if batch:
            self._on_batch(batch)

    def _on_message(self, raw: bytes) -> None:
        """A message the subscription delivered (the gate was open): keep it and offer it."""
        with self._lock:
            self._waiting.append(raw)
            self.messages_seen += 1
        self._offer()

    def _offer(self) -> None:
        """Hand over now if the slot is open; else close the gate until the next slot."""
        now = time.monotonic()
        if self._slots.open(now):
            self._hand_over.reset()
            return
        # Sooner than the limit: what follows waits in DDS (newest kept) until the slot.
        self._gate.is_open = False
        self._wake.at_latest(self._slots.next_s, now)

    def _on_slot(self) -> None:
        """The next slot: take what waited in DDS (newest ``keep``), and hand it over."""
        taken: list[bytes] = []
        for _ in range(self._keep + EXTRA_TAKES):
            with self._sub.handle:
                got = self._sub.handle.take_message(self._msg_type, True)
            if got is None:
                break
            taken.append(got[0])
        self._gate.is_open = True
        with self._lock:
            self._waiting.extend(taken)
            self.messages_seen += len(taken)
            waiting = bool(self._waiting)
        if waiting:
            self._offer()


class Intake:
    """Subscriptions of ``owner`` on a hidden node and thread of their own (see the module)."""

    def __init__(self, owner: Node) -> None:
        self.owner = owner
        # The intake's node takes no command-line arguments, so a node-name remap meant for
        # the owner does not rename this one too; topics are resolved by the owner.
        self.node = rclpy.create_node(f'_{owner.get_name()}_intake', namespace=owner.get_namespace(),
                                      context=owner.context, use_global_arguments=False,
                                      start_parameter_services=False, enable_rosout=False)
        self.inlets: list[Inlet] = []
        # close() wakes the thread through a guard condition and lets it leave its spin;
        # the executor is shut down after that, never under a spin in progress (which
        # raises from the executor's own guard condition).
        self._closing = threading.Event()
        self._stop = self.node.create_guard_condition(lambda: None)
        self._executor = SingleThreadedExecutor(context=owner.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name=f'{owner.get_name()}-intake',
                                        daemon=True)
        self._thread.start()

    def subscribe(self, msg_type: Any, topic: str, min_period_s: float,
                  on_batch: Callable[[Batch], None], keep: int = 1) -> Inlet:
        """Take ``topic`` (the owner's name for it; its contract QoS) at most once per ``min_period_s``.

        ``on_batch`` runs on the owner's executor with the slot's messages, serialised, oldest
        first: at most ``keep`` (1: the newest only).
        """
        inlet = Inlet(self, msg_type, topic, min_period_s, on_batch, keep)
        self.inlets.append(inlet)
        return inlet

    def values(self) -> dict[str, int]:
        """For /diagnostics: per topic, the messages that reached Python ('<topic>_taken')."""
        return {f'{inlet.topic.rsplit("/", 1)[-1]}_taken': inlet.messages_seen for inlet in self.inlets}

    @property
    def running(self) -> bool:
        """Whether the intake's thread is spinning."""
        return self._thread.is_alive()

    def close(self) -> None:
        """Stop the thread and destroy the intake's node (idempotent)."""
        if self._thread.is_alive():
            self._closing.set()
            self._stop.trigger()
            self._thread.join(JOIN_S)
        self._executor.shutdown(timeout_sec=JOIN_S)
        self.node.destroy_node()

    def _spin(self) -> None:
        try:
            while not self._closing.is_set():
                self._executor.spin_once()
        except ExternalShutdownException:
            pass   # the context was shut down (Ctrl-C, SIGTERM): the owner is ending too
