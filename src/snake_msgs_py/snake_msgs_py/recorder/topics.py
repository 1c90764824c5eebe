"""The recorder's topics: which it records, its raw subscriptions to them, their bag channels.

Topics come from the ``topics`` parameter (else every topic of the contract) and from
discovery (full names matching an ``include`` pattern and no ``exclude`` pattern). A topic
whose type is not known yet is subscribed once its publishers say which. Each subscription's
QoS is matched to the publishers (reliable or transient-local only when every publisher
offers it, as rosbag2 does) and re-matched when they change. A topic's channel is added to
the bag once it has a publisher, with the QoS its publishers offer then, or on its first
message. A message is never deserialised: its bytes go to the writer as they came, with the sender's
source timestamp as publish_time (``InfoSubscription``, on either executor).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Callable, NoReturn, Sequence

from rclpy.node import Node
from rclpy.qos import QoSProfile

from snake_msgs_py import contract
from snake_msgs_py.bag import schema as schema_mod
from snake_msgs_py.bag.decoding import message_class
from snake_msgs_py.bag.writer import BagWriter
from snake_msgs_py.errors import BagError, ConfigurationError
from snake_msgs_py.recorder.qos import contract_profile, offered_profile, request_profile
from snake_msgs_py.recorder.subscription import InfoSubscription, OnMessage


@dataclass
class RecordedTopic:
    """One topic being recorded: full name, type, subscription, bag channel, QoS, count."""

    name: str
    type: str
    subscription: InfoSubscription | None = None
    channel: int | None = None
    profile: QoSProfile | None = None
    count: int = 0
    skipped: bool = False
    schema: schema_mod.Schema | None = None


class RecordedTopics:
    """The topics a node records into a writer, by full name (wanted ones first)."""

    def __init__(self, node: Node, writer: BagWriter, *, depth: int,
                 include: Sequence[re.Pattern[str]], exclude: Sequence[re.Pattern[str]],
                 fail: Callable[[BagError], NoReturn], fail_soon: Callable[[BagError], None],
                 written: Callable[[], None] = lambda: None) -> None:
        self._node = node
        self._written = written   # after each message written (the node sets its flush wake)
        self._writer = writer
        self._depth = depth
        self._include = include
        self._exclude = exclude
        self._fail = fail            # from a timer: raises
        self._fail_soon = fail_soon  # from a message: the node raises it from a timer
        self.stopped = False         # a message could not be written: take no more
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
            entry.subscription.destroy()
        if entry.schema is None:  # fails here, not at the first message, if a .msg is missing
            entry.schema = schema_mod.full_text(entry.type)
        first = entry.subscription is None and entry.profile is None
        entry.profile = profile
        entry.subscription = InfoSubscription(self._node, message_class(entry.type), entry.name,
                                              profile, self._store_for(entry))
        if first:
            # One line per topic, when its publishers are first seen: scripts/run.sh waits
            # for these before it starts the gait, so the bag holds all of it.
            self._node.get_logger().info(contract.cap_reason(
                f'subscribed to {entry.name} ({entry.type})'))

    def _store_for(self, entry: RecordedTopic) -> OnMessage:
        writer = self._writer
        written = self._written

        def store(data: bytes, receive_ns: int, source_ns: int, sequence: int) -> None:
            if self.stopped:
                return
            try:
                channel = entry.channel if entry.channel is not None else self._add_channel(entry)
                writer.write(channel, data, receive_ns, source_ns, sequence)
            except BagError as err:
                # Handed on, not raised: an exception out of a Waitable's execute crashes
                # rclpy 7.1's events executor (a segfault), so the node raises it from a timer.
                self.stopped = True
                self._fail_soon(err)
                return
            entry.count += 1
            written()
        return store

    def _register(self, entry: RecordedTopic, offered: Sequence[QoSProfile]) -> None:
        """Add the topic's channel to the bag now (from a timer: a failure is raised)."""
        try:
            self._add_channel(entry, offered)
        except BagError as err:
            self._fail(err)

    def _add_channel(self, entry: RecordedTopic, offered: Sequence[QoSProfile] | None = None) -> int:
        """Add the topic's channel to the bag, with the QoS its publishers offer now; its id."""
        if offered is None:
            offered = self._offered(entry.name)
        entry.channel = self._writer.add_topic(
            entry.name, entry.type, [offered_profile(q) for q in offered], schema=entry.schema)
        return entry.channel
