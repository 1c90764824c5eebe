"""scripts/run.sh ends truthfully: a group SIGINT however it was started, a slow first use,
a node that dies, a disk that fills.

run.sh is started the way a terminal starts it (SIGINT at its default) and the way a script
starts a background job (SIGINT ignored: a shell could not trap it then); in both, SIGINT to
its process group must stop the graph in order and exit 130, with no ERROR in any node log.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path
from typing import Callable

import pytest
from diagnostic_msgs.msg import DiagnosticArray

from bag_contents import NS, recorded, topic_counts_rosbags
from graph import child_pid, children
from snake_msgs_py import contract, qos
from snake_msgs_py.testing import GraphProbe, executable, isolated_env, wait_until

RUN_DEADLINE_S = 240.0   # start-up and a cycle or two on a loaded machine
LOG_LINE = re.compile(r'^\[(DEBUG|INFO|WARN|ERROR|FATAL)\] \[(\d+\.\d+)\] \[([^\]]+)\]: (.*)$')


class RunSh:
    """scripts/run.sh as its own process group, SIGINT at its default or ignored."""

    def __init__(self, repo: Path, args: list[str], env: dict[str, str], workdir: Path,
                 sigint: Callable[..., object] | int = signal.SIG_DFL) -> None:
        self.out_path = workdir / 'run.out'
        self.err_path = workdir / 'run.err'
        self._out = open(self.out_path, 'wb')
        self._err = open(self.err_path, 'wb')

        def child() -> None:
            signal.signal(signal.SIGINT, sigint)

        self.proc = subprocess.Popen(['bash', str(repo / 'scripts' / 'run.sh'), *args], env=env,
                                     stdout=self._out, stderr=self._err, stdin=subprocess.DEVNULL,
                                     start_new_session=True, preexec_fn=child)

    def text(self) -> str:
        """stdout and stderr so far."""
        return self.out_path.read_text(errors='replace') + self.err_path.read_text(errors='replace')

    def alive(self) -> bool:
        return self.proc.poll() is None

    def wait(self, timeout_s: float) -> int:
        try:
            return self.proc.wait(timeout_s)
        finally:
            self.close()

    def close(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        self._out.close()
        self._err.close()

    def log_dir(self) -> Path:
        """The run's node log folder (its 'Logs:' line)."""
        found = re.findall(r'^Logs: (.+)$', self.text(), re.M)
        assert found, self.text()
        return Path(found[-1].strip())


def log_lines(folder: Path) -> list[tuple[str, str, float, str]]:
    """(file, level, time s, text) of every ROS log line in the run's node logs."""
    out = []
    for path in sorted(folder.glob('*.log')):
        for line in path.read_text(errors='replace').splitlines():
            m = LOG_LINE.match(line)
            if m:
                out.append((path.name, m.group(1), float(m.group(2)), m.group(4)))
    return out


