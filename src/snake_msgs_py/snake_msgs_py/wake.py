"""Event-driven waking for nodes: a call handed to a node's executor, a one-shot wake set to
a time, and a rate limit.

A node that acts when a message arrives still needs a wake for what a rate limit held back:
``OneShot`` fires once at the time it was set to (steady clock, s) and then waits to be set
again, so a node with nothing due is not woken at all (a fixed-rate timer wakes it every
period, message or not). ``RateGate`` is the rate limit: at most one event per period.
``Handoff`` runs a node's method on that node's executor, posted from any thread (the
intake's, the serial port watch's, the one-shots' alarm). A subscription that other nodes
could flood goes through intake.py instead, which keeps the flood out of the executor.

No rclpy timer is reset while its node spins. On rclpy 7.1's EventsExecutor (the robot
process's), timers reset at a high rate (one-shots set again after every callback) made the
periodic timers of the same nodes (diagnostics) fire late by seconds, then in bursts; on a
busy machine the bursts grew until one process's events were never all run (its nodes
stopped answering at all). So a one-shot is timed without a timer: on an executor that runtime.spin's Spinner
spins, the spin loop fires it itself (a ``Timetable``: it waits in the executor no longer
than the earliest due time, no thread or task in between); on any other executor, one
thread per process (``_Alarm``) waits for it and hands it over as a task, which both
executors take from any thread. A node's timer of its own is only the way in before the
node is on an executor, and the way out for an exception.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from typing import Any, Callable, Protocol

from rclpy.exceptions import InvalidHandle
from rclpy.node import Node

# The hand-over timer's period (s): it runs once per reset, as soon as it can.
HANDOFF_TIMER_S = 0.0001


class Handoff:
    """Runs ``call()`` on ``node``'s executor, posted from any thread (``post``), as soon as it can.

    The call is queued as a task of the node's executor (both of rclpy's executors queue
    tasks from any thread and wake at once). Before the node is on an executor, a stopped
    timer of the node's is reset instead, so the call runs once the node spins. What the call
    raises comes out of that timer: out of a task, rclpy 7.1's EventsExecutor crashes the
    process (SIGSEGV); out of a timer it reaches the spinner like any callback's, which
    names the node. A post after the node was destroyed is dropped.
    """

    def __init__(self, node: Node, call: Callable[[], None]) -> None:
        self._node = node
        self._call = call
        self._failure: Exception | None = None
        self._timer = node.create_timer(HANDOFF_TIMER_S, self._on_timer, autostart=False)

    def post(self) -> None:
        """From any thread: run the call on the node's executor as soon as it can."""
        executor = self._node.executor
        # InvalidHandle: shut down or destroyed, the node is ending.
        with contextlib.suppress(InvalidHandle):
            if executor is None:
                self._timer.reset()
            else:
                executor.create_task(self._run_task)

    def _run_task(self) -> None:
        if not self._timer.handle.pointer:
            return   # the node was destroyed after the post
        try:
            self._call()
        except Exception as err:   # noqa: BLE001 (not swallowed: raised again from the timer)
            self._failure = err
            self._timer.reset()

    def _on_timer(self) -> None:
        self._timer.cancel()
        if self._failure is not None:
            err, self._failure = self._failure, None
            raise err
        self._call()


class _Keeper(Protocol):
    """What times a one-shot: a Timetable (its executor's spin loop) or the alarm thread."""

    def arm(self, shot: 'OneShot', due_s: float) -> None: ...
    def disarm(self, shot: 'OneShot') -> None: ...


class Timetable:
    """The one-shots of the nodes on one executor, fired by the loop that spins it (runtime.spin).

    The loop asks ``next_due_s`` how long it may wait in the executor and calls ``fire_due``
    between its waits, on the executor's thread: both cost a comparison while nothing is due
    (the loop runs once per callback). A process has a few one-shots: a change looks at all.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()   # a one-shot may be set from another thread
        self._due: dict['OneShot', float] = {}
        self._earliest = math.inf   # the earliest armed time (monotonic s)

    def arm(self, shot: 'OneShot', due_s: float) -> None:
        """Fire ``shot`` at ``due_s`` (monotonic s), replacing its earlier time."""
        with self._lock:
            self._due[shot] = due_s
            self._earliest = min(self._due.values())

    def disarm(self, shot: 'OneShot') -> None:
        """Do not fire ``shot``."""
        with self._lock:
            if self._due.pop(shot, None) is not None:
                self._earliest = min(self._due.values(), default=math.inf)

    def next_due_s(self) -> float:
        """The earliest armed time (monotonic s); infinity if none."""
        return self._earliest

    def take_due(self, now_s: float) -> list['OneShot']:
        """The one-shots due at ``now_s`` (monotonic s), no longer armed."""
        if now_s < self._earliest:
            return []
        with self._lock:
            due = [shot for shot, at in self._due.items() if at <= now_s]
            for shot in due:
                del self._due[shot]
            self._earliest = min(self._due.values(), default=math.inf)
        return due

    def fire_due(self, now_s: float) -> None:
        """Fire every one-shot due at ``now_s`` (monotonic s), on the calling thread."""
        for shot in self.take_due(now_s):
            shot._fire()


# The executors a Spinner spins (by id) and their timetables: attach() and detach().
_TIMETABLES: dict[int, Timetable] = {}


def attach(executor: Any) -> Timetable:
    """The timetable of ``executor``'s one-shots, which its spin loop now fires (until detach)."""
    return _TIMETABLES.setdefault(id(executor), Timetable())


