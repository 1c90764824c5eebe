"""The benchmark scripts behind docs/performance.md run against the code as it is.

They are not part of the product, so nothing else imports them: a changed builder or
signature would only show when someone next measures. These run each script's pieces once,
small, and check what comes out.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import pytest
import rclpy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from snake_msgs_py.testing import isolated_env

ROOT = Path(__file__).resolve().parents[1]


def _load(relative: str) -> ModuleType:
    path = ROOT / relative
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(autouse=True)
def _own_domain(monkeypatch: pytest.MonkeyPatch) -> None:
    """The scripts' nodes start on a domain of their own, like every test graph."""
    monkeypatch.setenv('ROS_DOMAIN_ID', isolated_env()['ROS_DOMAIN_ID'])


def test_kinematics_benchmark_per_message_work_and_callback() -> None:
    bench = _load('src/snake_kinematics/scripts/benchmark.py')
    assert bench.per_message_us(min_time_s=0.01) > 0.0
    cpu = bench.callback_cpu(rate_hz=1000.0, count=200)
    # 200 samples of the gait at 1 kHz move the joints about 19°: some world steps are solved.
    # (The share is wall time over CPU time: on a busy machine it can pass 1.)
    assert cpu['us_per_msg'] > 0.0 and cpu['solves_per_s'] > 0.0 and cpu['solve_share'] > 0.0


def test_traffic_twin_nodes_publish_what_the_nodes_do() -> None:
    twin = _load('scripts/traffic_twin.py')
    rclpy.init(args=['--ros-args', '-r', '__ns:=/twin_script_test'])
    try:
        nodes = [make() for make in twin.TWINS.values()]
        driver, kinematics, planner = nodes
        # The prebuilt outputs are the serialised messages the nodes publish.
        state = deserialize_message(driver._state, JointState)
        assert list(state.name) == list(twin.contract.JOINT_NAMES)
        msg = JointState()
        for _ in range(twin.STATES_PER_TARGET):
            driver._poll()
            kinematics._on_state(msg)
            planner._on_state(msg)
        assert kinematics._count == planner._count == twin.STATES_PER_TARGET
        for node in nodes:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
