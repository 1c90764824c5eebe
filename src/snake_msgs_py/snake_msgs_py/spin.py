"""The one way every node of the stack is run (ros2/demos talker pattern, Jazzy)."""

from __future__ import annotations

from typing import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, Executor
from rclpy.node import Node


def run(make_node: Callable[[], Node], args: Sequence[str] | None = None,
        executor: Callable[[], Executor] | None = None) -> None:
    """Init rclpy, build the node, spin until Ctrl-C/SIGTERM, then clean up."""
    rclpy.init(args=args)
    node = None
    try:
        try:
            node = make_node()
        except Exception:
            # A SIGINT/SIGTERM while the node is still being built shuts the context
            # down under the constructor; that is a normal stop, not a crash.
            if rclpy.ok():
                raise
            return
        if executor is None:
            rclpy.spin(node)
        else:
            ex = executor()
            ex.add_node(node)
            ex.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
