"""Two complete graphs under /snake1 and /snake2 in one domain stay independent."""

from __future__ import annotations

import math

from sensor_msgs.msg import JointState
from std_msgs.msg import UInt8MultiArray

from graph import Graph
from snake_msgs_py import qos
from snake_msgs_py.testing import GraphProbe, isolated_env, wait_until

# Different top speeds make each robot's targets recognisable (Table 5 rule: the fastest
# joint of every move runs at max_speed_deg_s).
SPEEDS_DEG_S = {'/snake1': 95.0, '/snake2': 40.0}


def test_two_robots_run_independently(tmp_path):
    env = isolated_env()
    with GraphProbe(env) as probe:
        targets = {ns: probe.collect(JointState, f'{ns}/joint_targets', qos.COMMANDS)
                   for ns in SPEEDS_DEG_S}
        commands = {ns: probe.collect(UInt8MultiArray, f'{ns}/servo_commands', qos.COMMANDS)
                    for ns in SPEEDS_DEG_S}
        graphs = {ns: Graph(env, ns, tmp_path / ns.strip('/')) for ns in SPEEDS_DEG_S}
        try:
            for ns, graph in graphs.items():
                port = graph.start_board_sim()
                graph.start('servo_driver', f'port:={port}')
                graph.start('kinematics')
            for ns, graph in graphs.items():
                graph.start('gait_planner', 'cycles:=1', 'exit_when_done:=true',
                            f'max_speed_deg_s:={SPEEDS_DEG_S[ns]}')
            for ns, graph in graphs.items():
                planner = graph.processes['gait_planner']
                wait_until(lambda: not planner.alive(), 180, f'{ns} gait to finish')
                assert planner.stop() == 0, graph.logs()

            # Each robot's planner, driver and kinematics talk only inside their namespace.
            for ns in SPEEDS_DEG_S:
                pubs = {i.node_namespace for i in probe.node.get_publishers_info_by_topic(f'{ns}/joint_states')}
                subs = {i.node_namespace for i in probe.node.get_subscriptions_info_by_topic(f'{ns}/joint_states')}
                assert pubs == {ns}, pubs
                assert subs - {'/'} == {ns}, subs  # '/' is this probe, if it listens

            for ns, speed in SPEEDS_DEG_S.items():
                assert len(targets[ns]) >= 7, f'{ns}: {len(targets[ns])} targets'
                for msg in targets[ns]:
                    fastest = math.degrees(max(msg.velocity))
                    assert math.isclose(fastest, speed, rel_tol=1e-6), (ns, fastest)
                assert commands[ns], f'{ns} driver wrote nothing'
        finally:
            for graph in graphs.values():
                graph.stop_all()
