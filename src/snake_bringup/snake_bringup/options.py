"""The bring-up's command line: what to run, and every check on it before anything starts (no rclpy)."""

from __future__ import annotations

import argparse
import shlex
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from snake_bringup.errors import OptionError

BOARDS = ('sc16a', 'dynamixel')
DEFAULT_BAUD = {'sc16a': 9600, 'dynamixel': 57600}
SIMULATOR = {'sc16a': 'board_sim', 'dynamixel': 'dxl_sim'}
EXECUTORS = ('python', 'events')
# How the nodes are grouped: robot = servo_driver, kinematics and gait_planner in one process
# (the recorder beside it, so the bag's disk and compression work never delays the control
# loop and a crash of the robot process leaves the recorder to finish the bag); one = the
# recorder in it too; separate = a process per node.
PROCESS_LAYOUTS = ('robot', 'one', 'separate')
MAX_SIM_ARGS_CHARS = 1000   # a simulator's fault options are a few words

DESCRIPTION = """\
Bring up the whole snake graph under one namespace, run the gait, record a bag.

Without --port the board simulator (board_sim, or dxl_sim with --board dynamixel) is started
on a pseudo-terminal; with --port the servo driver opens that serial device (a real SC16A
board, or a U2D2 on a Dynamixel bus). Ctrl-C (or SIGINT/SIGTERM to this process) stops the
nodes in order (planner, kinematics, driver, simulator, recorder last), finalises the bag
and exits 130. A node that dies is named with its exit code and last log lines, and the bag
is recovered if the recorder could not finish it (exit 1)."""


@dataclass(frozen=True)
class RunOptions:
    """One run of the graph, as the command line asked for it."""

    cycles: int = 3                 # gait cycles (0: until Ctrl-C)
    bag: Path = Path('bags/snake')  # bag directory to write (must not exist)
    log_dir: Path = Path('log/run')
    board: str = 'sc16a'
    port: str = ''                  # '' = start the simulator
    baud: int = 9600
    namespace: str = '/snake'
    report: bool = True
    drive: bool = False             # the planner takes cmd_vel
    demo: bool = False              # drive_demo drives (implies drive)
    demo_cycles: int = 3            # with demo: cycles per segment
    arrivals: Path | None = None    # the simulator's arrival truth file
    processes: str = 'robot'         # PROCESS_LAYOUTS: how the nodes are grouped into processes
    attach: bool = False            # watch a graph started by someone else (ros2 launch)
    record: bool = True             # attached: the graph has a recorder (readiness from it)
    executor: str = ''              # '' = each node's own default (a container: events)
    sim_args: tuple[str, ...] = field(default_factory=tuple)

    @property
    def simulated(self) -> bool:
        """True when the bring-up starts the board simulator."""
        return not self.port

    @property
    def open_ended(self) -> bool:
        """True when the run lasts until Ctrl-C (no cycle count, or driven without one)."""
        return self.cycles == 0 and not self.demo


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='run.sh', description=DESCRIPTION,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--cycles', help='gait cycles to run (default 3; 0 = until Ctrl-C)')
    p.add_argument('--bag', help='bag directory to write (default <bag-root>/snake_<date>_<time>;'
                                 ' must not exist)')
    p.add_argument('--board', default='sc16a', help='sc16a (default: the paper\'s Cytron SC16A)'
                   ' or dynamixel (ROBOTIS X series, Protocol 2.0, IDs 1-4)')
    p.add_argument('--port', default='', help='serial device of a real board, e.g. a U2D2\'s'
                   ' /dev/ttyUSB0 (default: start the simulator, board_sim or dxl_sim)')
    p.add_argument('--baud', help='serial baud rate (default 9600 for sc16a, 57600 for dynamixel)')
    p.add_argument('--ns', default='/snake', help='ROS namespace of the graph (default /snake)')
    p.add_argument('--no-report', action='store_true', help='do not write the bag report at the end')
    p.add_argument('--drive', action='store_true', help='the planner takes cmd_vel'
                   ' (control:=cmd_vel); records until Ctrl-C, or until --cycles N driven cycles')
    p.add_argument('--demo', action='store_true', help='with --drive: drive_demo publishes a'
                   ' scripted drive (straight, left, right, stop; --cycles N per segment,'
                   ' default 3); the run ends with it')
    p.add_argument('--arrivals', help='the simulator writes each servo move\'s exact arrival'
                   ' here (CSV, epoch ns)')
    p.add_argument('--attach', action='store_true', help='start no process: wait until the'
                   ' graph under --ns (started by e.g. ros2 launch) is ready, start the gait,'
                   ' exit 0 when the planner says it is done (its own cycles parameter counts;'
                   ' 1 if it fails, 130 on Ctrl-C)')
    p.add_argument('--no-record', action='store_true', help='with --attach: the graph has no'
                   ' recorder; it is ready when the servo driver reports OK')
    p.add_argument('--separate', action='store_true', help='one process per node, for'
                   ' debugging (default: servo_driver, kinematics and gait_planner in one'
                   ' process on the events executor, the recorder beside it)')
    p.add_argument('--one-process', action='store_true', help='the recorder in that one'
                   ' process too (snake_container)')
    p.add_argument('--executor', default='', help='python or events: every node\'s executor'
                   ' parameter (default: events in the robot process, each node\'s own when'
                   ' separate)')
    p.add_argument('--sim-args', default='', help='options for the simulator, in one quoted'
                   ' string, e.g. --sim-args "--silent 2" (see board_sim --help, dxl_sim --help)')
    p.add_argument('--bag-root', default='bags', help='where the default bag goes (default ./bags)')
    p.add_argument('--log-root', default='log', help='where the run\'s log folder goes'
                   ' (default ./log)')
    return p


