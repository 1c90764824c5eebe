"""Child processes of the stack: where an executable is, and one node process with its output.

Used by the bring-up (snake_bringup) and by the tests, so the graph is started one way.
A child runs in its own session (a terminal's Ctrl-C reaches only its parent, which stops
the children in order) with SIGINT and SIGTERM at their defaults whatever its parent
inherited (a script's background job starts with SIGINT ignored), and it is sent SIGTERM
if its parent dies (Linux ``PR_SET_PDEATHSIG``), so a killed bring-up leaves no node behind.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import IO, Mapping, Sequence

from snake_msgs_py.errors import ConfigurationError

_PR_SET_PDEATHSIG = 1   # <linux/prctl.h>

# Console script -> its ROS package (for ros2 run's lib/<package>/ layout of a colcon install).
PACKAGE_OF = {
    'recorder': 'snake_msgs_py', 'snake_bag': 'snake_msgs_py', 'snake_container': 'snake_msgs_py',
    'gait_planner': 'snake_gait', 'drive_demo': 'snake_gait', 'kinematics': 'snake_kinematics',
    'servo_driver': 'snake_servo_driver', 'board_sim': 'snake_servo_driver',
    'dxl_sim': 'snake_servo_driver', 'snake_bringup': 'snake_bringup',
}


def executable(name: str) -> str:
    """Path of one of the stack's console scripts: beside this Python (a venv), on PATH, or in
    ``lib/<package>/`` of a colcon install (ConfigurationError naming where it looked)."""
    here = Path(sys.executable).parent / name
    if here.is_file():
        return str(here)
    found = shutil.which(name)
    if found:
        return found
    package = PACKAGE_OF.get(name)
    if package is not None:
        try:
            from ament_index_python.packages import PackageNotFoundError, get_package_prefix
            try:
                candidate = Path(get_package_prefix(package)) / 'lib' / package / name
            except PackageNotFoundError:
                candidate = None
            if candidate is not None and candidate.is_file():
                return str(candidate)
        except ImportError:
            pass
    raise ConfigurationError(f'executable {name!r} not found beside {sys.executable}, on PATH'
                             ' or in lib/<package>/ of a sourced install')


def _child_setup() -> None:
    """In the child before exec: default signal handling, and SIGTERM when the parent dies."""
    signal.pthread_sigmask(signal.SIG_SETMASK, [])
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):
        pass   # not Linux: the parent's own stop is then the only one


class NodeProcess:
    """One executable of the stack run as its own process, its output captured to files.

    With ``log`` the child's stdout and stderr both go to ``<workdir>/<name>.log`` (a node's
    log); otherwise stdout to ``<name>.out`` and stderr to ``<name>.err``. With
    ``stdout_file`` only stdout goes to ``<name>.out`` (a program that prints a result there).
    """

    def __init__(self, argv: Sequence[str], env: Mapping[str, str], name: str | None = None,
                 workdir: str | os.PathLike[str] | None = None, log: bool = False) -> None:
        self.name = name or Path(argv[0]).name
        self.argv = list(argv)
        self._dir = Path(workdir or tempfile.mkdtemp(prefix=f'{self.name}-'))
        self._dir.mkdir(parents=True, exist_ok=True)
        self.stdout_path = self._dir / f'{self.name}.out'
        self.stderr_path = self._dir / (f'{self.name}.log' if log else f'{self.name}.err')
        self._err: IO[bytes] = open(self.stderr_path, 'wb')
        self._out: IO[bytes] = open(self.stdout_path, 'wb') if not log else self._err
        if log:
            self.stdout_path = self.stderr_path
        self.proc = subprocess.Popen(self.argv, env=dict(env), stdout=self._out,
                                     stderr=self._err, stdin=subprocess.DEVNULL,
                                     start_new_session=True, preexec_fn=_child_setup)

    @property
    def pid(self) -> int:
        """The child's process id."""
        return self.proc.pid

    def stdout(self) -> str:
        """Everything the process printed on stdout so far."""
        return self.stdout_path.read_text(errors='replace')

    def stderr(self) -> str:
        """Everything the process printed on stderr so far (its log)."""
        return self.stderr_path.read_text(errors='replace')

    def tail(self, lines: int) -> list[str]:
        """The last ``lines`` lines of its log (stderr)."""
        with open(self.stderr_path, 'rb') as f:
            f.seek(max(0, f.seek(0, os.SEEK_END) - 16384))
            return f.read().decode(errors='replace').splitlines()[-lines:]

    def alive(self) -> bool:
        """True while the process runs."""
        return self.proc.poll() is None

    @property
    def returncode(self) -> int | None:
        """Its exit code once it has ended (negative: the signal that ended it), else None."""
        return self.proc.poll()

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 10.0) -> int:
        """Send ``sig``, wait up to timeout_s (then SIGKILL the group); the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(self.proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.proc.wait()
        self.close()
        return self.proc.returncode

    def close(self) -> None:
        """Close the output files (the process is not touched)."""
        self._out.close()
        self._err.close()

    def __enter__(self) -> 'NodeProcess':
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def describe_exit(code: int) -> str:
    """'exited with code 3' or 'was killed by signal 9 (SIGKILL)' for a Popen return code."""
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = 'unknown'
        return f'was killed by signal {-code} ({name})'
    return f'exited with code {code}'
