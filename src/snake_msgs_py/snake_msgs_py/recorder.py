"""The recorder node: every topic of the contract (and discovered ones) into a rosbag2 MCAP bag.

Subscriptions are raw, so the bag holds exactly the bytes that were published; log_time is
the receive time and publish_time the sender's source timestamp (with ``executor:=events``,
cheaper per message, publish_time is the receive time too; see BENCHMARKS.md). Each topic's
channel is registered once it has a publisher (or on its first message), with the QoS its
publishers offer at that moment; discovered topics are subscribed with a QoS matched to
their publishers (reliable or transient-local only when every publisher offers it, as
rosbag2 does). Ctrl-C and SIGTERM finalise the bag (summary, statistics, metadata.yaml).

Exit codes: 0 after a signal; 2 (spin.EXIT_BAD_CONFIGURATION, as every node) for bad start-up
configuration, which includes an output directory where no bag can be created (it exists
with files, or cannot be made); 1 when writing fails while recording (full disk, a file
size limit): the bag up to the last chunk stays readable, the node stops, since a recorder
that silently drops data is worse than one that stops.

Bounded work whatever arrives: a message is never deserialised or inspected, only its
bytes appended to the open chunk (so a 1 MB message costs a copy and its share of the
chunk's compression; a flood is dropped by DDS once the subscription queue is full, and the
timers and signals still get their turn). Texts that carry names from the graph or the
parameters are capped (contract.quote, quote_names, cap_reason), and /diagnostics lists at
most MAX_TOPIC_VALUES per-topic counts.
"""

from __future__ import annotations

import contextlib
import re
import signal
import sys
import threading
from dataclasses import dataclass
from typing import Any, Iterator, NoReturn, Sequence

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType)
from rclpy.node import Node
from rclpy.qos import QoSProfile

from snake_msgs_py import contract, diagnostics, spin
from snake_msgs_py.bag import schema as schema_mod
from snake_msgs_py.bag.writer import COMPRESSIONS, BagWriter
from snake_msgs_py.errors import BagError, ConfigurationError
from snake_msgs_py.recorder_qos import (contract_profile, message_class, offered_profile,
                                        request_profile)

NODE_NAME = 'recorder'
DIAGNOSTIC_NAME = 'recorder'   # the Updater's task: status '<fq node name>: recorder'
EXIT_WRITE_FAILED = 1   # writing failed while recording (bad configuration is spin's 2)
MAX_TOPIC_VALUES = 100   # per-topic counts in one /diagnostics report (the contract's come first)
FINISHED_LINE_CHARS = 2000   # the 'bag finished' line: every count of our graph, not of any graph
LISTED_TOPICS = 3   # topic names quoted in a /diagnostics message (the report's cap is 240 characters)


def _period_descriptor(description: str, read_only: bool = True) -> ParameterDescriptor:
    """A period parameter (s), 0.05..60 s; rclpy refuses a value outside before any callback."""
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_DOUBLE, read_only=read_only, description=description,
        floating_point_range=[FloatingPointRange(from_value=0.05, to_value=60.0, step=0.0)])


@dataclass
class _Recorded:
    name: str
    type: str
    subscription: Any = None
    channel: int | None = None
    profile: QoSProfile | None = None
    count: int = 0
    skipped: bool = False
    schema: schema_mod.Schema | None = None