def _whole(text: str | None, what: str, default: int, minimum: int) -> int:
    if text is None:
        return default
    if len(text) > 12 or not text.isdigit() or int(text) < minimum:
        raise OptionError(f'{what} wants a whole number >= {minimum}, got {text[:40]!r}')
    return int(text)


def _namespace(ns: str) -> str:
    if len(ns) > 200:
        raise OptionError(f'--ns is {len(ns)} characters long; expected a ROS namespace such as /snake')
    ns = '/' + ns.strip('/')
    parts = ns.strip('/').split('/') if ns != '/' else []
    for part in parts:
        if not part or not (part[0].isalpha() or part[0] == '_') or \
                not all(c.isalnum() or c == '_' for c in part):
            raise OptionError(f'--ns {ns!r} is not a valid ROS namespace (letters, digits and _'
                              ' between slashes, each part not starting with a digit)')
    return ns


def parse(argv: Sequence[str], now: float | None = None) -> RunOptions:
    """The options of one run (OptionError naming the bad option and what it wants)."""
    parser = _parser()
    argv = list(argv)
    # '--sim-args --mute' means the simulator's --mute (argparse would take it for an option).
    for i, word in enumerate(argv[:-1]):
        if word == '--sim-args':
            argv[i:i + 2] = [f'--sim-args={argv[i + 1]}']
            break
    args = parser.parse_args(argv)
    stamp = time.strftime('%Y%m%d_%H%M%S', time.localtime(now))
    cycles_given = args.cycles is not None
    cycles = _whole(args.cycles, '--cycles', 3, 0)
    drive = args.drive or args.demo
    demo_cycles = cycles
    if args.demo and demo_cycles == 0:
        raise OptionError('--demo drives --cycles N cycles per segment; N must be at least 1')
    # Driven by cmd_vel, a run lasts as long as the driver wants unless --cycles caps it.
    if args.demo or (drive and not cycles_given):
        cycles = 0
    if args.board not in BOARDS:
        raise OptionError(f'--board wants sc16a or dynamixel, got {args.board[:40]!r}')
    baud = _whole(args.baud, '--baud', DEFAULT_BAUD[args.board], 1)
    if args.executor and args.executor not in EXECUTORS:
        raise OptionError(f'--executor wants python or events, got {args.executor[:40]!r}')
    if args.separate and args.one_process:
        raise OptionError('--separate and --one-process contradict each other: choose one')
    processes = 'separate' if args.separate else 'one' if args.one_process else 'robot'
    executor = args.executor
    if args.port and args.arrivals:
        raise OptionError('--arrivals is the simulator\'s ground truth; a real board (--port) has none')
    if args.port and args.sim_args:
        raise OptionError('--sim-args are the simulator\'s options; a real board (--port) has none')
    if args.attach and (args.demo or args.arrivals or args.sim_args or args.one_process
                        or args.separate):
        raise OptionError('--attach starts no process: --demo, --arrivals, --sim-args,'
                          ' --separate and --one-process belong to the graph\'s own start')
    if args.no_record and not args.attach:
        raise OptionError('--no-record goes with --attach: a run started here always records')
    if args.port and not Path(args.port).exists():
        raise OptionError(f'serial device {args.port!r} does not exist (check the cable, or omit'
                          ' --port to simulate)')
    if len(args.sim_args) > MAX_SIM_ARGS_CHARS:
        raise OptionError(f'--sim-args is {len(args.sim_args)} characters long; expected at most'
                          f' {MAX_SIM_ARGS_CHARS}')
    try:
        sim_args = tuple(shlex.split(args.sim_args))
    except ValueError as err:
        raise OptionError(f'--sim-args cannot be split into words: {err}') from err
    bag = Path(args.bag) if args.bag else Path(args.bag_root) / f'snake_{stamp}'
    bag = bag.absolute()
    if bag.exists():
        raise OptionError(f'bag {str(bag)!r} already exists; choose another --bag (bags are'
                          ' never overwritten)')
    arrivals = Path(args.arrivals).absolute() if args.arrivals else None
    log_dir = (Path(args.log_root) / f'run_{stamp}').absolute()
    n = 2
    while log_dir.exists():   # two runs within one second
        log_dir = (Path(args.log_root) / f'run_{stamp}_{n}').absolute()
        n += 1
    return RunOptions(cycles=cycles, bag=bag, log_dir=log_dir,
                      board=args.board, port=args.port, baud=baud, namespace=_namespace(args.ns),
                      report=not args.no_report, drive=drive, demo=args.demo,
                      demo_cycles=demo_cycles, arrivals=arrivals, processes=processes,
                      attach=args.attach, record=not args.no_record,
                      executor=executor, sim_args=sim_args)
