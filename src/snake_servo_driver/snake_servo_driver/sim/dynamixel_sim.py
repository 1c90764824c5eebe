"""dxl_sim: a Dynamixel Protocol 2.0 bus of X-series servos on a pseudo-terminal (its own process).

Prints the slave device path alone on stdout line 1, then serves until SIGINT/SIGTERM
(exit 0). The behaviour is DxlBus's (dynamixel_bus, dynamixel_servo, dynamixel_profile); the
pseudo-terminal loop is pty.PtyDevice. Optional files, flushed per line: a JSON-lines event log of the
bytes both ways, and an arrivals CSV, the ground truth of when each servo reached its Goal
Position (DXL_ARRIVALS_HEADER; times in CLOCK_REALTIME ns since the epoch, as bag timestamps).

Faults (by ID, armed at start or after --fault-after seconds): --silent ID never answers,
--bad-crc ID answers with a wrong CRC, --hw-error ID:BITS sets Hardware Error Status (bits as
a number or names: input_voltage, overheating, motor_encoder, electrical_shock, overload),
which sets the alert bit and, for the Shutdown bits, turns torque off until Reboot.
Signals: SIGUSR1 drops the port (closes the pseudo-terminal, removes --link) for --down-s
seconds, then opens a new one; SIGUSR2 toggles the faults (a hardware error is injected
again each time they come on; each switch is a 'faults' event in the log).
"""

from __future__ import annotations

import argparse
import signal
import threading
import time
from typing import Callable, Sequence, TextIO

from snake_servo_driver.dynamixel import table as tbl
from snake_servo_driver.errors import DxlError
from snake_servo_driver.sim.dynamixel_bus import BOOT_S, DxlBus, DxlFaults
from snake_servo_driver.sim.dynamixel_servo import DxlMove
from snake_servo_driver.sim.pty import PtyDevice, serve

DXL_ARRIVALS_HEADER = ('id', 'goal_position', 'start_position', 'time_based', 'profile_velocity',
                       'profile_acceleration', 'command_time_ns', 'arrival_time_ns', 'superseded')
_HW_NAMES = {name.removesuffix(' error').replace(' ', '_'): bit for bit, name in tbl.HW_ERROR_BITS.items()}
_MAX_IDS_TEXT = 1000


class PtyDxlBus(PtyDevice):
    """A DxlBus served on a pseudo-terminal; fault switching safe from signal handlers."""

    arrivals_header = DXL_ARRIVALS_HEADER

    def __init__(self, bus: DxlBus, link: str | None = None, events: TextIO | None = None,
                 clock: Callable[[], float] = time.monotonic, arrivals: TextIO | None = None,
                 faults: DxlFaults | None = None, hw_errors: dict[int, int] | None = None) -> None:
        self.bus = bus
        self.armed_faults = faults if faults is not None else DxlFaults()
        self.hw_errors = dict(hw_errors or {})
        self.faults_on = False
        super().__init__(bus, link=link, events=events, clock=clock, arrivals=arrivals)

    def set_faults(self, on: bool) -> None:
        """Switch the configured faults on (hardware errors injected now) or off."""
        with self.lock:
            self.faults_on = on
            self.bus.faults.silent = set(self.armed_faults.silent) if on else set()
            self.bus.faults.bad_crc = set(self.armed_faults.bad_crc) if on else set()
            if on:
                t = self.clock()
                for dxl_id, bits in self.hw_errors.items():
                    self.bus.servo(dxl_id).inject_hardware_error(bits, t)
            self._log({'kind': 'faults', 'on': on})

    def _on_model_event(self, kind: str, item: object) -> None:
        if kind == 'arrival' and isinstance(item, DxlMove) and self.arrivals is not None:
            a = self.arrivals
            a.write_row((item.dxl_id, item.goal_position, round(item.start_position), int(item.time_based),
                         item.profile_velocity, item.profile_acceleration, a.epoch_ns(item.t_command),
                         '' if item.superseded else a.epoch_ns(item.t_arrival), int(item.superseded)))
        elif kind == 'status' and isinstance(item, tuple):
            t, dxl_id, error = item
            self._log({'kind': 'status', 't': t, 'id': dxl_id, 'error': error})


def parse_ids(text: str) -> list[int]:
    """Servo IDs from '1-4', '1,3,5' or a mix ('1-3,7')."""
    if len(text) > _MAX_IDS_TEXT:
        raise DxlError(f'ID list of {len(text)} characters is longer than {_MAX_IDS_TEXT}')
    ids: list[int] = []
    for part in text.split(','):
        lo, sep, hi = part.strip().partition('-')
        try:
            first, last = int(lo), int(hi) if sep else int(lo)
        except ValueError as err:
            raise DxlError(f'bad servo ID {part!r} in {text!r}: expected N or N-M') from err
        if not 0 <= first <= last <= tbl.MAX_ID:
            raise DxlError(f'servo IDs {part!r} must be within 0–{tbl.MAX_ID}, low to high')
        ids.extend(range(first, last + 1))
    if len(set(ids)) != len(ids):
        raise DxlError(f'servo IDs {text!r} repeat an ID')
    return ids