def detach(executor: Any) -> None:
    """``executor``'s spin loop has ended: its one-shots set from now on go to the alarm thread."""
    _TIMETABLES.pop(id(executor), None)


class _Alarm:
    """One daemon thread per process that waits for the earliest one-shot of its timetable and
    posts each that is due (wake.Handoff)."""

    def __init__(self) -> None:
        self._table = Timetable()
        self._cond = threading.Condition()   # wakes the thread for a time sooner than its wait
        self._sleeping_until = math.inf   # when the thread wakes by itself (monotonic s)
        self._thread: threading.Thread | None = None

    def arm(self, shot: 'OneShot', due_s: float) -> None:
        """Post ``shot`` once at ``due_s`` (monotonic s), replacing its earlier time."""
        with self._cond:
            self._table.arm(shot, due_s)
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name='one-shot-alarm', daemon=True)
                self._thread.start()
            elif due_s < self._sleeping_until:
                self._cond.notify()

    def disarm(self, shot: 'OneShot') -> None:
        """Do not post ``shot`` (a wake for it finds nothing due and waits again)."""
        self._table.disarm(shot)

    def _run(self) -> None:
        while True:
            with self._cond:
                now = time.monotonic()
                due = self._table.take_due(now)
                if not due:
                    self._sleeping_until = self._table.next_due_s()
                    wait = self._sleeping_until - now
                    self._cond.wait(None if math.isinf(wait) else wait)
                    continue
                self._sleeping_until = -math.inf   # posting: every arm() meanwhile is seen next
            for shot in due:   # outside the lock: posting takes the GIL and the executor's lock
                shot.handoff.post()


_ALARM = _Alarm()


class OneShot:
    """Calls ``callback()`` once, on the node's executor, at the steady-clock time (s) it was last set to."""

    def __init__(self, node: Node, callback: Callable[[], None]) -> None:
        self._node = node
        self._callback = callback
        self.handoff = Handoff(node, self._fire)
        self.due_s: float | None = None   # when it fires (time.monotonic s); None: not set
        self._keeper: _Keeper | None = None   # what times it: a Timetable or the alarm

    def set(self, due_s: float | None) -> None:
        """Fire at ``due_s`` (monotonic s; replaces an earlier setting; a time past fires at
        once); None: do not fire."""
        if due_s == self.due_s:
            return   # already set to that (the node recomputes it after every callback)
        self.due_s = due_s
        executor = self._node.executor
        table = None if executor is None else _TIMETABLES.get(id(executor))
        keeper: _Keeper = _ALARM if table is None else table
        if self._keeper is not None and (due_s is None or self._keeper is not keeper):
            self._keeper.disarm(self)
            self._keeper = None
        if due_s is not None:
            keeper.arm(self, due_s)
            self._keeper = keeper

    def at_latest(self, due_s: float) -> None:
        """Fire at ``due_s`` unless it is already set to fire sooner."""
        if self.due_s is None or due_s < self.due_s:
            self.set(due_s)

    def _fire(self) -> None:
        # A post for a time the node has since moved later (or cancelled) is not yet due.
        if self.due_s is None or time.monotonic() < self.due_s:
            return
        self.due_s = None
        self._callback()


class RateGate:
    """Lets an event through at most once per ``period_s`` (0 = always), in slots a whole period apart.

    Slots advance by a whole period from the last one, so events that jitter around the same
    period are not cut to every other one; no two come closer than half a period, and over
    any run there is at most one more than the period allows.
    """

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.next_s = -math.inf   # the next slot's time (s on the caller's clock)

    def open(self, now_s: float) -> bool:
        """Whether an event may pass at now_s (s); if so, the slot is taken."""
        if now_s < self.next_s:
            return False
        self.next_s = max(self.next_s + self.period_s, now_s + 0.5 * self.period_s)
        return True
