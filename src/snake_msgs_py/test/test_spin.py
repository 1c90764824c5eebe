"""spin.run: the one node runner. A stop request while the node is being built is honoured
cleanly, as one arriving while it spins (each case in its own process: signals)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from snake_msgs_py.testing import isolated_env

NODE = textwrap.dedent('''
    import os, signal, sys
    from rclpy.node import Node
    from snake_msgs_py.runtime import spin

    class Node_(Node):
        def __init__(self):
            super().__init__('spin_test')
            if sys.argv[1] == 'during-construction':
                os.kill(os.getpid(), signal.SIGTERM)
            self.create_timer(0.01, self.tick)
            print('constructed', flush=True)

        def tick(self):
            if sys.argv[1] == 'while-spinning':
                os.kill(os.getpid(), signal.SIGTERM)

        def destroy_node(self):
            print('destroyed', flush=True)
            super().destroy_node()

    spin.run(Node_, executor_kind=lambda node: sys.argv[2])
    print('returned', flush=True)
''')


def run_case(when: str, executor: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-c', NODE, when, executor], env=isolated_env(),
                          capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize('executor', ['python', 'events'])
@pytest.mark.parametrize('when', ['during-construction', 'while-spinning'])
def test_sigterm_stops_the_node_cleanly(when, executor):
    done = run_case(when, executor)
    assert done.returncode == 0, done.stderr
    # Built, destroyed, and run() returned: in that order, once each.
    assert done.stdout.split() == ['constructed', 'destroyed', 'returned'], done.stdout
    assert 'Traceback' not in done.stderr, done.stderr


COMMON = textwrap.dedent('''
    import sys
    from rclpy.node import Node
    from snake_msgs_py.runtime import spin

    class Plain(Node):
        def __init__(self):
            super().__init__('plain')
            self.create_timer(0.01, self.tick)

        def tick(self):
            print('kind', self.get_parameter('executor').value, flush=True)
            self.context.try_shutdown()

    sys.exit(spin.run(Plain, sys.argv))
''')


@pytest.mark.parametrize('kind', ['python', 'events'])
def test_every_node_gets_an_executor_parameter(kind):
    done = subprocess.run([sys.executable, '-c', COMMON, '--ros-args', '-p', f'executor:={kind}'],
                          env=isolated_env(), capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[:2] == ['kind', kind], done.stdout


def test_an_unknown_executor_is_bad_configuration():
    done = subprocess.run([sys.executable, '-c', COMMON, '--ros-args', '-p', 'executor:=threads'],
                          env=isolated_env(), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    assert "bad configuration: parameter executor is 'threads'" in done.stderr


TWO_NODES = textwrap.dedent('''
    import sys
    from rclpy.node import Node
    from snake_msgs_py.runtime import spin

    class Good(Node):
        def __init__(self):
            super().__init__('good')
            self.create_timer(0.01, lambda: None)

        def destroy_node(self):
            print('good destroyed', flush=True)
            super().destroy_node()

    class Bad(Node):
        def __init__(self):
            super().__init__('bad')
            self.ticks = 0
            self.create_timer(0.01, self.tick)

        def tick(self):
            self.ticks += 1
            if self.ticks == 3:
                self.compute()

        def compute(self):
            return 1 / 0

    sys.exit(spin.run_nodes([Good, Bad], sys.argv, lambda nodes: sys.argv[1]))
''')


@pytest.mark.parametrize('executor', ['python', 'events'])
def test_a_node_that_raises_is_named_and_takes_the_process_down_with_the_others(executor):
    done = subprocess.run([sys.executable, '-c', TWO_NODES, executor], env=isolated_env(),
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 1, done.stderr
    assert 'node bad failed: ZeroDivisionError: division by zero (stopping good with it)' in done.stderr
    assert 'good destroyed' in done.stdout     # the other node stopped cleanly, not left running