class Recorder(Node):
    """Records topics into the bag directory given by the ``output`` parameter."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.declare_parameter('output', '', ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING, read_only=True,
            description='bag directory to create (must not exist, or be empty)'))
        self.declare_parameter('topics', [''], ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True,
            description='topics to record (relative names resolve in the node namespace);'
                        ' empty: every topic of the contract'))
        self.declare_parameter('include', [''], ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True,
            description='regular expressions: also record discovered topics whose full name'
                        ' matches one (e.g. ".*" for everything)'))
        self.declare_parameter('exclude', [''], ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True,
            description='regular expressions: never record discovered topics matching one'))
        self.declare_parameter('compression', 'zstd', ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING, read_only=True,
            description=f'chunk compression, one of {sorted(COMPRESSIONS)}'))
        self.declare_parameter('chunk_size_kib', 256, ParameterDescriptor(
            type=ParameterType.PARAMETER_INTEGER, read_only=True,
            description='MCAP chunk size (KiB); a chunk is also closed every flush_period_s',
            integer_range=[IntegerRange(from_value=1, to_value=65536, step=1)]))
        self.declare_parameter('flush_period_s', 1.0, _period_descriptor(
            'longest time (s) data waits in memory; bounds the loss after SIGKILL',
            read_only=False))
        self.declare_parameter('diagnostics_period_s', 1.0, _period_descriptor(
            'period (s) of the /diagnostics report'))
        self.declare_parameter('discovery_period_s', 0.5, _period_descriptor(
            'period (s) of the topic discovery and QoS check'))
        self.declare_parameter('queue_depth', 1000, ParameterDescriptor(
            type=ParameterType.PARAMETER_INTEGER, read_only=True,
            description='subscription queue depth (messages) absorbing bursts',
            integer_range=[IntegerRange(from_value=1, to_value=100000, step=1)]))
        self.declare_parameter('executor', 'python', ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING, read_only=True,
            description='python: rclpy\'s Python executor, publish_time = the sender\'s source'
                        ' timestamp (SPEC §5); events: rclpy\'s C++ events executor, about a'
                        ' fifth of the CPU per message, but publish_time = receive time'
                        ' (it cannot pass message info to raw subscriptions in rclpy 7.1)'))
        # The only runtime-settable parameter's range is its descriptor's (rclpy checks it
        # before any callback), so a batch is applied here, after it was accepted whole.
        self.add_post_set_parameters_callback(self._apply_parameters)

        self.executor_kind: str = self.get_parameter('executor').value
        if self.executor_kind not in spin.EXECUTOR_KINDS:
            raise ConfigurationError(
                f'parameter executor is {contract.quote(self.executor_kind)}; expected one of'
                f' {", ".join(spin.EXECUTOR_KINDS)}')
        output = self.get_parameter('output').value
        if not output:
            raise ConfigurationError('parameter output (the bag directory) is empty; set it'
                                     ' with --ros-args -p output:=<dir>')
        compression = self.get_parameter('compression').value
        if compression not in COMPRESSIONS:
            raise ConfigurationError(
                f'parameter compression is {contract.quote(compression)}; expected one of'
                f' {", ".join(sorted(COMPRESSIONS))}')
        self._depth = int(self.get_parameter('queue_depth').value)
        self._include = self._patterns('include')
        self._exclude = self._patterns('exclude')
        try:
            self._writer = BagWriter(
                output,
                compression=compression,
                chunk_size=int(self.get_parameter('chunk_size_kib').value) * 1024,
                flush_interval_s=float(self.get_parameter('flush_period_s').value),
                custom_data={'publish_time': 'source timestamp' if self.executor_kind == 'python'
                             else 'receive time'})
        except BagError as err:
            raise ConfigurationError(f'parameter output: {err}') from err
        self._topics: dict[str, _Recorded] = {}
        self._failure: BagError | None = None
        try:
            self._start()
        except BagError as err:
            self._discard_empty_bag()
            raise ConfigurationError(str(err)) from err
        except ConfigurationError:
            self._discard_empty_bag()
            raise
        self.get_logger().info(
            f'recording {len(self._topics)} topics to {self._writer.file_path}')

    def _start(self) -> None:
        requested = [t for t in self.get_parameter('topics').value if t]
        if requested:
            for name in requested:
                self._want(name, None)
        else:
            for name, type_name in contract.TOPIC_TYPES.items():
                # A topic of more than one possible type is subscribed once its publishers
                # say which (discovery), with a QoS matched to theirs.
                self._want(name, None if name in contract.TOPIC_TYPE_ALTERNATIVES else type_name)
        self._discover()
        self._updater = diagnostics.Updater(
            self, float(self.get_parameter('diagnostics_period_s').value),
            hardware_id=str(self._writer.file_path))
        self._updater.add(DIAGNOSTIC_NAME, self._report)
        self.create_timer(0.05, self._flush_tick)  # flush_if_due is cheap when not due
        self.create_timer(float(self.get_parameter('discovery_period_s').value), self._discover)

    def _discard_empty_bag(self) -> None:
        """Remove the bag just created when the node could not start (it holds nothing)."""
        try:
            self._writer.close()
        except BagError:
            pass
        if self._writer.message_count == 0:
            for path in (self._writer.file_path, self._writer.path / 'metadata.yaml'):
                path.unlink(missing_ok=True)
            try:
                self._writer.path.rmdir()
            except OSError:
                pass  # not empty: something else was there before

    # -- parameters ---------------------------------------------------------------------
    def _patterns(self, name: str) -> list[re.Pattern[str]]:
        patterns = []
        for text in self.get_parameter(name).value:
            if not text:
                continue
            try:
                patterns.append(re.compile(text))
            except re.error as err:
                raise ConfigurationError(contract.cap_reason(
                    f'parameter {name}: {contract.quote(text)} is not a regular expression'
                    f' ({err})')) from err
        return patterns

    def _apply_parameters(self, params: list[Any]) -> None:
        for param in params:
            if param.name == 'flush_period_s' and hasattr(self, '_writer'):
                self._writer.flush_interval_s = float(param.value)

    # -- subscriptions ------------------------------------------------------------------
    def _want(self, name: str, type_name: str | None) -> None:
        try:
            resolved = self.resolve_topic_name(name)
        except RuntimeError as err:  # rclpy's RCLError for an invalid name
            raise ConfigurationError(contract.cap_reason(
                f'parameter topics: {contract.quote(name)} is not a valid topic name'
                f' ({str(err).split(", at ")[0]})')) from err
        if resolved in self._topics:
            return
        entry = _Recorded(resolved, type_name or '')
        self._topics[resolved] = entry
        if type_name is not None:
            short = name if name in contract.TOPIC_QOS else None
            profile = (contract_profile(short, self._depth) if short
                       else QoSProfile(depth=self._depth))
            self._subscribe(entry, profile)

    def _subscribe(self, entry: _Recorded, profile: QoSProfile) -> None:
        if entry.subscription is not None:
            self.destroy_subscription(entry.subscription)
        if entry.schema is None:  # fails here, not at the first message, if a .msg is missing
            entry.schema = schema_mod.full_text(entry.type)
        first = entry.subscription is None and entry.profile is None
        entry.profile = profile
        entry.subscription = self.create_subscription(
            message_class(entry.type), entry.name, self._callback_for(entry), profile, raw=True)
        if first:
            # One line per topic, when its publishers are first seen: scripts/run.sh waits
            # for these before it starts the gait, so the bag holds all of it.
            self.get_logger().info(contract.cap_reason(
                f'subscribed to {entry.name} ({entry.type})'))

    def _discover(self) -> None:
        """Subscribe to newly seen topics and re-match QoS to the publishers of each topic."""
        names_and_types = dict(self.get_topic_names_and_types())
        for name, offered_types in names_and_types.items():
            if name in self._topics or not offered_types:
                continue
            if not any(p.fullmatch(name) for p in self._include):
                continue
            if any(p.fullmatch(name) for p in self._exclude):
                continue
            self._topics[name] = _Recorded(name, '')
        for entry in self._topics.values():
            if entry.skipped:
                continue
            if not entry.type:
                types = names_and_types.get(entry.name)
                if not types:
                    continue
                entry.type = schema_mod.normalise_type(types[0])
            offered = [i.qos_profile for i in self.get_publishers_info_by_topic(entry.name)]
            if not offered:
                continue
            wanted = request_profile(offered, self._depth)
            if (entry.profile is None or entry.profile.reliability != wanted.reliability
                    or entry.profile.durability != wanted.durability):
                if entry.profile is not None:
                    self.get_logger().info(
                        f'{entry.name}: matching the publishers\' QoS'
                        f' ({wanted.reliability.name.lower()}, {wanted.durability.name.lower()})')
                try:
                    self._subscribe(entry, wanted)
                except BagError as err:
                    entry.skipped = True
                    self.get_logger().warning(
                        contract.cap_reason(f'{entry.name}: not recorded: {err}'))
                    continue
            if entry.channel is None and entry.subscription is not None:
                # Listed in the bag as soon as it has a publisher, even if nothing comes.
                self._register(entry, offered)

    def _callback_for(self, entry: _Recorded):
        writer = self._writer
        clock = self.get_clock()

        def store(data: bytes, receive_ns: int, source_ns: int, sequence: int) -> None:
            channel = entry.channel if entry.channel is not None else self._register(entry)
            try:
                writer.write(channel, data, receive_ns, source_ns, sequence)
            except BagError as err:
                self._fail(err)
            entry.count += 1

        if self.executor_kind == 'python':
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

    def _register(self, entry: _Recorded, offered: Sequence[QoSProfile] | None = None) -> int:
        """Add the topic's channel to the bag, with the QoS its publishers offer now; its id."""
        if offered is None:
            offered = [i.qos_profile for i in self.get_publishers_info_by_topic(entry.name)]
        try:
            entry.channel = self._writer.add_topic(
                entry.name, entry.type, [offered_profile(q) for q in offered],
                schema=entry.schema)
        except BagError as err:
            self._fail(err)
        return entry.channel

    def _fail(self, err: BagError) -> NoReturn:
        self._failure = err
        self.get_logger().error(contract.cap_reason(f'recording stopped: {err}'))
        raise err

    # -- timers -------------------------------------------------------------------------
    def _flush_tick(self) -> None:
        try:
            self._writer.flush_if_due()
        except BagError as err:
            self._fail(err)

    def _report(self, stat: diagnostics.StatusWrapper) -> None:
        """The recorder's state for /diagnostics: counts per topic, waiting, skipped."""
        values: dict[str, object] = {'bag': str(self._writer.file_path), 'messages': self._writer.message_count,
                  'log_time_raised': self._writer.reordered}
        for i, (name, e) in enumerate(self._topics.items()):
            if i == MAX_TOPIC_VALUES:
                values['topics_not_listed'] = len(self._topics) - MAX_TOPIC_VALUES
                break
            values[name] = e.count
        waiting = [name for name, e in self._topics.items()
                   if e.subscription is None and not e.skipped]
        skipped = [name for name, e in self._topics.items() if e.skipped]
        message = f'recording {self._writer.message_count} messages'
        if waiting:
            message += (f'; waiting for publishers on {len(waiting)} topics'
                        f' {contract.quote_names(waiting, LISTED_TOPICS)}')
        level = diagnostics.OK
        if skipped:
            level = diagnostics.WARN
            message += (f'; {len(skipped)} topics not recordable (no message definition):'
                        f' {contract.quote_names(skipped, LISTED_TOPICS)}')
        stat.summary(level, message)
        stat.update(values)

    # -- shutdown -----------------------------------------------------------------------
    @property
    def writer(self) -> BagWriter:
        """The bag writer (for tests and tools)."""
        return self._writer

    def finish(self) -> None:
        """Finalise the bag once (summary, statistics, metadata.yaml) and log what it holds."""
        if self._writer.closed:
            return
        with _signals_ignored():
            self._writer.close()
        counts = ', '.join(f'{t.name}: {t.message_count}' for t in self._writer.topics())
        text = contract.cap_reason(f'bag finished: {self._writer.message_count} messages in'
                                   f' {self._writer.file_path}' + (f' ({counts})' if counts else ''),
                                   FINISHED_LINE_CHARS)
        if self.context.ok():
            self.get_logger().info(text)
        else:  # after Ctrl-C/SIGTERM the context is gone and /rosout cannot take the line
            print(f'[recorder] {text}', file=sys.stderr, flush=True)

    def destroy_node(self) -> None:
        """Finalise the bag, then destroy the node (runs on Ctrl-C and SIGTERM too)."""
        try:
            self.finish()
        except BagError as err:
            if self._failure is None:
                raise
            # The first failure is the one to report; finishing after it is a best effort.
            print(f'[recorder] could not finish the bag after the failure: {err}',
                  file=sys.stderr, flush=True)
        finally:
            super().destroy_node()


@contextlib.contextmanager
def _signals_ignored() -> Iterator[None]:
    """Ignore SIGINT/SIGTERM meanwhile: a second Ctrl-C must not cut the bag's summary short."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, signal.SIG_IGN)
        except (OSError, ValueError):
            pass
    try:
        yield
    finally:
        for sig, handler in previous.items():
            if handler is not None:  # None: installed outside Python (rclpy), keep ignoring
                signal.signal(sig, handler)


def _executor_kind(node: Node) -> str:
    return node.executor_kind if isinstance(node, Recorder) else 'python'


def main(args: list[str] | None = None) -> None:
    """Entry point: spin the recorder; exit 2 on bad configuration, 1 if writing fails."""
    try:
        code = spin.run(Recorder, args, executor_kind=_executor_kind)
    except BagError as err:
        print(f'recorder: error: {err}', file=sys.stderr, flush=True)
        code = EXIT_WRITE_FAILED
    sys.exit(code)


if __name__ == '__main__':
    main()
