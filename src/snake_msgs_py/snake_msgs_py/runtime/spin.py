"""The one way every node of the stack is run (ros2/demos talker pattern, Jazzy).

rclpy's own signal handlers shut the context down inside the handler, which can break an
executor in the middle of building its wait set (or a node in the middle of its
constructor), and once triggered they hand the signals back to their previous owners
(SIGTERM: the default action, which kills the process before a bag's summary is written).
So right after rclpy.init, handlers that only set a flag replace them, and the spinner
spins in short slices until the flag is set or rclpy is shut down (rclpy 7.1's
EventsExecutor.spin() does not return on shutdown; spin_once does). Between slices it fires
the nodes' one-shots that are due (wake.Timetable), and a slice ends at the earliest one.
"""

from __future__ import annotations

import signal
import sys
import time
import traceback
from typing import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from snake_msgs_py import parameters, wake
from snake_msgs_py.errors import ConfigurationError
from snake_msgs_py.parameters import EXECUTOR_KINDS

# Exit code of a node whose start-up configuration is unusable (every node, one policy).
EXIT_BAD_CONFIGURATION = 2
# Exit code of a process one of whose nodes raised from a callback (the others are stopped too).
EXIT_NODE_FAILED = 1

# Longest a stop request waits for the spin loop to notice it (s).
SLICE_S = 0.1


class StopSignals:
    """SIGINT/SIGTERM only set ``requested`` (rclpy's handlers removed); later ones are ignored.

    Installed right after rclpy.init, before the node is built: a signal while a node's
    constructor runs then waits for it instead of shutting the context down under it (an
    executor built on a dead context leaves a traceback from its __del__).
    """

    def __init__(self) -> None:
        from rclpy.signals import uninstall_signal_handlers

        self.requested = False
        uninstall_signal_handlers()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, frame: object) -> None:
        # Later signals are ignored: the node is already finishing (e.g. writing a bag).
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        self.requested = True


class Spinner:
    """Spins nodes on a single-threaded or events executor until SIGINT/SIGTERM."""

    def __init__(self, kind: str = 'python', stop: StopSignals | None = None) -> None:
        if kind == 'events':
            from rclpy.experimental import EventsExecutor
            self._executor = EventsExecutor()
        elif kind == 'python':
            self._executor = SingleThreadedExecutor()
        else:
            raise ValueError(f'executor kind {kind!r}; expected one of {EXECUTOR_KINDS}')
        self._stop = stop if stop is not None else StopSignals()

    @property
    def stop_requested(self) -> bool:
        """Whether SIGINT or SIGTERM has arrived."""
        return self._stop.requested

    def add_node(self, node: Node) -> None:
        """Add a node to the executor."""
        self._executor.add_node(node)

    def spin(self) -> None:
        """Run callbacks, and fire the nodes' one-shots when due (wake.Timetable), until a
        signal or an rclpy shutdown; leaves via ExternalShutdownException."""
        table = wake.attach(self._executor)
        try:
            while not self._stop.requested and rclpy.ok():
                table.fire_due(time.monotonic())
                # One callback at most, or the earliest one-shot's time (a set in that
                # callback is seen next round).
                wait = min(SLICE_S, max(0.0, table.next_due_s() - time.monotonic()))
                self._executor.spin_once(timeout_sec=wait)
        finally:
            wake.detach(self._executor)
        raise ExternalShutdownException()


def run(make_node: Callable[[], Node], args: Sequence[str] | None = None,
        executor_kind: Callable[[Node], str] | None = None) -> int:
    """Init rclpy, build the node, spin until Ctrl-C/SIGTERM, then clean up.

    ``executor_kind(node)`` picks 'python' (rclpy's SingleThreadedExecutor) or 'events'
    once the node exists, so it can come from one of the node's parameters; without it the
    node's ``executor`` parameter decides (parameters.executor: declared if the node has
    none, default python).
    A signal while the node is being built stops it as soon as it exists, without spinning.
    A ConfigurationError from the node's constructor is bad configuration: one line on
    stderr naming it, and EXIT_BAD_CONFIGURATION (2) returned, in every node alike; else 0.
    Entry points end with ``sys.exit(spin.run(...))``.
    """
    pick = executor_kind if executor_kind is not None else parameters.executor
    return run_nodes([make_node], args, lambda nodes: pick(nodes[0]))


def failed_node(err: BaseException, nodes: Sequence[Node]) -> str:
    """The name of the node whose method raised ``err`` (innermost in its traceback), else 'unknown'."""
    name = 'unknown'
    tb = err.__traceback__
    while tb is not None:
        owner = tb.tb_frame.f_locals.get('self')
        for node in nodes:
            if owner is node:
                name = node.get_name()
        tb = tb.tb_next
    return name


def run_nodes(makers: Sequence[Callable[[], Node]], args: Sequence[str] | None = None,
              executor_kind: Callable[[list[Node]], str] | None = None) -> int:
    """run() for several nodes in one process and one executor (a component container).

    The nodes are built in order in one context (its arguments apply to all of them); a
    ConfigurationError from any is exit code 2, the ones already built are destroyed
    (in reverse order, as after a signal). With several nodes, one that raises from a
    callback is named on stderr and every node is destroyed: EXIT_NODE_FAILED (a single
    node's exception goes to its entry point, which says what it means).
    """
    rclpy.init(args=None if args is None else list(args))
    stop = StopSignals()
    nodes: list[Node] = []
    try:
        try:
            for make_node in makers:
                nodes.append(make_node())
                if stop.requested:
                    raise ExternalShutdownException()
            kind = executor_kind(nodes) if executor_kind is not None else 'python'
        except ConfigurationError as err:
            print(f'bad configuration: {err}', file=sys.stderr, flush=True)
            return EXIT_BAD_CONFIGURATION
        spinner = Spinner(kind, stop)
        for node in nodes:
            spinner.add_node(node)
        spinner.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as err:   # noqa: BLE001 - the process boundary: any callback's failure
        if len(makers) == 1:
            raise   # one node: its own entry point says what its failure means
        # A node that raised leaves the shared process: name it and stop the others with it,
        # rather than a traceback that names no node, or nodes left running beside a dead one.
        name = failed_node(err, nodes)
        others = [n.get_name() for n in nodes if n.get_name() != name]
        print(f'node {name} failed: {type(err).__name__}: {err}'
              + (f' (stopping {", ".join(others)} with it)' if others else ''),
              file=sys.stderr, flush=True)
        traceback.print_exception(err, file=sys.stderr)
        return EXIT_NODE_FAILED
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