def no_process_left(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.mark.parametrize('mode', ['--cycles 0', '--drive'])
@pytest.mark.parametrize('sigint', ['default', 'ignored'])
def test_group_sigint_stops_the_run_truthfully(mode, sigint, tmp_path, repo):
    env = isolated_env()
    bag = tmp_path / 'bag'
    run = RunSh(repo, [*mode.split(), '--bag', str(bag), '--no-report'], env, tmp_path,
                signal.SIG_DFL if sigint == 'default' else signal.SIG_IGN)
    try:
        with GraphProbe(env) as probe:
            reports = probe.collect(DiagnosticArray, contract.DIAGNOSTICS, qos.DIAGNOSTICS)
            # Interrupt once the recorder has what the mode produces: rows of the gait, or
            # (driven, nobody drives) measured states.
            topic = f'{NS}/{contract.JOINT_TARGETS if mode == "--cycles 0" else contract.JOINT_STATES}'
            wait_until(lambda: recorded(reports, topic) >= 2 or not run.alive(), RUN_DEADLINE_S,
                       f'the recorder to record {topic}')
        assert run.alive(), run.text()
        interrupted_at = time.time()
        os.killpg(run.proc.pid, signal.SIGINT)   # Ctrl-C, or a script stopping its job
        code = run.wait(120)
    finally:
        run.close()
    text = run.text()
    assert code == 130, text
    assert 'Interrupted: the graph is stopped and the bag finalised.' in text
    assert no_process_left(run.proc.pid), 'a process of the run is still alive'
    counts = topic_counts_rosbags(bag)
    assert counts[topic][1] >= 2, counts
    info = subprocess.run([executable('snake_bag'), 'info', str(bag)], env=env,
                          capture_output=True, text=True, timeout=120)
    assert info.returncode == 0, info.stderr
    lines = log_lines(run.log_dir())
    assert lines, f'no node log lines in {run.log_dir()}'
    errors = [ln for ln in lines if ln[1] in ('ERROR', 'FATAL')]
    assert not errors, errors
    # A normal shutdown warns of nothing (start-up warnings, e.g. no cmd_vel yet, are earlier).
    late_warnings = [ln for ln in lines if ln[1] == 'WARN' and ln[2] >= interrupted_at]
    assert not late_warnings, late_warnings


def test_a_slow_first_use_still_completes(tmp_path, repo):
    # The set-up takes longer than the whole run's time limit (60 s + 15 s a cycle), as a
    # first use whose pip takes minutes does: the limit must count from the gait's start.
    env = dict(isolated_env(), SNAKE_SETUP_DELAY_S='80')
    bag = tmp_path / 'bag'
    run = RunSh(repo, ['--cycles', '1', '--bag', str(bag), '--no-report'], env, tmp_path)
    code = run.wait(RUN_DEADLINE_S + 80)
    text = run.text()
    assert 'delayed 80 s on purpose' in text
    assert code == 0, text
    assert 'Run complete: 1 cycles, 7 rows' in text


@pytest.mark.parametrize('layout, process, name', [
    ((), 'snake_container', 'robot'),                    # the default: the robot side in one process
    (('--separate',), 'servo_driver', 'servo_driver'),   # a process per node
], ids=['one-robot-process', 'separate'])
def test_a_node_that_dies_is_named_with_its_code_and_log(tmp_path, repo, layout, process, name):
    env = isolated_env()
    bag = tmp_path / 'bag'
    run = RunSh(repo, ['--cycles', '0', '--bag', str(bag), '--no-report', *layout], env, tmp_path)
    try:
        with GraphProbe(env) as probe:
            reports = probe.collect(DiagnosticArray, contract.DIAGNOSTICS, qos.DIAGNOSTICS)
            wait_until(lambda: recorded(reports, f'{NS}/{contract.JOINT_TARGETS}') >= 1
                       or not run.alive(), RUN_DEADLINE_S, 'the gait to start')
            assert run.alive(), run.text()
            pid = child_pid(run.proc.pid, process)
            assert pid is not None, children(run.proc.pid)
            os.kill(pid, signal.SIGKILL)
            code = run.wait(120)
    finally:
        run.close()
    text = run.text()
    assert code == 1, text
    assert f'the run did not complete: {name} was killed by signal 9 (SIGKILL)' in text
    assert 'last lines of' in text and f'{name}.log' in text
    # The rest was stopped in order, so the recorder finished its bag.
    assert 'Recovered bag' not in text
    assert topic_counts_rosbags(bag)[f'{NS}/{contract.JOINT_TARGETS}'][1] >= 1



@pytest.fixture
def small_disk(tmp_path):
    """A 512 KiB tmpfs (root only: skipped with the reason elsewhere)."""
    mount = tmp_path / 'small_disk'
    mount.mkdir()
    proc = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=512k', 'tmpfs', str(mount)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f'cannot mount a small tmpfs here ({proc.stderr.strip() or "not root"});'
                    ' the disk-full bring-up test needs it')
    try:
        yield mount
    finally:
        subprocess.run(['umount', '-l', str(mount)], capture_output=True)


def test_a_full_disk_leaves_a_readable_bag_and_no_empty_file(small_disk, tmp_path, repo):
    elsewhere = tmp_path / 'elsewhere'
    elsewhere.mkdir()
    # The recovered copy may go to the home or the temporary folder: this test's own.
    env = dict(isolated_env(), TMPDIR=str(elsewhere), HOME=str(elsewhere))
    bag = small_disk / 'bag'
    run = RunSh(repo, ['--cycles', '0', '--bag', str(bag), '--no-report'], env, tmp_path)
    code = run.wait(RUN_DEADLINE_S)   # the recorder stops when the disk fills
    text = run.text()
    assert code == 1, text
    assert 'the run did not complete: recorder' in text
    mcaps = [p for root in (small_disk, elsewhere) for p in root.rglob('*.mcap')]
    assert all(p.stat().st_size > 0 for p in mcaps), [(p, p.stat().st_size) for p in mcaps]
    # Either the recorder finished its bag in time (it stops with the bag finalised once free
    # space falls below its reserve, at once on a disk this small), or the bring-up recovered
    # it where there was room; the bag named last is readable by an independent reader.
    named = Path(re.findall(r'^Bag:  (.+)$', text, re.M)[-1].strip())
    counts = topic_counts_rosbags(named)
    assert counts, f'{named} lists no topic'
    if named.parent != small_disk:
        assert named.parent == elsewhere and 'No room beside the bag' in text
