"""The processes of one snake graph under a namespace: start, watch, stop in order (no rclpy).

The one way the stack's processes are started, by the bring-up and by the integration tests.
Each node is a console script of the stack run as its own process (snake_msgs_py.runtime.process),
its log in ``<workdir>/<name>.log``.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path
from typing import Iterable, Mapping, Sequence

from snake_msgs_py.runtime.process import NodeProcess, describe_exit, executable

from snake_bringup.errors import StartError

# Stop order of a graph: what commands first, the recorder last, so nothing is cut off and
# no node sees its peer vanish while it is still working (the driver before its board).
STOP_ORDER = ('drive_demo', 'gait_planner', 'kinematics', 'robot', 'servo_driver',
              'board_sim', 'dxl_sim', 'recorder')
STOP_TIMEOUT_S = 10.0    # per process, then SIGKILL (every node exits within 2 s on SIGINT)
SIM_LINK = 'board.pty'   # the simulator's symlink to its pseudo-terminal, in the work folder


def ros_args(namespace: str, params: Iterable[str]) -> list[str]:
    """``--ros-args -r __ns:=NS -p a:=b ...`` for a node under ``namespace``."""
    argv = ['--ros-args', '-r', f'__ns:={namespace}']
    for param in params:
        argv += ['-p', param]
    return argv


class Graph:
    """The processes of one snake graph; stops them all, in STOP_ORDER, on exit."""

    def __init__(self, env: Mapping[str, str], namespace: str, workdir: Path,
                 prefix: Sequence[str] = ()) -> None:
        self.env = dict(env)
        self.namespace = namespace
        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.processes: dict[str, NodeProcess] = {}
        self.exit_codes: dict[str, int] = {}
        self._prefix = list(prefix)
        self._expected_exits: set[str] = set()

    def _key(self, name: str) -> str:
        return name if name not in self.processes else f'{name}_{len(self.processes)}'

    def start(self, name: str, *ros_params: str, prefix: Sequence[str] | None = None,
              extra_args: Sequence[str] = (), key: str | None = None,
              ros_extra: Sequence[str] = ()) -> NodeProcess:
        """Start console script ``name`` under the namespace with ``-p`` parameters ``ros_params``
        (``ros_extra``: more ROS arguments, e.g. ``--params-file FILE``)."""
        argv = [*(self._prefix if prefix is None else prefix), executable(name), *extra_args,
                *ros_args(self.namespace, ros_params), *ros_extra]
        return self.spawn(key or self._key(name), argv)

    def spawn(self, key: str, argv: Sequence[str]) -> NodeProcess:
        """Start ``argv`` as process ``key`` (its log in the work folder)."""
        try:
            proc = NodeProcess(argv, self.env, name=key, workdir=self.workdir, log=True)
        except OSError as err:
            raise StartError(f'cannot start {key} ({argv[0]}): {err}') from err
        self.processes[key] = proc
        return proc

    def start_simulator(self, board: str, args: Sequence[str] = (), timeout_s: float = 30.0,
                        prefix: Sequence[str] | None = None) -> str:
        """Start board_sim (sc16a) or dxl_sim (dynamixel); the path of its pseudo-terminal.

        The simulator keeps a symlink to its pseudo-terminal in the work folder; the driver
        opens that path, which stays right if the simulator reopens its terminal.
        """
        name = 'dxl_sim' if board == 'dynamixel' else 'board_sim'
        key = self._key(name)
        link = self.workdir / (SIM_LINK if key == name else f'{key}.pty')
        argv = [*(self._prefix if prefix is None else prefix), executable(name),
                '--link', str(link), *args]
        proc = self.spawn(key, argv)
        deadline = time.monotonic() + timeout_s
        while not link.exists():
            if not proc.alive():
                raise StartError(f'{name} {describe_exit(proc.proc.wait())} before it opened'
                                 f' its pseudo-terminal: {" | ".join(proc.tail(5))}')
            if time.monotonic() > deadline:
                raise StartError(f'{name} opened no pseudo-terminal within {timeout_s:.0f} s')
            time.sleep(0.02)
        return str(link)

    def start_board_sim(self, *args: str, prefix: Sequence[str] | None = None) -> str:
        """Start board_sim with ``args``; the path of its pseudo-terminal."""
        return self.start_simulator('sc16a', args, prefix=prefix)

    def expect_exit(self, key: str) -> None:
        """Mark process ``key`` as one that ends by itself (drive_demo): not a failure."""
        self._expected_exits.add(key)

    def died(self) -> tuple[str, int] | None:
        """(name, exit code) of a process that ended on its own, if any, else None."""
        for key, proc in self.processes.items():
            code = proc.returncode
            if code is not None and key not in self._expected_exits:
                return key, code
        return None

    def stop(self, name: str, sig: int = signal.SIGINT, timeout_s: float = STOP_TIMEOUT_S) -> int:
        """Stop one process; its exit code (kept in exit_codes)."""
        code = self.processes[name].stop(sig, timeout_s)
        self.exit_codes[name] = code
        return code

    def stop_order(self) -> list[str]:
        """The processes in the order they are stopped (STOP_ORDER, others before the recorder)."""
        def rank(key: str) -> int:
            for i, name in enumerate(STOP_ORDER):
                if key == name or key.startswith(name + '_'):
                    return i
            return STOP_ORDER.index('recorder') - 1
        return sorted(self.processes, key=rank)

    def stop_all(self, sig: int = signal.SIGINT) -> dict[str, int]:
        """Stop every process in stop_order(); name -> exit code."""
        for key in self.stop_order():
            self.stop(key, sig)
        return dict(self.exit_codes)

    def logs(self, chars: int = 3000) -> str:
        """The end of every process's log, for messages."""
        return '\n'.join(f'--- {n}\n{p.stderr()[-chars:]}' for n, p in self.processes.items())

    def pids(self) -> dict[str, int]:
        """name -> process id."""
        return {key: proc.pid for key, proc in self.processes.items()}

    def __enter__(self) -> 'Graph':
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()

