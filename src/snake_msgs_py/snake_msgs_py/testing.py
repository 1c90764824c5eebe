"""Test support shared by every package: isolated ROS graphs, deadlines, node processes.

Tests wait on conditions with a deadline (never a bare sleep) and run each graph in its own
ROS_DOMAIN_ID with localhost-only discovery, so suites side by side never see each other.
"""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, Mapping

from snake_msgs_py.runtime.deadline import call_service, wait_until
from snake_msgs_py.runtime.process import NodeProcess, executable

__all__ = ['GraphProbe', 'NodeProcess', 'call_service', 'executable', 'isolated_env', 'wait_until']


# Domain ids this process holds (a lock file each, open while held), so test suites running
# side by side on one machine never draw the same domain. A test's own domains are given back
# when it ends (release_test_domains, from the repository's conftest.py), those of fixtures
# that outlive a test (module or session scope) when the process exits: with every domain
# held to the end, one suite's 200 tests would take them all and a suite beside it none.
_DOMAIN_LOCKS: dict[int, int] = {}
_DOMAIN_LOCK_DIR = Path(tempfile.gettempdir()) / 'snake-ros-domains'
DOMAIN_IDS = range(1, 201)
_test_domains: list[int] = []      # claimed by the running test or its function fixtures
_outliving: list[bool] = []        # per fixture being set up: does it outlive the test?


def _claim_domain() -> int:
    """A ROS domain id no other process on this machine holds through this function."""
    _DOMAIN_LOCK_DIR.mkdir(exist_ok=True)
    candidates = list(DOMAIN_IDS)
    random.shuffle(candidates)
    for domain in candidates:
        if domain in _DOMAIN_LOCKS:
            continue
        fd = os.open(_DOMAIN_LOCK_DIR / f'{domain}.lock', os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        _DOMAIN_LOCKS[domain] = fd
        if not (_outliving and _outliving[-1]):
            _test_domains.append(domain)
        return domain
    raise RuntimeError(f'all ROS domain ids {DOMAIN_IDS.start}-{DOMAIN_IDS.stop - 1} are claimed'
                       f' ({len(_DOMAIN_LOCKS)} by this process; lock files in {_DOMAIN_LOCK_DIR})')


@contextmanager
def fixture_setup(outlives_test: bool) -> Iterator[None]:
    """Around a fixture's set-up: domains it claims are the test's, or kept if it outlives the test."""
    _outliving.append(outlives_test)
    try:
        yield
    finally:
        _outliving.pop()


def release_test_domains() -> int:
    """Give back the domains the test that just ended claimed (its processes are gone); how many."""
    count = len(_test_domains)
    for domain in _test_domains:
        fd = _DOMAIN_LOCKS.pop(domain, None)
        if fd is not None:
            os.close(fd)   # closing the file releases its flock
    _test_domains.clear()
    return count


def isolated_env(domain_id: int | None = None, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """A copy of the environment with its own ROS domain and localhost-only discovery."""
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(_claim_domain() if domain_id is None else domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


class GraphProbe:
    """An rclpy node in the test process, on the isolated domain of ``env``, spun in a thread.

    Use as a context manager; it sets ROS_DOMAIN_ID and the discovery range in os.environ
    for its lifetime, because rclpy reads them when its context is initialised.
    """

    def __init__(self, env: Mapping[str, str], name: str = 'graph_probe') -> None:
        import threading

        self.env = dict(env)
        self._name = name
        self._saved: dict[str, str | None] = {}
        # For tests whose callbacks (on the spin thread) fill lists the test reads.
        self.lock = threading.Lock()

    def __enter__(self) -> 'GraphProbe':
        import threading

        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE'):
            self._saved[key] = os.environ.get(key)
            os.environ[key] = self.env[key]
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(self.env['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node(self._name, context=self.context)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        return self

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException
        try:
            self._executor.spin()
        except ExternalShutdownException:
            pass

    def node_names(self) -> set[str]:
        """Fully qualified names of the nodes this probe currently sees."""
        return {(ns.rstrip('/') + '/' + name) for name, ns in
                self.node.get_node_names_and_namespaces()}

    def collect(self, msg_type: type, topic: str, qos_profile) -> list:
        """Subscribe to ``topic``; the returned list fills with received messages."""
        received: list = []
        self.node.create_subscription(msg_type, topic, received.append, qos_profile)
        return received

    def close(self) -> None:
        """Stop spinning, destroy the node and restore the environment."""
        self.__exit__(None, None, None)

    def __exit__(self, *exc: object) -> None:
        import rclpy
        self._executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5)
        for key, value in self._saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
