"""A simulated device on a pseudo-terminal (the simulators' shared part): the loop that moves
bytes between the pseudo-terminal and a device model at the right moments, port drops, and the
two optional files every simulator streams, each flushed per line so that its memory stays
bounded however long it runs: a JSON-lines event log (times in the device's clock, which its
first 'clock' event maps onto epoch ns) and an arrivals CSV (times in CLOCK_REALTIME ns since
the epoch, as bag timestamps).

Like a real line, the device reads no more from the host while more than
_MAX_RX_BACKLOG_S of wire time is queued: a host that writes faster than the baud rate
fills the pseudo-terminal and blocks, instead of growing the device's queue.
"""

from __future__ import annotations

import csv
import json
import os
import select
import threading
import time
import tty
from pathlib import Path
from typing import Any, Callable, Protocol, Sequence, TextIO

from snake_servo_driver.common import clocks
from snake_servo_driver.sim.line import Listener

# Longest the loop sleeps without checking for a stop request or a scheduled fault (s).
_MAX_WAIT_S = 0.05
# Wire time (s) of received bytes the board queues before it stops reading the host.
_MAX_RX_BACKLOG_S = 1.0


def epoch_offset_ns(clock: Callable[[], float]) -> int:
    """CLOCK_REALTIME ns minus ``clock()`` in ns, now (add it to a clock reading to get epoch ns)."""
    return clocks.offset_ns(clock, time.time_ns)


class ArrivalsWriter:
    """Writes one ``header`` row per finished move to ``out``, flushed per row."""

    def __init__(self, out: TextIO, offset_ns: int, header: Sequence[str]) -> None:
        self.out = out
        self.offset_ns = offset_ns
        self.rows = 0
        self._csv = csv.writer(out, lineterminator='\n')
        self._csv.writerow(header)
        out.flush()

    def epoch_ns(self, t: float) -> int:
        """Model time ``t`` (s of the board's clock) as CLOCK_REALTIME ns since the epoch."""
        return round(t * 1e9) + self.offset_ns

    def write_row(self, row: Sequence[object]) -> None:
        """One row as given, flushed."""
        self._csv.writerow(row)
        self.out.flush()
        self.rows += 1


def read_arrivals(path: str | Path) -> list[dict[str, int | None]]:
    """The arrivals CSV a simulator process (board_sim, dxl_sim) wrote, as dicts of ints (arrival_time_ns None if superseded)."""
    rows = []
    with open(path, newline='') as f:
        for row in csv.DictReader(f):
            if None in row.values() or row.get('superseded') in (None, ''):
                break   # a line still being written
            rows.append({k: (int(v) if v != '' else None) for k, v in row.items()})
    return rows


class BusModel(Protocol):
    """What PtyDevice serves: a device model in explicit time (sc16a_board.BoardModel, dynamixel_bus.DxlBus)."""

    listener: Listener | None

    def feed(self, data: bytes, t: float) -> None:
        """Bytes that reached the device's input at ``t``."""

    def advance(self, t: float) -> bytes:
        """Act on input complete by ``t``; the output bytes whose wire time ended by ``t``."""

    def next_event_time(self) -> float | None:
        """Time of the next byte completion either way (None if idle)."""

    def rx_backlog_s(self, t: float) -> float:
        """Wire time still needed at ``t`` for the input received so far."""

    def reset_line(self) -> None:
        """Drop bytes in flight both ways."""


def read_events(path: str | Path) -> list[dict[str, Any]]:
    """The JSON-lines event log a simulator process (board_sim, dxl_sim) wrote (complete lines only)."""
    events = []
    for line in Path(path).read_text().splitlines():
        try:
            events.append(json.loads(line))
        except json.JSONDecodeError:
            break   # a line still being written
    return events


