"""Starting the snake graph's node processes for integration tests (one way, shared)."""

from __future__ import annotations

import shutil
import signal
from pathlib import Path
from typing import Mapping, Sequence

from snake_msgs_py.testing import NodeProcess, wait_until


def executable(name: str) -> str:
    """Path of one of the stack's console scripts (from the venv's bin on PATH)."""
    path = shutil.which(name)
    assert path, f'executable {name} not found on PATH; run the tests through scripts/test.sh'
    return path


class Graph:
    """The processes of one snake graph under a namespace; stops them all on exit."""

    def __init__(self, env: Mapping[str, str], namespace: str, workdir: Path,
                 prefix: Sequence[str] = ()) -> None:
        self.env = dict(env)
        self.namespace = namespace
        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.processes: dict[str, NodeProcess] = {}
        self._prefix = list(prefix)

    def start(self, name: str, *ros_params: str, prefix: Sequence[str] | None = None,
              extra_args: Sequence[str] = ()) -> NodeProcess:
        """Start executable ``name`` under the namespace with `-p` parameters ``ros_params``."""
        argv = [*(self._prefix if prefix is None else prefix), executable(name), *extra_args,
                '--ros-args', '-r', f'__ns:={self.namespace}']
        for param in ros_params:
            argv += ['-p', param]
        key = name if name not in self.processes else f'{name}_{len(self.processes)}'
        proc = NodeProcess(argv, self.env, name=key, workdir=self.workdir)
        self.processes[key] = proc
        return proc

    def start_board_sim(self, *args: str, prefix: Sequence[str] | None = None) -> str:
        """Start board_sim; the pseudo-terminal path it prints."""
        argv = [*(self._prefix if prefix is None else prefix), executable('board_sim'), *args]
        key = 'board_sim' if 'board_sim' not in self.processes else f'board_sim_{len(self.processes)}'
        proc = NodeProcess(argv, self.env, name=key, workdir=self.workdir)
        self.processes[key] = proc
        line = wait_until(lambda: proc.stdout().partition('\n')[0].strip()
                          if '\n' in proc.stdout() else (not proc.alive() and 'dead'),
                          30, 'board_sim to print its device path')
        assert line.startswith('/'), f'board_sim failed: {line!r} {proc.stderr()}'
        return line

    def stop(self, name: str, sig: int = signal.SIGINT) -> int:
        """Stop one process; its exit code."""
        return self.processes[name].stop(sig)

    def stop_all(self) -> dict[str, int]:
        """Stop every process, newest first; name -> exit code."""
        return {name: self.processes[name].stop() for name in reversed(list(self.processes))}

    def logs(self) -> str:
        """Every process's stderr, for assertion messages."""
        return '\n'.join(f'--- {n}\n{p.stderr()[-3000:]}' for n, p in self.processes.items())

    def __enter__(self) -> 'Graph':
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()
