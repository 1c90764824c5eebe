"""A raw subscription that hands each message's bytes with its message info, on any executor.

rclpy's ``create_subscription(raw=True)`` passes message info (the sender's source timestamp
and sequence number) only on the Python executor: rclpy 7.1's EventsExecutor raises
SystemError for a callback that asks for it. The recorder needs it on both, since the bag's
publish_time is the sender's stamp. This subscription is a Waitable instead, which both
executors serve: it takes each message itself with ``take_message(type, raw=True)``, which
returns the bytes and the info together.

One message per readiness: the events executor calls ``is_ready``/``take_data``/``execute``
once per message that arrived; the Python executor once per wait, and waits again while more
are queued. So a flood costs one message per call, bounded by the queue depth.
"""

from __future__ import annotations

from typing import Any, Callable

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.type_support import check_is_valid_msg_type
from rclpy.waitable import NumberOfEntities, Waitable

# (serialised message, receive_ns, source_ns, publication sequence number) of one message.
OnMessage = Callable[[bytes, int, int, int], None]


class InfoSubscription(Waitable):
    """A raw subscription to ``topic`` calling ``on_message(data, receive_ns, source_ns, seq)``."""

    def __init__(self, node: Node, msg_type: Any, topic: str, profile: QoSProfile,
                 on_message: OnMessage) -> None:
        super().__init__(node.default_callback_group)
        check_is_valid_msg_type(msg_type)   # imports the type support the handle needs
        with node.handle:
            self._handle = _rclpy.Subscription(node.handle, msg_type, topic,
                                               profile.get_c_qos_profile())
        self._node = node
        self._msg_type = msg_type
        self._on_message = on_message
        self._clock = node.get_clock()
        self._index: int | None = None
        self._ready = False
        self.topic = topic
        node.add_waitable(self)

    def destroy(self) -> None:
        """Leave the node's executor and destroy the subscription once no wait uses it."""
        self._node.remove_waitable(self)
        self._handle.destroy_when_not_in_use()

    # The Waitable interface, called by the executor.

    def __enter__(self) -> None:
        self._handle.__enter__()

    def __exit__(self, *exc: object) -> None:
        self._handle.__exit__(*exc)

    def get_num_entities(self) -> NumberOfEntities:
        return NumberOfEntities(num_subs=1)

    def add_to_wait_set(self, wait_set: Any) -> None:
        self._index = wait_set.add_subscription(self._handle)

    def is_ready(self, wait_set: Any) -> bool:
        self._ready = self._index is not None and wait_set.is_ready('subscription', self._index)
        return self._ready

    def take_data(self) -> tuple[bytes, dict[str, Any]] | None:
        if not self._ready:
            return None
        self._ready = False
        taken: tuple[bytes, dict[str, Any]] | None = self._handle.take_message(self._msg_type, True)
        return taken

    async def execute(self, taken: tuple[bytes, dict[str, Any]] | None) -> None:
        if taken is None:
            return
        data, info = taken
        receive_ns = self._clock.now().nanoseconds
        self._on_message(data, receive_ns, info.get('source_timestamp') or receive_ns,
                         info.get('publication_sequence_number') or 0)