class PtyDevice:
    """A BusModel on a pseudo-terminal; run() in a thread or as main loop. A simulator sets
    ``arrivals_header`` and streams its model's events (``_on_model_event``)."""

    arrivals_header: Sequence[str] = ()

    def __init__(self, model: BusModel, link: str | None = None, events: TextIO | None = None,
                 clock: Callable[[], float] = time.monotonic, arrivals: TextIO | None = None) -> None:
        self.model = model
        model.listener = self._on_model_event
        self.link = Path(link) if link else None
        self.clock = clock
        self.lock = threading.RLock()   # guards model and pty state for readers in other threads
        self.path: str | None = None
        self.drops = 0
        self._master: int | None = None
        self._slave: int | None = None
        self._reopen_at: float | None = None
        self._stop = threading.Event()
        self._drop_down_s: float | None = None
        self._events = events
        # One mapping of the board's clock onto epoch ns for both files (events: 'clock').
        self.epoch_offset_ns = epoch_offset_ns(clock)
        self._log({'kind': 'clock', 'epoch_offset_ns': self.epoch_offset_ns})
        self.arrivals = (ArrivalsWriter(arrivals, self.epoch_offset_ns, self.arrivals_header)
                         if arrivals is not None else None)
        self.open_port()

    # ---- port ----------------------------------------------------------------------------
    def open_port(self) -> str:
        """Open a new pseudo-terminal in raw mode (and point --link at it); returns the slave path."""
        with self.lock:
            master, slave = os.openpty()
            tty.setraw(slave)   # no echo, no line discipline: bytes pass untouched
            self._master, self._slave = master, slave
            self.path = os.ttyname(slave)
            self._reopen_at = None
            if self.link is not None:
                tmp = self.link.with_name(self.link.name + '.tmp')
                tmp.unlink(missing_ok=True)
                tmp.symlink_to(self.path)
                os.replace(tmp, self.link)
            self._log({'kind': 'open', 'path': self.path})
            return self.path

    def close_port(self, down_s: float | None = None) -> None:
        """Close the pseudo-terminal (the host sees the port vanish); reopen after down_s if given."""
        with self.lock:
            if self.link is not None:
                self.link.unlink(missing_ok=True)
            for fd in (self._master, self._slave):
                if fd is not None:
                    os.close(fd)
            self._master = self._slave = None
            self.model.reset_line()
            self.drops += 1
            self._reopen_at = None if down_s is None else self.clock() + down_s
            self._log({'kind': 'close'})

    @property
    def is_open(self) -> bool:
        """True while the pseudo-terminal exists."""
        return self._master is not None

    # ---- loop ----------------------------------------------------------------------------
    def stop(self) -> None:
        """Ask run() to return (safe from a signal handler or another thread)."""
        self._stop.set()

    def request_drop(self, down_s: float) -> None:
        """Ask run() to drop the port for down_s seconds (safe from a signal handler)."""
        self._drop_down_s = down_s

    def run(self) -> None:
        """Serve until stop(): read bytes, let the model act on time, write replies on time."""
        while not self._stop.is_set():
            if self._drop_down_s is not None:
                down_s, self._drop_down_s = self._drop_down_s, None
                if self.is_open:
                    self.close_port(down_s)
            master = self._master
            if master is None:
                if self._reopen_at is not None and self.clock() >= self._reopen_at:
                    self.open_port()
                else:
                    self._stop.wait(0.01)
                continue
            with self.lock:
                nxt = self.model.next_event_time()
                backlogged = self.model.rx_backlog_s(self.clock()) > _MAX_RX_BACKLOG_S
            wait = _MAX_WAIT_S if nxt is None else min(_MAX_WAIT_S, max(0.0, nxt - self.clock()))
            try:
                ready, _, _ = select.select([] if backlogged else [master], [], [], wait)
            except (OSError, ValueError):
                continue   # the port was closed by another thread
            with self.lock:
                if master != self._master:
                    continue
                if ready:
                    try:
                        data = os.read(master, 4096)
                    except OSError:
                        data = b''
                    if data:
                        now = self.clock()
                        self.model.feed(data, now)
                        self._log({'kind': 'rx', 't': now, 'hex': data.hex()})
                out = self.model.advance(self.clock())
                if out:
                    try:
                        os.write(master, out)
                    except OSError:
                        pass
                    self._log({'kind': 'tx', 't': self.clock(), 'hex': out.hex()})

    # ---- event log and arrivals ----------------------------------------------------------
    def _log(self, event: dict[str, object]) -> None:
        if self._events is not None:
            self._events.write(json.dumps(event) + '\n')
            self._events.flush()

    def _on_model_event(self, kind: str, item: object) -> None:
        """Stream the model's events out as they happen (a simulator overrides it for its model's events)."""

    def close(self) -> None:
        """Report the moves that arrived by now, then release the pseudo-terminal and the link."""
        with self.lock:
            self.model.advance(self.clock())   # replies still on the wire are dropped with the port
        if self.is_open:
            self.close_port()



def serve(board: PtyDevice, down_s: float, drop_after: float | None, exit_after: float | None,
          files: Sequence[TextIO | None], timers: Sequence[threading.Timer] = ()) -> None:
    """Run ``board`` until stopped (the simulators' main loop): ``timers`` and the optional
    port drop after ``drop_after`` s (for ``down_s`` s) and exit after ``exit_after`` s
    armed first; afterwards the timers cancelled, the board and ``files`` closed."""
    armed = list(timers)
    if drop_after is not None:
        armed.append(threading.Timer(drop_after, board.request_drop, (down_s,)))
    if exit_after is not None:
        armed.append(threading.Timer(exit_after, board.stop))
    for t in armed:
        t.daemon = True
        t.start()
    try:
        board.run()
    finally:
        for t in armed:
            t.cancel()
        board.close()
        for f in files:
            if f is not None:
                f.close()