def parse_hw_error(text: str) -> tuple[int, int]:
    """(ID, Hardware Error Status bits) from 'ID:BITS', BITS a number or names joined by '+' or '|'."""
    dxl_id, sep, bits_text = text.partition(':')
    try:
        ident = int(dxl_id)
        bits = 0
        for name in bits_text.replace('|', '+').split('+'):
            name = name.strip().lower()
            bits |= _HW_NAMES[name] if name in _HW_NAMES else int(name, 0)
    except (ValueError, KeyError) as err:
        raise DxlError(f'bad --hw-error {text!r}: expected ID:BITS, BITS a number or '
                       + '+'.join(_HW_NAMES)) from err
    if not sep or not 0 < bits <= 0xFF:
        raise DxlError(f'bad --hw-error {text!r}: expected ID:BITS with BITS within 1–255')
    return ident, bits


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='dxl_sim', description=(__doc__ or '').split('\n')[0])
    p.add_argument('--ids', default='1-4', help='servo IDs on the bus, e.g. 1-4 or 1,2,5 (default 1-4)')
    p.add_argument('--baud', type=int, default=tbl.DEFAULT_BAUD,
                   help='bus rate in bps, an X-series rate (default 57600, the factory setting)')
    p.add_argument('--model', default=tbl.XL430_W250.name, choices=sorted(tbl.MODELS),
                   help='servo model of every ID (default XL430-W250)')
    p.add_argument('--return-delay', type=int, help='Return Delay Time(9) of every servo, 2 µs units '
                   '(default the factory 250 = 500 µs)')
    p.add_argument('--initial-position', type=int, default=tbl.POSITION_CENTER,
                   help='initial Present Position in pulses (default 2048 = 0 rad)')
    p.add_argument('--boot-s', type=float, default=BOOT_S, help='seconds a servo is deaf after Reboot')
    p.add_argument('--link', help='keep a symlink at this path to the current pseudo-terminal')
    p.add_argument('--events', help='write a JSON-lines event log here')
    p.add_argument('--arrivals', metavar='FILE',
                   help='write one CSV line per Goal Position when it is reached or superseded: '
                        + ','.join(DXL_ARRIVALS_HEADER) + ' (times CLOCK_REALTIME ns since the epoch)')
    p.add_argument('--silent', type=int, action='append', default=[], metavar='ID',
                   help='fault: this ID never answers (repeatable)')
    p.add_argument('--bad-crc', type=int, action='append', default=[], metavar='ID',
                   help='fault: status packets from this ID carry a wrong CRC (repeatable)')
    p.add_argument('--hw-error', action='append', default=[], metavar='ID:BITS',
                   help='fault: set Hardware Error Status bits on ID, e.g. 3:overload or 2:0x04 (repeatable)')
    p.add_argument('--fault-after', type=float, help='arm the faults only after this many seconds')
    p.add_argument('--drop-after', type=float, help='fault: close the port after this many seconds')
    p.add_argument('--down-s', type=float, default=1.0, help='seconds a dropped port stays away')
    p.add_argument('--exit-after', type=float, help='exit (code 0) after this many seconds')
    return p


def main(args: Sequence[str] | None = None) -> None:
    """Console entry point: dxl_sim [--ids 1-4] [--baud 57600] [options]."""
    parser = _parser()
    opts = parser.parse_args(args)
    try:
        ids = parse_ids(opts.ids)
        hw_errors = dict(parse_hw_error(h) for h in opts.hw_error)
        tbl.baud_code(opts.baud)
    except DxlError as err:
        parser.error(str(err))
    for name in ('silent', 'bad_crc'):
        for dxl_id in getattr(opts, name):
            if dxl_id not in ids:
                parser.error(f'--{name.replace("_", "-")} {dxl_id} is not one of --ids {opts.ids}')
    if any(i not in ids for i in hw_errors):
        parser.error(f'--hw-error IDs {sorted(hw_errors)} must be among --ids {opts.ids}')
    if opts.return_delay is not None and not 0 <= opts.return_delay <= tbl.RETURN_DELAY_TIME.maximum:
        parser.error(f'--return-delay must be within 0–254, got {opts.return_delay}')
    bus = DxlBus(ids, opts.baud, tbl.model(opts.model), boot_s=opts.boot_s, position=opts.initial_position)
    if opts.return_delay is not None:
        for s in bus.servos:
            s.table[tbl.RETURN_DELAY_TIME.address] = opts.return_delay
    events = open(opts.events, 'w') if opts.events else None
    arrivals = open(opts.arrivals, 'w', newline='') if opts.arrivals else None
    board = PtyDxlBus(bus, link=opts.link, events=events, arrivals=arrivals,
                      faults=DxlFaults(set(opts.silent), set(opts.bad_crc)), hw_errors=hw_errors)
    # Handlers first: a client may signal us as soon as it has read the path.
    signal.signal(signal.SIGINT, lambda *_: board.stop())
    signal.signal(signal.SIGTERM, lambda *_: board.stop())
    signal.signal(signal.SIGUSR1, lambda *_: board.request_drop(opts.down_s))
    # The toggle runs in a thread: set_faults takes the lock the loop may hold.
    signal.signal(signal.SIGUSR2, lambda *_: threading.Thread(
        target=board.set_faults, args=(not board.faults_on,), daemon=True).start())
    has_faults = bool(opts.silent or opts.bad_crc or hw_errors)
    if has_faults and opts.fault_after is None:
        board.set_faults(True)
    print(board.path, flush=True)

    timers = []
    if has_faults and opts.fault_after is not None:
        timers.append(threading.Timer(opts.fault_after, board.set_faults, (True,)))
    serve(board, opts.down_s, opts.drop_after, opts.exit_after, (events, arrivals), timers)


if __name__ == '__main__':
    main()
