"""Fixtures of snake_servo_driver's tests: a board simulator on a real pseudo-terminal."""

import threading

import pytest

from snake_msgs_py.testing import GraphProbe
from snake_servo_driver.sim.sc16a_board import BoardModel
from snake_servo_driver.sim.sc16a_sim import PtyBoard


class RunningBoard:
    """A PtyBoard served by a thread; ``with board.lock`` to read its model."""

    def __init__(self, baud: int = 9600, link: str | None = None, **model_kw) -> None:
        self.board = PtyBoard(BoardModel(baud=baud, **model_kw), link=link)
        self.thread = threading.Thread(target=self.board.run, daemon=True)
        self.thread.start()

    @property
    def path(self) -> str:
        return self.board.path

    @property
    def model(self) -> BoardModel:
        return self.board.model

    @property
    def lock(self):
        return self.board.lock

    def stop(self) -> None:
        self.board.stop()
        self.thread.join(5)
        self.board.close()


@pytest.fixture
def make_board():
    boards = []

    def make(**kw) -> RunningBoard:
        b = RunningBoard(**kw)
        boards.append(b)
        return b
    yield make
    for b in boards:
        b.stop()


class RosProbe(GraphProbe):
    """A test-side rclpy node spun in a thread, on the isolated graph of ``env``."""

    def __init__(self, env: dict) -> None:
        super().__init__(env, 'servo_test_probe')
        self.__enter__()


@pytest.fixture
def ros_probe(monkeypatch):
    """(env for node processes, RosProbe) sharing one isolated ROS domain."""
    from snake_msgs_py.testing import isolated_env
    env = isolated_env()
    monkeypatch.setenv('ROS_DOMAIN_ID', env['ROS_DOMAIN_ID'])
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.delenv('ROS_LOCALHOST_ONLY', raising=False)
    probe = RosProbe(env)
    yield env, probe
    probe.close()


class Processes:
    """Starts board_sim and servo_driver processes; stops whatever is left at teardown."""

    def __init__(self) -> None:
        self.procs = []

    def board_sim(self, env: dict, *args: str, exe_name: str = 'board_sim'):
        """A board_sim (or ``exe_name``: dxl_sim) process and its pseudo-terminal path (first stdout line)."""
        import shutil
        from snake_msgs_py.testing import NodeProcess, wait_until
        exe = shutil.which(exe_name)
        assert exe, f'{exe_name} console script not on PATH (run through scripts/test.sh)'
        proc = NodeProcess([exe, *args], env, name=exe_name)
        self.procs.append(proc)
        path = wait_until(lambda: proc.stdout().endswith('\n') and proc.stdout().splitlines()[0], 30,
                          f'{exe_name} to print its pseudo-terminal path')
        return proc, path

    def dxl_sim(self, env: dict, *args: str):
        """A dxl_sim process (simulated Dynamixel bus) and its pseudo-terminal path."""
        return self.board_sim(env, *args, exe_name='dxl_sim')

    def servo_driver(self, env: dict, *params: str):
        """A servo_driver process with ``name:=value`` parameters."""
        import shutil
        from snake_msgs_py.testing import NodeProcess
        exe = shutil.which('servo_driver')
        assert exe, 'servo_driver console script not on PATH (run through scripts/test.sh)'
        argv = [exe, '--ros-args']
        for p in params:
            argv += ['-p', p]
        proc = NodeProcess(argv, env, name='servo_driver')
        self.procs.append(proc)
        return proc


@pytest.fixture
def processes():
    """Factory of node processes, stopped at teardown."""
    procs = Processes()
    yield procs
    for p in reversed(procs.procs):
        p.stop()   # a no-op signal for processes a test already stopped
