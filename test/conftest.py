"""Shared fixtures of the integration tests (real node processes)."""

from __future__ import annotations

from pathlib import Path

import pytest

from snake_msgs_py.testing import isolated_env

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def ros_env() -> dict[str, str]:
    """Environment of an isolated ROS graph (own domain, localhost discovery)."""
    return isolated_env()


@pytest.fixture
def repo() -> Path:
    """The repository root."""
    return REPO
