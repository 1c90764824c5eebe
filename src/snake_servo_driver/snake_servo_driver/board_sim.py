"""board_sim: the SC16A board and its servos on a pseudo-terminal (its own process).

Prints the slave device path alone on stdout line 1, then serves until SIGINT/SIGTERM
(exit 0). The behaviour is BoardModel's; this module only moves bytes between the
pseudo-terminal and the model at the right moments, injects port faults, and streams two
optional files, each flushed per line so that its memory stays bounded however long it runs:
a JSON-lines event log that tests read (every byte received, frames, moves, replies; times in
the board's clock, which its first 'clock' event maps onto epoch ns), and an
arrivals CSV, the ground truth of when each servo reached its target (ARRIVALS_HEADER; times
in CLOCK_REALTIME ns since the epoch, as bag timestamps).

Like a real line, the board reads no more from the host while more than
_MAX_RX_BACKLOG_S of wire time is queued: a host that writes faster than the baud rate
fills the pseudo-terminal and blocks, instead of growing the board's queue.

Timing: the board's clock starts when bytes are read from the pseudo-terminal. On a loaded
machine the kernel hands written bytes over late (its worker thread waits for a CPU: 1-27 ms
seen beside CPU-bound processes), and the simulated board then acts that much later than a
real line would let it; the events log shows it (each 'rx' beside the writer's own times).

Signals: SIGUSR1 drops the port (closes the pseudo-terminal, removes --link) for --down-s
seconds, then opens a new one; SIGUSR2 toggles --mute (with --silent: the silent channels).

Fault options: --mute (no reply at all), --silent CH (one channel never replies, as a dead
servo; repeatable), --fault-after S (those two come on only after S seconds), --garbage-rate P and --truncate-rate P (spoilt replies), --drop-after S
and --down-s S (the port goes away), --exit-after S (the board process ends).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import select
import signal
import threading
import time
import tty
from pathlib import Path
from typing import Any, Callable, Protocol, Sequence, TextIO

from snake_servo_driver import protocol
from snake_servo_driver.board_model import BoardModel, Faults, Listener, Move

# Longest the loop sleeps without checking for a stop request or a scheduled fault (s).
_MAX_WAIT_S = 0.05
# Wire time (s) of received bytes the board queues before it stops reading the host.
_MAX_RX_BACKLOG_S = 1.0

ARRIVALS_HEADER = ('channel', 'position', 'speed', 'command_time_ns', 'arrival_time_ns', 'superseded')


def epoch_offset_ns(clock: Callable[[], float]) -> int:
    """CLOCK_REALTIME ns minus ``clock()`` in ns, now (add it to a clock reading to get epoch ns)."""
    before = clock()
    now_ns = time.time_ns()
    after = clock()
    return now_ns - round((before + after) / 2 * 1e9)


class ArrivalsWriter:
    """Writes one ``header`` row per finished move to ``out``, flushed per row."""

    def __init__(self, out: TextIO, offset_ns: int, header: Sequence[str] = ARRIVALS_HEADER) -> None:
        self.out = out
        self.offset_ns = offset_ns
        self.rows = 0
        self._csv = csv.writer(out, lineterminator='\n')
        self._csv.writerow(header)
        out.flush()

    def epoch_ns(self, t: float) -> int:
        """Model time ``t`` (s of the board's clock) as CLOCK_REALTIME ns since the epoch."""
        return round(t * 1e9) + self.offset_ns

    def write(self, move: Move) -> None:
        """One row: the move's command and, unless it was superseded first, its exact arrival."""
        arrival = '' if move.superseded else self.epoch_ns(move.t_arrival)
        self.write_row((move.channel, move.position, move.speed, self.epoch_ns(move.t_command),
                        arrival, int(move.superseded)))

    def write_row(self, row: Sequence[object]) -> None:
        """One row as given, flushed."""
        self._csv.writerow(row)
        self.out.flush()
        self.rows += 1


def read_arrivals(path: str | Path) -> list[dict[str, int | None]]:
    """The arrivals CSV a board_sim process wrote, as dicts of ints (arrival_time_ns None if superseded)."""
    rows = []
    with open(path, newline='') as f:
        for row in csv.DictReader(f):
            if None in row.values() or row.get('superseded') in (None, ''):
                break   # a line still being written
            rows.append({k: (int(v) if v != '' else None) for k, v in row.items()})
    return rows


class BusModel(Protocol):
    """What PtyBoard serves: a line model in explicit time (BoardModel, dxl_bus.DxlBus)."""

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


class PtyBoard:
    """A BusModel (the SC16A BoardModel by default) on a pseudo-terminal; run() in a thread or as main loop."""

    arrivals_header: Sequence[str] = ARRIVALS_HEADER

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
        """Stream the model's events out as they happen (the model keeps only recent ones)."""
        if kind == 'arrival':
            if self.arrivals is not None and isinstance(item, Move):
                self.arrivals.write(item)
            return
        if self._events is None:
            return
        if kind == 'frame' and isinstance(item, tuple):
            t, f = item
            self._log({'kind': 'frame', 't': t, 'channel': f.channel, 'position': f.position, 'speed': f.speed})
        elif kind == 'move' and isinstance(item, Move):
            self._log({'kind': 'move', 'channel': item.channel, 't_command': item.t_command,
                       't_arrival': item.t_arrival, 'start_deg': item.start_deg,
                       'target_deg': item.target_deg, 'speed': item.speed})
        elif kind == 'request' and isinstance(item, tuple):
            t, ch = item
            self._log({'kind': 'request', 't': t, 'channel': ch})
        # 'rx' is logged by run(), which knows the chunk as read from the port.

    def close(self) -> None:
        """Report the moves that arrived by now, then release the pseudo-terminal and the link."""
        with self.lock:
            self.model.advance(self.clock())   # replies still on the wire are dropped with the port
        if self.is_open:
            self.close_port()


def read_events(path: str | Path) -> list[dict[str, Any]]:
    """The JSON-lines event log a board_sim process wrote (complete lines only)."""
    events = []
    for line in Path(path).read_text().splitlines():
        try:
            events.append(json.loads(line))
        except json.JSONDecodeError:
            break   # a line still being written
    return events


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='board_sim', description=__doc__.split('\n')[0])
    p.add_argument('--baud', type=int, default=9600, help='line rate in baud (bytes take 10 bits)')
    p.add_argument('--initial-deg', type=float, default=0.0, help='initial servo angle (deg)')
    p.add_argument('--link', help='keep a symlink at this path to the current pseudo-terminal')
    p.add_argument('--events', help='write a JSON-lines event log here')
    p.add_argument('--arrivals', metavar='FILE',
                   help='write one CSV line per servo move when it arrives or is superseded: '
                        + ','.join(ARRIVALS_HEADER) + ' (times CLOCK_REALTIME ns since the epoch)')
    p.add_argument('--mute', action='store_true', help='fault: never reply to position requests')
    p.add_argument('--silent', type=int, action='append', default=[], metavar='CH',
                   help='fault: channel CH never replies (a dead servo); repeatable')
    p.add_argument('--fault-after', type=float, metavar='S',
                   help='fault: --mute and --silent come on only after S seconds')
    p.add_argument('--garbage-rate', type=float, default=0.0, help='fault: P(random bytes before a reply)')
    p.add_argument('--truncate-rate', type=float, default=0.0, help='fault: P(a reply loses its tail)')
    p.add_argument('--drop-after', type=float, help='fault: close the port after this many seconds')
    p.add_argument('--down-s', type=float, default=1.0, help='seconds a dropped port stays away')
    p.add_argument('--exit-after', type=float, help='fault: exit (code 0) after this many seconds')
    p.add_argument('--seed', type=int, default=0, help='random seed of the fault injection')
    return p


