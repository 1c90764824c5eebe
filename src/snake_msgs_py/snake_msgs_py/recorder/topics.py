"""The recorder's topics: which it records, its raw subscriptions to them, their bag channels.

Topics come from the ``topics`` parameter (else every topic of the contract) and from
discovery (full names matching an ``include`` pattern and no ``exclude`` pattern). A topic
whose type is not known yet is subscribed once its publishers say which. Each subscription's
QoS is matched to the publishers (reliable or transient-local only when every publisher
offers it, as rosbag2 does) and re-matched when they change. A topic's channel is added to
the bag once it has a publisher, with the QoS its publishers offer then, or on its first
message. A message is never deserialised: its bytes go to the writer as they came.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Callable, NoReturn, Sequence

from rclpy.node import Node
from rclpy.qos import QoSProfile

from snake_msgs_py import contract
from snake_msgs_py.bag import schema as schema_mod
from snake_msgs_py.bag.decoding import message_class
from snake_msgs_py.bag.writer import BagWriter
from snake_msgs_py.errors import BagError, ConfigurationError
from snake_msgs_py.recorder.qos import contract_profile, offered_profile, request_profile


@dataclass
class RecordedTopic:
    """One topic being recorded: full name, type, subscription, bag channel, QoS, count."""

    name: str
    type: str
    subscription: Any = None
    channel: int | None = None
    profile: QoSProfile | None = None
    count: int = 0
    skipped: bool = False
    schema: schema_mod.Schema | None = None


class RecordedTopics:
    """The topics a node records into a writer, by full name (wanted ones first)."""

    def __init__(self, node: Node, writer: BagWriter, *, depth: int,
                 include: Sequence[re.Pattern[str]], exclude: Sequence[re.Pattern[str]],
                 executor_kind: str, fail: Callable[[BagError], NoReturn],
                 written: Callable[[], None] = lambda: None) -> None:
        self._node = node
        self._written = written   # after each message written (the node sets its flush wake)
        self._writer = writer
        self._depth = depth
        self._include = include
        self._exclude = exclude
        self._executor_kind = executor_kind
        self._fail = fail
        self.topics: dict[str, RecordedTopic] = {}

    def want(self, name: str, type_name: str | None) -> None:
        """Record topic ``name`` (relative names resolve in the node's namespace); type if known."""
        try:
            resolved = self._node.resolve_topic_name(name)
        except RuntimeError as err:  # rclpy's RCLError for an invalid name
            raise ConfigurationError(contract.cap_reason(
                f'parameter topics: {contract.quote(name)} is not a valid topic name'
                f' ({str(err).split(", at ")[0]})')) from err
        if resolved in self.topics:
            return
        entry = RecordedTopic(resolved, type_name or '')
        self.topics[resolved] = entry
        if type_name is not None:
            short = name if name in contract.TOPIC_QOS else None
            profile = (contract_profile(short, self._depth) if short
                       else QoSProfile(depth=self._depth))
            self._subscribe(entry, profile)

    def discover(self) -> None:
        """Subscribe to newly seen topics and re-match QoS to the publishers of each topic."""
        names_and_types = dict(self._node.get_topic_names_and_types())
        for name, offered_types in names_and_types.items():
            if name in self.topics or not offered_types:
                continue
            if not any(p.fullmatch(name) for p in self._include):
                continue
            if any(p.fullmatch(name) for p in self._exclude):
                continue
            self.topics[name] = RecordedTopic(name, '')
        for entry in self.topics.values():
            if entry.skipped:
                continue
            if not entry.type:
                types = names_and_types.get(entry.name)
                if not types:
                    continue
                entry.type = schema_mod.normalise_type(types[0])
            offered = self._offered(entry.name)
            if not offered:
                continue
            wanted = request_profile(offered, self._depth)
            if (entry.profile is None or entry.profile.reliability != wanted.reliability
                    or entry.profile.durability != wanted.durability):
                if entry.profile is not None:
                    self._node.get_logger().info(
                        f'{entry.name}: matching the publishers\' QoS'
                        f' ({wanted.reliability.name.lower()}, {wanted.durability.name.lower()})')
                try:
                    self._subscribe(entry, wanted)
                except BagError as err:
                    entry.skipped = True
                    self._node.get_logger().warning(
                        contract.cap_reason(f'{entry.name}: not recorded: {err}'))
                    continue
            if entry.channel is None and entry.subscription is not None:
                # Listed in the bag as soon as it has a publisher, even if nothing comes.
                self._register(entry, offered)

    def _offered(self, name: str) -> list[QoSProfile]:
        """The QoS each publisher of topic ``name`` offers now."""
        return [i.qos_profile for i in self._node.get_publishers_info_by_topic(name)]

    def _subscribe(self, entry: RecordedTopic, profile: QoSProfile) -> None:
        if entry.subscription is not None:
            self._node.destroy_subscription(entry.subscription)
        if entry.schema is None:  # fails here, not at the first message, if a .msg is missing
            entry.schema = schema_mod.full_text(entry.type)
        first = entry.subscription is None and entry.profile is None
        entry.profile = profile
        entry.subscription = self._node.create_subscription(
            message_class(entry.type), entry.name, self._callback_for(entry), profile, raw=True)
        if first:
            # One line per topic, when its publishers are first seen: scripts/run.sh waits
            # for these before it starts the gait, so the bag holds all of it.
            self._node.get_logger().info(contract.cap_reason(
                f'subscribed to {entry.name} ({entry.type})'))

    def _callback_for(self, entry: RecordedTopic):
        writer = self._writer
        clock = self._node.get_clock()
        written = self._written

        def store(data: bytes, receive_ns: int, source_ns: int, sequence: int) -> None:
            channel = entry.channel if entry.channel is not None else self._register(entry)
            try:
                writer.write(channel, data, receive_ns, source_ns, sequence)
            except BagError as err:
                self._fail(err)
            entry.count += 1
            written()

        if self._executor_kind == 'python':
            def on_message_with_info(data: bytes, info: dict) -> None:
                receive_ns = clock.now().nanoseconds
                store(data, receive_ns, info.get('source_timestamp') or receive_ns,
                      info.get('publication_sequence_number') or 0)
            return on_message_with_info

        # The events executor cannot pass message info (rclpy 7.1 raises SystemError).
        def on_message(data: bytes) -> None:
            receive_ns = clock.now().nanoseconds
            store(data, receive_ns, receive_ns, entry.count + 1)
        return on_message

    def _register(self, entry: RecordedTopic, offered: Sequence[QoSProfile] | None = None) -> int:
        """Add the topic's channel to the bag, with the QoS its publishers offer now; its id."""
        if offered is None:
            offered = self._offered(entry.name)
        try:
            entry.channel = self._writer.add_topic(
                entry.name, entry.type, [offered_profile(q) for q in offered],
                schema=entry.schema)
        except BagError as err:
            self._fail(err)
        return entry.channel

