"""The one way every node of the stack is run (ros2/demos talker pattern, Jazzy).

rclpy's own signal handlers shut the context down inside the handler, which can break an
executor in the middle of building its wait set, and once triggered they hand the signals
back to their previous owners (SIGTERM: the default action, which kills the process before
a bag's summary is written). So the spinner installs handlers that only set a flag, and
spins in short slices until the flag is set or rclpy is shut down (rclpy 7.1's
EventsExecutor.spin() does not return on shutdown; spin_once does).
"""

from __future__ import annotations

import signal
from typing import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

EXECUTOR_KINDS = ('python', 'events')
# Longest a stop request waits for the spin loop to notice it (s).
SLICE_S = 0.1


class Spinner:
    """Spins nodes on a single-threaded or events executor until SIGINT/SIGTERM."""

    def __init__(self, kind: str = 'python') -> None:
        from rclpy.signals import uninstall_signal_handlers

        if kind == 'events':
            from rclpy.experimental import EventsExecutor
            self._executor = EventsExecutor()
        elif kind == 'python':
            self._executor = SingleThreadedExecutor()
        else:
            raise ValueError(f'executor kind {kind!r}; expected one of {EXECUTOR_KINDS}')
        self.stop_requested = False
        uninstall_signal_handlers()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, frame: object) -> None:
        # Later signals are ignored: the node is already finishing (e.g. writing a bag).
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        self.stop_requested = True

    def add_node(self, node: Node) -> None:
        """Add a node to the executor."""
        self._executor.add_node(node)

    def spin(self) -> None:
        """Run callbacks until a signal or an rclpy shutdown; leaves via ExternalShutdownException."""
        while not self.stop_requested and rclpy.ok():
            self._executor.spin_once(timeout_sec=SLICE_S)
        raise ExternalShutdownException()


def run(make_node: Callable[[], Node], args: Sequence[str] | None = None,
        executor_kind: Callable[[Node], str] | None = None) -> None:
    """Init rclpy, build the node, spin until Ctrl-C/SIGTERM, then clean up.

    ``executor_kind(node)`` picks 'python' (rclpy's SingleThreadedExecutor, the default)
    or 'events' once the node exists, so it can come from one of the node's parameters.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        spinner = Spinner(executor_kind(node) if executor_kind is not None else 'python')
        spinner.add_node(node)
        spinner.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # A SIGINT/SIGTERM while the node is still being built shuts the context down under
        # its constructor, and rclpy raises from the invalid context: that is the requested
        # stop, not a crash. Anything else is a real error.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
