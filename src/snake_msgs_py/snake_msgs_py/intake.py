"""A node's subscriptions that other nodes can flood, taken off its executor and handed over per slot.

rclpy's EventsExecutor (the robot process's) ignores callback groups and queues one event
per message, so a flood on any one topic costs a callback per message, and a process short of
CPU is left with a queue that delays every other callback in it (the servo driver's serial
port, the planner's feedback) for longer than the flood lasted (``scripts/bench_flood.py``).
An ``Intake`` subscribes on a hidden node of its own (the owner's namespace and resolved
topic names, no parameters, no rosout) that no executor spins: a thread of its own waits on
the subscriptions with one rcl wait set, the way rclpy's executors do inside, without their
per-wake bookkeeping of every entity (rclpy's SingleThreadedExecutor took about 0.6 ms of a
core per message here). Each topic is an ``Inlet`` with a rate limit: a message within it
is taken and handed over as it comes; one that comes sooner is kept, and the subscription
leaves the wait set until the next slot, while DDS keeps only the newest messages (a QoS
depth of ``keep``), so a flood costs at most ``max_takes_per_slot(keep)`` takes per slot
(one batch handed over at the slot, one kept that closes it). A slot's messages go
to the owner on the owner's executor, oldest first (wake.Handoff), posted as the thread's
last step before its next wait, so the owner's thread it wakes does not wait for the GIL.
"""

from __future__ import annotations

import contextlib
import copy
import math
import threading
import time
from collections import deque
from typing import Any, Callable

import rclpy
from rclpy.exceptions import InvalidHandle
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from snake_msgs_py import qos
from snake_msgs_py.wake import Handoff, RateGate

# How long close() waits for the intake's thread (s).
JOIN_S = 2.0
# Takes when a subscription is ready beyond ``keep``: messages that arrive while taking; a
# bound, so a slot never loops on a fast publisher.
EXTRA_TAKES = 2

Batch = list[bytes]


def max_takes_per_slot(keep: int) -> int:
    """Most messages an inlet of ``keep`` takes in one slot, whatever the publishers' rate."""
    return 2 * (keep + EXTRA_TAKES)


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
        self.messages_seen = 0   # messages taken (a flood: about ``keep`` a slot)
        self._slots = RateGate(min_period_s)
        self.held_until_s: float | None = None   # out of the wait set until this slot (monotonic s)
        self.due = False   # messages wait for the hand-over, which goes just before the next wait
        # The contract's QoS with a depth of ``keep`` (depth takes no part in matching): what
        # waits in DDS while the inlet is out of the wait set is the newest ``keep``.
        profile = copy.copy(qos.for_topic(topic))
        profile.depth = keep
        # No executor spins the intake's node, so the callback never runs: the intake's
        # thread takes the messages itself.
        self.subscription = intake.node.create_subscription(
            msg_type, intake.owner.resolve_topic_name(topic), _never_called, profile, raw=True)
        self._handoff = Handoff(intake.owner, self._deliver)

    @property
    def topic(self) -> str:
        """The absolute topic name taken."""
        return str(self.subscription.topic_name)

    def take(self) -> Batch:
        """The messages not yet handed over (serialised, oldest first), at most ``keep``."""
        with self._lock:
            batch = list(self._waiting)
            self._waiting.clear()
        return batch

    def _deliver(self) -> None:
        """On the owner's executor: hand the waiting messages over."""
        batch = self.take()
        if batch:
            self._on_batch(batch)

    def hand_over(self) -> None:
        """From the intake's thread: run _deliver on the owner's executor as soon as it can."""
        self.due = False
        self._handoff.post()

    # -- on the intake's thread ---------------------------------------------------------------

    def listening(self, now_s: float) -> bool:
        """Whether to wait on the subscription now; at its slot, what was kept is handed over."""
        if self.held_until_s is not None and now_s >= self.held_until_s:
            self.held_until_s = None
            self._offer(now_s)
        return self.held_until_s is None

    def on_ready(self, now_s: float) -> None:
        """The subscription has data: take it (newest ``keep``, bounded) and offer it."""
        taken: list[bytes] = []
        for _ in range(self._keep + EXTRA_TAKES):
            with self.subscription.handle:
                got = self.subscription.handle.take_message(self._msg_type, True)
            if got is None:
                break
            taken.append(got[0])
        if taken:
            with self._lock:
                self._waiting.extend(taken)
                self.messages_seen += len(taken)
        self._offer(now_s)

    def _offer(self, now_s: float) -> None:
        """Hand over what waits if the slot is open; else stay out of the wait set until it is."""
        with self._lock:
            if not self._waiting:
                return
        if self._slots.open(now_s):
            self.due = True
        else:
            self.held_until_s = self._slots.next_s


def _never_called(msg: Any) -> None:
    """The intake's subscriptions are taken by its thread, never by an executor."""


