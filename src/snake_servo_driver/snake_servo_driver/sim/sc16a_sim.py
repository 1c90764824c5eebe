"""board_sim: the SC16A board and its servos on a pseudo-terminal (its own process).

Prints the slave device path alone on stdout line 1, then serves until SIGINT/SIGTERM
(exit 0). The behaviour is BoardModel's (sc16a_board); the pseudo-terminal loop is pty.PtyDevice,
which moves bytes between the pseudo-terminal and the model at the right moments, injects port
faults, and streams two optional files, each flushed per line so that its memory stays bounded however long it runs:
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
import signal
import threading
from typing import Sequence

from snake_servo_driver.sc16a import protocol
from snake_servo_driver.sim.pty import PtyDevice, serve
from snake_servo_driver.sim.sc16a_board import BoardModel, Faults, Move

ARRIVALS_HEADER = ('channel', 'position', 'speed', 'command_time_ns', 'arrival_time_ns', 'superseded')



class PtyBoard(PtyDevice):
    """The SC16A BoardModel on a pseudo-terminal, streaming its frames, moves, requests and arrivals."""

    arrivals_header = ARRIVALS_HEADER

    def _on_model_event(self, kind: str, item: object) -> None:
        """Stream the board's events out as they happen (the model keeps only recent ones)."""
        if kind == 'arrival':
            if self.arrivals is not None and isinstance(item, Move):
                self._write_arrival(item)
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

    def _write_arrival(self, move: Move) -> None:
        """One arrivals row: the move's command and, unless it was superseded first, its exact arrival."""
        arrivals = self.arrivals
        assert arrivals is not None
        arrival = '' if move.superseded else arrivals.epoch_ns(move.t_arrival)
        arrivals.write_row((move.channel, move.position, move.speed, arrivals.epoch_ns(move.t_command),
                        arrival, int(move.superseded)))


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


if __name__ == '__main__':
    main()
