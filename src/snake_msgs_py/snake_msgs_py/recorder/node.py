"""The recorder node: every topic of the contract (and discovered ones) into a rosbag2 MCAP bag.

Subscriptions are raw, so the bag holds exactly the bytes that were published; log_time is
the receive time and publish_time the sender's source timestamp, on either executor (rclpy's
events executor by default, the cheaper per message; see docs/performance.md). Each topic's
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

This module is the node: parameters, start-up, timers, shutdown. Which topics are recorded
and how they are subscribed is ``recorder.topics``; the /diagnostics report is
``recorder.report``; QoS in rosbag2's terms is ``recorder.qos``; the disk watch is
``recorder.disk``.
"""

from __future__ import annotations

import contextlib
import re
import signal
import sys
import threading
import time
from typing import Any, Iterator, NoReturn

from rcl_interfaces.msg import ParameterType
from rclpy.node import Node

from snake_msgs_py import contract, diagnostics, parameters
from snake_msgs_py.bag.writer import COMPRESSIONS, BagWriter
from snake_msgs_py.errors import BagError, ConfigurationError
from snake_msgs_py.parameters import declare, descriptor
from snake_msgs_py.recorder.disk import DEFAULT_RESERVE_MIB, DEFAULT_WARN_MINUTES, DiskWatch
from snake_msgs_py.recorder.report import MAX_TOPIC_VALUES, fill_status
from snake_msgs_py.recorder.topics import RecordedTopics
from snake_msgs_py.runtime import spin
from snake_msgs_py.wake import OneShot

__all__ = ['DIAGNOSTIC_NAME', 'EXIT_WRITE_FAILED', 'MAX_TOPIC_VALUES', 'NODE_NAME', 'Recorder',
           'main']

NODE_NAME = 'recorder'
DIAGNOSTIC_NAME = 'recorder'   # the Updater's task: status '<fq node name>: recorder'
EXIT_WRITE_FAILED = 1   # writing failed while recording (bad configuration is spin's 2)
FINISHED_LINE_CHARS = 2000   # the 'bag finished' line: every count of our graph, not of any graph
DISK_CHECK_S = 1.0   # period (s) of the look at the free space


# Range (s) of the recorder's periods: flush, diagnostics, discovery.
PERIOD_RANGE_S = (0.05, 60.0)
EXECUTOR_DESCRIPTION = ('events: rclpy\'s C++ events executor, the cheaper per message;'
                        ' python: rclpy\'s Python executor. Either way log_time is the receive'
                        ' time and publish_time the sender\'s source timestamp')


