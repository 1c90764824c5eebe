"""src/snake_bringup/config/snake.yaml holds every parameter of the graph, and the nodes accept it."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from snake_msgs_py.testing import GraphProbe, NodeProcess, isolated_env, wait_until

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'src' / 'snake_bringup' / 'config' / 'snake.yaml'
# Parameters every rclpy node has; they are not the graph's own.
ROS_OWN = {'use_sim_time', 'start_type_description_service'}


def node_classes():
    """(node name, class) of every ROS node of the stack."""
    from snake_gait.node import GaitPlannerNode
    from snake_kinematics.node import KinematicsNode
    from snake_msgs_py.recorder.node import Recorder
    from snake_servo_driver.node import ServoDriverNode
    return {'gait_planner': GaitPlannerNode, 'kinematics': KinematicsNode,
            'servo_driver': ServoDriverNode, 'recorder': Recorder}


def _flat(params: dict, prefix: str = '') -> dict:
    """A ros__parameters map with nested maps as dotted names, as ROS reads it (sc16a: {baudrate} -> sc16a.baudrate)."""
    out = {}
    for key, value in params.items():
        if isinstance(value, dict):
            out.update(_flat(value, f'{prefix}{key}.'))
        else:
            out[prefix + key] = value
    return out


def config_sections() -> dict[str, dict]:
    """node name -> its ros__parameters in src/snake_bringup/config/snake.yaml (keys like /**/name), flat."""
    data = yaml.safe_load(CONFIG.read_text())
    return {key.rsplit('/', 1)[-1]: _flat(value['ros__parameters']) for key, value in data.items()}


def _declared(cls) -> set[str]:
    """The parameters a node of ``cls`` declares, without the deprecated old names."""
    node = cls()
    try:
        return {name for name, p in node._parameters.items() if name not in ROS_OWN
                and not node.describe_parameter(name).description.startswith('deprecated:')}
    finally:
        node.destroy_node()


def test_every_declared_parameter_is_in_the_config(tmp_path):
    import rclpy
    env = isolated_env()
    sections = config_sections()
    declared: dict[str, set[str]] = {}
    with GraphProbe(env):  # an isolated domain for the nodes built in this process
        # The nodes are built in the default context, with the two parameters that have no
        # usable default; the servo driver once per board (each declares only its own board's).
        for board in ('sc16a', 'dynamixel'):
            rclpy.init(args=['--ros-args', '-p', f'output:={tmp_path}/bag', '-p', 'port:=/dev/null',
                             '-p', f'board:={board}'])
            try:
                for name, cls in node_classes().items():
                    if board == 'sc16a' or name == 'servo_driver':
                        declared.setdefault(name, set()).update(_declared(cls))
            finally:
                rclpy.try_shutdown()
    for name, params in declared.items():
        assert name in sections, f'src/snake_bringup/config/snake.yaml has no section for {name}'
        missing = params - set(sections[name])
        unknown = set(sections[name]) - params
        assert not missing, f'{name} parameters missing from src/snake_bringup/config/snake.yaml: {sorted(missing)}'
        assert not unknown, f'{name} parameters in src/snake_bringup/config/snake.yaml it does not declare: {sorted(unknown)}'


@pytest.mark.parametrize('script, args', [
    ('gait_planner.sh', []),
    ('kinematics.sh', []),
    ('servo_driver.sh', ['--port', '/dev/null/not-a-port']),
])
def test_start_scripts_run_the_node_with_the_config(script, args, tmp_path):
    env = isolated_env()
    with GraphProbe(env) as probe, NodeProcess(
            ['bash', str(REPO / 'scripts' / script), '--ns', '/cfg', *args], env,
            name=script, workdir=tmp_path) as proc:
        node = '/cfg/' + script.removesuffix('.sh')
        wait_until(lambda: node in probe.node_names() or not proc.alive(), 60, f'{node} up')
        assert proc.alive(), proc.stderr()
        assert proc.stop() == 0, proc.stderr()