class Intake:
    """Subscriptions of ``owner`` on a hidden node and thread of their own (see the module)."""

    def __init__(self, owner: Node) -> None:
        self.owner = owner
        self._context = owner.context
        # The intake's node takes no command-line arguments, so a node-name remap meant for
        # the owner does not rename this one too; topics are resolved by the owner.
        self.node = rclpy.create_node(f'_{owner.get_name()}_intake', namespace=owner.get_namespace(),
                                      context=owner.context, use_global_arguments=False,
                                      start_parameter_services=False, enable_rosout=False)
        self.inlets: list[Inlet] = []
        self._lock = threading.Lock()   # the inlet list, between subscribe() and the thread
        # Wakes the thread out of its wait: a new inlet, or close().
        self._closing = threading.Event()
        self._wake = self.node.create_guard_condition(lambda: None)
        self._wait_set: Any = None   # the thread's rcl wait set, made for _wait_set_size inlets
        self._wait_set_size = 0
        self._thread = threading.Thread(target=self._run, name=f'{owner.get_name()}-intake',
                                        daemon=True)
        self._thread.start()

    def subscribe(self, msg_type: Any, topic: str, min_period_s: float,
                  on_batch: Callable[[Batch], None], keep: int = 1) -> Inlet:
        """Take ``topic`` (the owner's name for it; its contract QoS) at most once per ``min_period_s``.

        ``on_batch`` runs on the owner's executor with the slot's messages, serialised, oldest
        first: at most ``keep`` (1: the newest only).
        """
        inlet = Inlet(self, msg_type, topic, min_period_s, on_batch, keep)
        with self._lock:
            self.inlets.append(inlet)
        self._wake.trigger()
        return inlet

    def values(self) -> dict[str, int]:
        """For /diagnostics: per topic, the messages taken ('<topic>_taken')."""
        return {f'{inlet.topic.rsplit("/", 1)[-1]}_taken': inlet.messages_seen for inlet in self.inlets}

    @property
    def running(self) -> bool:
        """Whether the intake's thread is taking messages."""
        return self._thread.is_alive()

    def close(self) -> None:
        """Stop the thread and destroy the intake's node (idempotent)."""
        if self._thread.is_alive():
            self._closing.set()
            with contextlib.suppress(InvalidHandle):
                self._wake.trigger()
            self._thread.join(JOIN_S)
        self._wait_set = None
        self.node.destroy_node()

    def _run(self) -> None:
        """Wait on the listening inlets (and the wake), take what is ready, until close()."""
        while not self._closing.is_set() and self._context.ok():
            now = time.monotonic()
            with self._lock:
                inlets = list(self.inlets)
            listening = [inlet for inlet in inlets if inlet.listening(now)]
            held = [inlet.held_until_s for inlet in inlets if inlet.held_until_s is not None]
            timeout_ns = -1 if not held else max(0, math.ceil((min(held) - now) * 1e9))
            due = [inlet for inlet in inlets if inlet.due]
            try:
                ready = self._wait(listening, timeout_ns, due)
            except (InvalidHandle, _rclpy.RCLError):
                if self._closing.is_set() or not self._context.ok():
                    return   # shut down under the wait (SIGTERM, Ctrl-C): the owner is ending too
                raise
            now = time.monotonic()
            for inlet in listening:
                if inlet.subscription.handle.pointer in ready:
                    inlet.on_ready(now)

    def _wait(self, inlets: list[Inlet], timeout_ns: int, inlets_due: list[Inlet]) -> set[int]:
        """Hand over what is due, then one rcl wait on the inlets' subscriptions and the wake;
        the ready subscriptions' pointers."""
        context = self._context.handle
        if context is None:
            raise InvalidHandle('the context is shut down')
        # Each handle is held (entered) for the wait, as rclpy's executors do. The wait set
        # is made once for all the inlets (making one allocates in the middleware, a good
        # part of a wake's cost) and refilled with the listening ones each time.
        with contextlib.ExitStack() as stack:
            handles = [inlet.subscription.handle for inlet in inlets]
            for handle in (*handles, self._wake.handle, context):
                stack.enter_context(handle)
            if self._wait_set is None or self._wait_set_size < len(handles):
                self._wait_set_size = len(self.inlets)
                self._wait_set = _rclpy.WaitSet(self._wait_set_size, 1, 0, 0, 0, 0, context)
            wait_set = self._wait_set
            wait_set.clear_entities()
            for handle in handles:
                wait_set.add_subscription(handle)
            wait_set.add_guard_condition(self._wake.handle)
            # The hand-overs last, so that the owner's thread, which the first one wakes,
            # finds this thread in the wait (without the GIL) rather than setting it up.
            for inlet in inlets_due:
                inlet.hand_over()
            wait_set.wait(timeout_ns)
            return set(wait_set.get_ready_entities('subscription'))
