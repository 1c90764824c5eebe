"""Test helper: an in-process rclpy node in its own isolated graph (domain), spun in a thread."""

from __future__ import annotations

import os
import shutil
import sys
import threading
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from snake_msgs_py.testing import isolated_env


def executable(name: str) -> str:
    """Path of a console script of the venv running the tests."""
    here = Path(sys.executable).parent / name
    if here.exists():
        return str(here)
    found = shutil.which(name)
    if found is None:
        raise FileNotFoundError(f'{name} is not installed next to {sys.executable} or on PATH')
    return found


class Graph:
    """A test node in an isolated ROS graph; ``env`` is the environment for node processes."""

    def __init__(self) -> None:
        self.env = isolated_env()
        self._saved = {k: os.environ.get(k) for k in ('ROS_DOMAIN_ID',
                                                       'ROS_AUTOMATIC_DISCOVERY_RANGE')}
        for key in self._saved:
            os.environ[key] = self.env[key]
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(self.env['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('gait_test_probe', context=self.context)
        self.lock = threading.Lock()
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self._executor.spin()
        except ExternalShutdownException:
            pass

    def close(self) -> None:
        """Stop spinning and restore the environment."""
        self._executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()
        self._thread.join(timeout=10.0)
        for key, value in self._saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