def main(args: Sequence[str] | None = None) -> None:
    """Console entry point: board_sim [--baud 9600] [options]."""
    parser = _parser()
    opts = parser.parse_args(args)
    for name in ('garbage_rate', 'truncate_rate'):
        if not 0.0 <= getattr(opts, name) <= 1.0:
            parser.error(f'--{name.replace("_", "-")} must be within 0–1, got {getattr(opts, name)}')
    if opts.baud <= 0:
        parser.error(f'--baud must be positive, got {opts.baud}')
    bad = [ch for ch in opts.silent if not protocol.CHANNEL_MIN <= ch <= protocol.CHANNEL_MAX]
    if bad:
        parser.error(f'--silent channels {bad}: expected {protocol.CHANNEL_MIN}–{protocol.CHANNEL_MAX}')
    events = open(opts.events, 'w') if opts.events else None
    arrivals = open(opts.arrivals, 'w', newline='') if opts.arrivals else None
    # With --fault-after, --mute and --silent come on only then (after the driver's start-up
    # check, say); the spoilt-reply rates apply from the start.
    now = opts.fault_after is None
    model = BoardModel(baud=opts.baud, initial_deg=opts.initial_deg, seed=opts.seed,
                       faults=Faults(opts.mute and now, opts.garbage_rate, opts.truncate_rate,
                                     frozenset(opts.silent) if now else frozenset()))
    board = PtyBoard(model, link=opts.link, events=events, arrivals=arrivals)
    # Handlers first: a client may signal us as soon as it has read the path.
    signal.signal(signal.SIGINT, lambda *_: board.stop())
    signal.signal(signal.SIGTERM, lambda *_: board.stop())
    signal.signal(signal.SIGUSR1, lambda *_: board.request_drop(opts.down_s))

    def toggle_mute(*_: object) -> None:
        if opts.silent:   # with --silent, SIGUSR2 switches the silent channels instead
            model.faults.silent = frozenset() if model.faults.silent else frozenset(opts.silent)
        else:
            model.faults.mute = not model.faults.mute
    signal.signal(signal.SIGUSR2, toggle_mute)
    print(board.path, flush=True)

    def arm() -> None:
        model.faults.mute = opts.mute
        model.faults.silent = frozenset(opts.silent)
    timers = [] if now else [threading.Timer(opts.fault_after, arm)]
    serve(board, opts.down_s, opts.drop_after, opts.exit_after, (events, arrivals), timers)


def serve(board: PtyBoard, down_s: float, drop_after: float | None, exit_after: float | None,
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


if __name__ == '__main__':
    main()
