#!/usr/bin/env python3
"""servo_driver with timestamps along the target path (a benchmark tool, not for the robot).

Runs the servo_driver node unchanged, its methods wrapped to record CLOCK_MONOTONIC times
(the clock board_sim and bench_servo.py use): the intake's take (its thread), the targets
callback's entry and exit,
target validation, the serial service, the reply read, the move plan, the burst's write()
call. On exit it writes one JSON line per event to the file named by the first argument;
bench_servo.py --trace joins them with the publish times and board_sim's event log.

  python trace_driver.py OUT.jsonl --ros-args -p port:=/dev/pts/N ...
"""

from __future__ import annotations

import atexit
import json
import sys
import time
from typing import Any, Callable

from snake_msgs_py.intake import Inlet

from snake_servo_driver import node
from snake_servo_driver.sc16a import link
from snake_servo_driver.sc16a import board as sc16a
from snake_servo_driver.sc16a import core as driver
EVENTS: list[dict[str, Any]] = []
_state = {'in_callback': False}


def _wrap(cls: type, name: str, kind: str, extra: Callable[..., dict[str, Any]] | None = None) -> None:
    """Record (kind, t0, t1) around every call of cls.name."""
    inner = getattr(cls, name, None)
    if inner is None:
        return

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.monotonic()
        out = inner(*args, **kwargs)
        t1 = time.monotonic()
        ev = {'kind': kind, 't0': t0, 't1': t1, 'cb': _state['in_callback']}
        if extra is not None:
            ev.update(extra(args, out))
        EVENTS.append(ev)
        return out
    setattr(cls, name, wrapper)


def _wrap_callback() -> None:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    inner = node.ServoDriverNode._on_targets

    def on_targets(self: Any, batch: Any) -> None:
        t0 = time.monotonic()
        _state['in_callback'] = True
        try:
            inner(self, batch)
        finally:
            _state['in_callback'] = False
            EVENTS.append({'kind': 'callback', 't0': t0, 't1': time.monotonic(),
                           'position': list(deserialize_message(batch[-1], JointState).position)})
    node.ServoDriverNode._on_targets = on_targets


def _dump(path: str) -> None:
    from snake_servo_driver.sc16a import arrival as sync
    cache = getattr(sync, 'PLAN_CACHE', None)
    if cache is not None:
        EVENTS.append({'kind': 'plan_cache', 't0': 0.0, 't1': 0.0, 'hits': cache.hits, 'misses': cache.misses})
    with open(path, 'w') as f:
        for ev in EVENTS:
            f.write(json.dumps(ev) + '\n')


def main() -> None:
    """Wrap, then run the node as its console script does."""
    out = sys.argv.pop(1)
    atexit.register(_dump, out)
    _wrap_callback()
    _wrap(Inlet, 'on_ready', 'intake')
    _wrap(driver.SC16ACore, 'submit_target', 'submit')
    _wrap(driver.SC16ACore, 'service', 'service')
    _wrap(driver.SC16ACore, '_read', 'read')
    _wrap(driver.SC16ACore, 'plan', 'plan')
    _wrap(sc16a.SC16ABoard, 'plan', 'board_plan',
          lambda args, out: {'moving': sum(g.start_at is not None for g in args[1]), 'mode': out.mode})
    _wrap(driver.SC16ACore, '_send_move', 'send_move')
    _wrap(link.SerialLink, 'write', 'write', lambda args, out: {'hex': bytes(args[1]).hex()})
    node.main()


if __name__ == '__main__':
    main()
