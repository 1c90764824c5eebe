"""What the servo_driver node needs from a board's params module (``sc16a.params``,
``dynamixel.params``): one interface, so the node holds no board's parameters, texts or checks.

Only the chosen board's module is imported (``boards.load``), and only its parameters, in its
own namespace (``sc16a.*``, ``dynamixel.*``), are declared: one parameter file serves every
board, and the other board's entries are ignored.
"""

from __future__ import annotations

import inspect
from types import ModuleType
from typing import Callable, Protocol

from rclpy.node import Node
from rclpy.parameter import Parameter

from snake_servo_driver.common.interface import ServoCore

# Slowest poll rate the node accepts, whatever the board (rounds/s): slower, a joint's reply is older than
# stale_after_s (0.5 s) between rounds and joint_states look stopped.
MIN_POLL_RATE_HZ = 5.0


class BoardParams(Protocol):
    """A board's params module as the node uses it."""

    COUNT_PARAMETER: str    # the list parameter whose length is the joint count
    ENABLED_TEXT: str       # servo/enable true reply
    DISABLED_TEXT: str      # servo/enable false reply (the emergency stop)

    def declare(self, node: Node) -> None:
        """Declare the board's own parameters on ``node``."""

    def make_core(self, node: Node, names: tuple[str, ...], port: str,
                  poll_rate_reason: Callable[[float], str]) -> ServoCore:
        """The board's core from ``node``'s parameters; ServoConfigurationError naming the bad one."""

    def started_line(self, node: Node, port: str) -> str:
        """The node's start-up log line."""

    def checked_line(self, port: str, ms: str) -> str:
        """The log line once the start-up check passed (``ms``: ' in N ms' or '')."""

    def check_change(self, param: Parameter) -> str:
        """Why a run-time change of one of the board's parameters is refused ('' if fine or not its)."""

    def apply_change(self, core: ServoCore, param: Parameter) -> bool:
        """Apply an accepted change to ``core``; False if ``param`` is not a settable one of the board's."""

    def configuration(self, core: ServoCore) -> dict[str, object]:
        """What the bag review needs to replay the bytes ``core`` writes (JSON-ready; servo_config)."""


def interface_problems(module: ModuleType) -> list[str]:
    """What ``module`` lacks of BoardParams (names, non-empty texts, function parameters); [] if none."""
    problems = []
    for name in BoardParams.__annotations__:
        value = getattr(module, name, None)
        if not isinstance(value, str) or not value:
            problems.append(f'{name}: expected a non-empty str, got {value!r}')
    for name, want in inspect.getmembers(BoardParams, inspect.isfunction):
        if name.startswith('_'):
            continue
        have = getattr(module, name, None)
        expected = list(inspect.signature(want).parameters)[1:]   # without self
        if not callable(have):
            problems.append(f'{name}: expected a function ({", ".join(expected)})')
        elif list(inspect.signature(have).parameters) != expected:
            problems.append(f'{name}: parameters {list(inspect.signature(have).parameters)},'
                            f' expected {expected}')
    return problems