class Recorder(Node):
    """Records topics into the bag directory given by the ``output`` parameter."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        P = ParameterType
        declare(self, 'output', '', descriptor(
            'bag directory to create (must not exist, or be empty)', P.PARAMETER_STRING,
            read_only=True))
        declare(self, 'topics', [''], descriptor(
            'topics to record (relative names resolve in the node namespace); empty: every'
            ' topic of the contract, and tf, tf_static and robot_description once they have'
            ' publishers', P.PARAMETER_STRING_ARRAY, read_only=True))
        declare(self, 'include', [''], descriptor(
            'regular expressions: also record discovered topics whose full name matches one'
            ' (e.g. ".*" for everything)', P.PARAMETER_STRING_ARRAY, read_only=True))
        declare(self, 'exclude', [''], descriptor(
            'regular expressions: never record discovered topics matching one',
            P.PARAMETER_STRING_ARRAY, read_only=True))
        declare(self, 'compression', 'zstd', descriptor(
            f'chunk compression, one of {sorted(COMPRESSIONS)}', P.PARAMETER_STRING,
            read_only=True))
        declare(self, 'chunk_size_kib', 256, descriptor(
            'MCAP chunk size (KiB); a chunk is also closed every flush_period_s',
            P.PARAMETER_INTEGER, read_only=True, int_range=(1, 65536)))
        declare(self, 'flush_period_s', 1.0, descriptor(
            'longest time (s) data waits in memory; bounds the loss after SIGKILL',
            P.PARAMETER_DOUBLE, float_range=PERIOD_RANGE_S))
        declare(self, 'diagnostics_period_s', 1.0, descriptor(
            'period (s) of the /diagnostics report', P.PARAMETER_DOUBLE, read_only=True,
            float_range=PERIOD_RANGE_S))
        declare(self, 'discovery_period_s', 0.5, descriptor(
            'period (s) of the topic discovery and QoS check', P.PARAMETER_DOUBLE,
            read_only=True, float_range=PERIOD_RANGE_S))
        declare(self, 'disk_warn_minutes', DEFAULT_WARN_MINUTES, descriptor(
            '/diagnostics WARN when the free space lasts fewer minutes than this at the'
            ' bag\'s current growth rate (before disk_reserve_mib is reached)',
            P.PARAMETER_DOUBLE, float_range=(0.1, 10000.0)))
        declare(self, 'disk_reserve_mib', DEFAULT_RESERVE_MIB, descriptor(
            'stop recording, with the bag finalised, once the free space (MiB) falls below'
            ' this (room for the summary and metadata.yaml)', P.PARAMETER_DOUBLE,
            float_range=(1.0, 1e9)))
        declare(self, 'queue_depth', 1000, descriptor(
            'subscription queue depth (messages) absorbing bursts', P.PARAMETER_INTEGER,
            read_only=True, int_range=(1, 100000)))
        self.executor_kind = parameters.executor(self, 'events', description=EXECUTOR_DESCRIPTION)
        # The only runtime-settable parameter's range is its descriptor's (rclpy checks it
        # before any callback), so a batch is applied here, after it was accepted whole.
        self.add_post_set_parameters_callback(self._apply_parameters)

        output = self.get_parameter('output').value
        if not output:
            raise ConfigurationError('parameter output (the bag directory) is empty; set it'
                                     ' with --ros-args -p output:=<dir>')
        compression = self.get_parameter('compression').value
        if compression not in COMPRESSIONS:
            raise ConfigurationError(
                f'parameter compression is {contract.quote(compression)}; expected one of'
                f' {", ".join(sorted(COMPRESSIONS))}')
        depth = int(self.get_parameter('queue_depth').value)
        include, exclude = self._patterns('include'), self._patterns('exclude')
        try:
            self._writer = BagWriter(
                output,
                compression=compression,
                chunk_size=int(self.get_parameter('chunk_size_kib').value) * 1024,
                flush_interval_s=float(self.get_parameter('flush_period_s').value),
                custom_data={'publish_time': 'source timestamp'})
        except BagError as err:
            raise ConfigurationError(f'parameter output: {err}') from err
        self._failure: BagError | None = None
        self._failure_wake = OneShot(self, self._raise_failure)
        self._disk = DiskWatch(self._writer.path, float(self.get_parameter('disk_warn_minutes').value),
                               float(self.get_parameter('disk_reserve_mib').value))
        self._disk_warned = False
        self._recorded = RecordedTopics(
            self, self._writer, depth=depth, include=include, exclude=exclude,
            fail=self._fail, fail_soon=self._fail_soon, written=self._arm_flush)
        try:
            self._start()
        except BagError as err:
            self._discard_empty_bag()
            raise ConfigurationError(str(err)) from err
        except ConfigurationError:
            self._discard_empty_bag()
            raise
        self.get_logger().info(
            f'recording {len(self._recorded.topics)} topics to {self._writer.file_path}')

    def _start(self) -> None:
        requested = [t for t in self.get_parameter('topics').value if t]
        if requested:
            for name in requested:
                self._recorded.want(name, None)
        else:
            for name, type_name in contract.TOPIC_TYPES.items():
                # A topic of more than one possible type is subscribed once its publishers
                # say which (discovery), with a QoS matched to theirs.
                self._recorded.want(
                    name, None if name in contract.TOPIC_TYPE_ALTERNATIVES else type_name)
            # TF and the robot model when something publishes them, as whatever type the
            # publishers offer (a topic whose .msg is not installed is left out, with a warning).
            for name in contract.CONVENTION_TOPIC_TYPES:
                self._recorded.want(name, None)
        self._recorded.discover()
        self._updater = diagnostics.Updater(
            self, float(self.get_parameter('diagnostics_period_s').value),
            hardware_id=str(self._writer.file_path))
        self._updater.add(DIAGNOSTIC_NAME, self._report)
        # No fast timer: the first message into an empty chunk sets the flush for when it
        # has waited flush_period_s (a full chunk is written by the MCAP writer at once).
        self._flush_wake = OneShot(self, self._flush_tick)
        self.create_timer(DISK_CHECK_S, self._check_disk)
        self.create_timer(float(self.get_parameter('discovery_period_s').value),
                          self._recorded.discover)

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
                if hasattr(self, '_flush_wake'):
                    self._flush_wake.set(None)   # the new period applies to what waits now
                    self._arm_flush()
            elif param.name == 'disk_warn_minutes' and hasattr(self, '_disk'):
                self._disk.warn_minutes = float(param.value)
            elif param.name == 'disk_reserve_mib' and hasattr(self, '_disk'):
                self._disk.reserve_mib = float(param.value)

    def _fail(self, err: BagError) -> NoReturn:
        self._failure = err
        self.get_logger().error(contract.cap_reason(f'recording stopped: {err}'))
        raise err

    def _fail_soon(self, err: BagError) -> None:
        """A message could not be written: stop as _fail does, from a timer callback."""
        if self._failure is None:
            self._failure = err
            self.get_logger().error(contract.cap_reason(f'recording stopped: {err}'))
            self._failure_wake.set(time.monotonic())

    def _raise_failure(self) -> None:
        if self._failure is not None:
            raise self._failure

    # -- timers -------------------------------------------------------------------------
    def _arm_flush(self) -> None:
        if self._flush_wake.due_s is None:
            due = self._writer.flush_due_s()
            if due is not None:
                self._flush_wake.set(due)

    def _flush_tick(self) -> None:
        try:
            self._writer.flush_if_due()
        except BagError as err:
            self._fail(err)
        self._arm_flush()   # early (the period was shortened meanwhile): set again

    def _check_disk(self) -> None:
        """Look at the free space: WARN early (logged once per episode), stop before it is gone."""
        try:
            size = self._writer.file_path.stat().st_size
            state = self._disk.look(time.monotonic(), size)
        except OSError as err:
            self.get_logger().warning(f'cannot look at the disk of {self._writer.path}: {err}',
                                      throttle_duration_sec=60.0)
            return
        if state.stop:
            self._updater.force_update()
            self._fail(BagError(state.message))
        if state.level and not self._disk_warned:
            self.get_logger().warning(state.message)
        self._disk_warned = bool(state.level)

    def _report(self, stat: diagnostics.StatusWrapper) -> None:
        """The recorder's state for /diagnostics (recorder.report)."""
        fill_status(stat, self._recorded.topics, self._writer, self._disk.state)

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


def main(args: list[str] | None = None) -> None:
    """Entry point: spin the recorder; exit 2 on bad configuration, 1 if writing fails."""
    try:
        code = spin.run(Recorder, args)
    except BagError as err:
        print(f'recorder: error: {err}', file=sys.stderr, flush=True)
        code = EXIT_WRITE_FAILED
    sys.exit(code)


if __name__ == '__main__':
    main()
