"""The servo boards the driver knows: the ``board`` parameter's value -> that board's params
module, imported only when chosen, so a run loads one board's code (an SC16A run never
imports dynamixel_sdk)."""

from __future__ import annotations

import importlib
from typing import cast

from snake_msgs_py import contract

from snake_servo_driver.common.params import BoardParams, interface_problems
from snake_servo_driver.errors import ServoConfigurationError

# The one list of boards: value of ``board`` -> its params module (common.params.BoardParams).
BOARDS = {'sc16a': 'snake_servo_driver.sc16a.params', 'dynamixel': 'snake_servo_driver.dynamixel.params'}


def load(board: str) -> BoardParams:
    """The params module of ``board``; ServoConfigurationError naming it if it is not one of BOARDS."""
    if board not in BOARDS:
        raise ServoConfigurationError(f'parameter board = {contract.quote(board)};'
                                      f' expected one of {list(BOARDS)}')
    module = importlib.import_module(BOARDS[board])
    problems = interface_problems(module)
    if problems:
        raise ServoConfigurationError(f'board {board}: {BOARDS[board]} lacks part of the params'
                                      f' interface: {"; ".join(problems)}')
    return cast(BoardParams, module)
