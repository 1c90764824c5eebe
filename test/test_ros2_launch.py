"""ros2 launch of snake_bringup's launch files from the tools venv: two gait cycles, a bag with
tf and robot_description read back by independent readers, and two robots with their own TF.

Without ../shared/vendor these tests skip and say why (see test_ros2_tools.py).
"""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

from bag_contents import decoded, topic_counts_rosbags
from snake_msgs_py import contract
from snake_msgs_py.testing import NodeProcess, isolated_env, wait_until
from test_ros2_tools import NS, PATIENT_PLANNER, Tools, _echo_tf, _launch_output, _listed, _publisher_info

LAUNCH_TIMEOUT_S = 300   # two cycles take about 10 s; generous for a loaded machine


def _launch(cli: Tools, workdir: Path, name: str, *args: str) -> NodeProcess:
    return cli.start(name, 'launch', 'snake_bringup', *args, workdir=workdir)


@pytest.mark.parametrize('launch_file, extra', [('snake.launch.py', ()), ('snake.launch.xml', ()),
                                                ('snake.launch.py', ('separate:=true',))],
                         ids=['py', 'xml', 'py-separate'])
def test_ros2_launch_runs_two_cycles_and_leaves_a_bag_with_tf(tools_venv, tmp_path, launch_file, extra):
    env = isolated_env()
    cli = Tools(tools_venv, env)
    bag = tmp_path / 'bag'
    params = tmp_path / 'patient.yaml'
    params.write_text(PATIENT_PLANNER)
    proc = _launch(cli, tmp_path, 'launch', launch_file, 'cycles:=2', f'bag:={bag}',
                   f'params_file:={params}', *extra)
    try:
        wait_until(lambda: not proc.alive(), LAUNCH_TIMEOUT_S, f'ros2 launch {launch_file} to end')
    finally:
        code = proc.stop(signal.SIGINT, timeout_s=60)   # the whole process group, if still there
    out = _launch_output(proc)
    assert code == 0, out[-3000:]
    assert 'Run complete: 2 cycles' in out, out[-3000:]   # snake_bringup --attach
    counts = topic_counts_rosbags(bag)
    assert counts[f'{NS}/tf'][0] == 'tf2_msgs/msg/TFMessage' and counts[f'{NS}/tf'][1] > 0, counts
    assert counts[f'{NS}/robot_description'] == ('std_msgs/msg/String', 1), counts
    for topic in ('joint_targets', 'joint_states', 'odom', 'body_poses'):
        assert counts[f'{NS}/{topic}'][1] > 0, counts
    # mcap_ros2 decodes them from the schemas in the bag (it has no tf2_msgs installed).
    tf = decoded(bag, f'{NS}/tf')
    first = tf[0].transforms[0]
    assert (first.header.frame_id, first.child_frame_id) == ('odom', 'base_link')
    assert {t.child_frame_id for t in tf[-1].transforms} >= set(contract.LINK_FRAMES)
    description = decoded(bag, f'{NS}/robot_description')[0].data
    assert '<robot name="snake">' in description and 'joint_4' in description


def test_two_robots_have_their_own_tf_trees(tools_venv, tmp_path):
    """Namespaced TF (nav2's multi-robot convention): /snake1/tf and /snake2/tf, nothing on /tf."""
    env = isolated_env()
    cli = Tools(tools_venv, env)
    launches = [_launch(cli, tmp_path, f'launch_{ns}', 'snake.launch.py', f'namespace:=/{ns}',
                        'record:=false', 'cycles:=0') for ns in ('snake1', 'snake2')]
    try:
        for ns in ('snake1', 'snake2'):
            out = _echo_tf(cli, f'/{ns}')
            assert 'child_frame_id: base_link' in out, out
            info = _publisher_info(cli, f'/{ns}/tf')
            namespaces = {line.split(':', 1)[1].strip() for line in info.splitlines()
                          if line.startswith('Node namespace:')}
            assert namespaces == {f'/{ns}'}, info   # only that robot's kinematics publishes
        described = {'/snake1/robot_description', '/snake2/robot_description'}
        topics = _listed(cli, 'topic', 'list', until=lambda t: described <= t)
        assert '/tf' not in topics and '/tf_static' not in topics, topics
    finally:
        for launch in launches:
            assert launch.stop(signal.SIGINT, timeout_s=60) == 0, _launch_output(launch)[-3000:]
        cli.run('daemon', 'stop', check=False)
