"""Several nodes in one process on one executor, like a ROS 2 component container.

    snake_container MODULE:CLASS [MODULE:CLASS ...] [--ros-args ...]

Each MODULE:CLASS is a node class built with no arguments (e.g.
``snake_servo_driver.node:ServoDriverNode``); they share one context, so the ``--ros-args``
apply to all of them: ``-r __ns:=/snake`` puts every node in the namespace, ``-p name:=value``
sets ``name`` in every node that declares it (rcl has no per-node ``-p``; for a value meant
for one node only, use ``--params-file`` with the node's name as the key, or a node-targeted
remap ``-r node_name:from:=to``). One executor spins them all: its kind is the nodes'
common ``executor`` parameter (parameters.executor), so ``-p executor:=events`` or
``:=python`` picks it for all; nodes that disagree are bad configuration (exit code 2).
SIGINT/SIGTERM or an rclpy shutdown from any node (the planner's exit_when_done) stops and
destroys every node, in reverse order of creation.
"""

from __future__ import annotations

import importlib
import sys
from typing import Callable, Sequence

from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from snake_msgs_py import parameters
from snake_msgs_py.runtime import spin
from snake_msgs_py.errors import ConfigurationError

USAGE = 'usage: snake_container MODULE:CLASS [MODULE:CLASS ...] [--ros-args ...]'


def node_factory(spec: str) -> Callable[[], Node]:
    """The node class named 'module:Class' (ConfigurationError if it cannot be imported)."""
    module_name, _, class_name = spec.partition(':')
    if not module_name or not class_name:
        raise ConfigurationError(f'node {spec!r}: expected MODULE:CLASS')
    try:
        factory = getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError) as err:
        raise ConfigurationError(f'node {spec!r} cannot be loaded ({err})') from err
    if not (isinstance(factory, type) and issubclass(factory, Node)):
        raise ConfigurationError(f'node {spec!r} is not an rclpy Node class')
    return factory


def common_executor(nodes: list[Node]) -> str:
    """The executor kind every node's ``executor`` parameter names (ConfigurationError if not one)."""
    kinds = {node.get_name(): parameters.executor(node) for node in nodes}
    if len(set(kinds.values())) > 1:
        listed = ', '.join(f'{name}: {kind}' for name, kind in kinds.items())
        raise ConfigurationError(f'parameter {parameters.EXECUTOR_PARAMETER} differs between the'
                                 f' nodes ({listed}); set one with -p executor:=KIND')
    return next(iter(kinds.values()), 'python')


def main(args: Sequence[str] | None = None) -> None:
    """Entry point: build the named nodes, spin them together; exit 2 on bad configuration."""
    argv = list(sys.argv if args is None else args)
    specs = remove_ros_args(argv)[1:]
    if not specs:
        print(USAGE, file=sys.stderr)
        sys.exit(spin.EXIT_BAD_CONFIGURATION)
    try:
        makers = [node_factory(spec) for spec in specs]
    except ConfigurationError as err:
        print(f'bad configuration: {err}', file=sys.stderr, flush=True)
        sys.exit(spin.EXIT_BAD_CONFIGURATION)
    sys.exit(spin.run_nodes(makers, argv, common_executor))


if __name__ == '__main__':
    main()
