"""Fixtures shared by this package's tests."""

from __future__ import annotations

from typing import Iterator

import pytest
import rclpy
from rclpy.context import Context

from snake_msgs_py.testing import isolated_env


@pytest.fixture
def context() -> Iterator[Context]:
    """An rclpy context of its own, on an isolated domain (shut down after the test)."""
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(isolated_env()['ROS_DOMAIN_ID']))
    yield ctx
    ctx.try_shutdown()
