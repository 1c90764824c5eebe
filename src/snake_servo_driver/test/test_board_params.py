"""The board registry: every registered params module provides the node's interface, and
only the chosen board is imported."""

import subprocess
import sys
import textwrap
import types

import pytest
from rclpy.parameter import Parameter

from snake_servo_driver import boards
from snake_servo_driver.common.params import interface_problems
from snake_servo_driver.errors import ServoConfigurationError
from snake_servo_driver.sc16a import params as sc16a_params


@pytest.mark.parametrize('board', sorted(boards.BOARDS))
def test_every_registered_board_module_provides_the_interface(board):
    assert interface_problems(boards.load(board)) == []


def test_an_unknown_board_is_refused_naming_it_and_the_known_ones():
    with pytest.raises(ServoConfigurationError, match="'sc16b'.*'sc16a', 'dynamixel'"):
        boards.load('sc16b')


def test_a_module_lacking_part_of_the_interface_is_named():
    fake = types.ModuleType('fake_params')
    vars(fake).update({k: v for k, v in vars(sc16a_params).items() if k != 'apply_change'})
    fake.DISABLED_TEXT = ''
    fake.check_change = lambda core, param: ''   # the parameters of another interface
    problems = interface_problems(fake)
    assert [p.split(':')[0] for p in problems] == ['DISABLED_TEXT', 'apply_change', 'check_change'], problems


def test_each_board_checks_only_its_own_parameters():
    bad_mode = Parameter('sc16a.sync_mode', value='bogus')
    assert 'bogus' in boards.load('sc16a').check_change(bad_mode)
    assert boards.load('dynamixel').check_change(bad_mode) == ''
    assert boards.load('sc16a').check_change(Parameter('port', value='bogus')) == ''


def test_an_sc16a_run_does_not_import_the_dynamixel_sdk(tmp_path):
    # In a fresh interpreter: the node module, the SC16A board's params and core, and a core
    # constructed as an SC16A run makes it, then the simulator it talks to.
    code = textwrap.dedent('''
        import sys
        from snake_servo_driver import boards, node
        from snake_servo_driver.sc16a.calibration import default_calibration
        from snake_servo_driver.sc16a.config import SC16AConfig
        from snake_servo_driver.sc16a.core import SC16ACore
        from snake_servo_driver.sim import sc16a_sim
        board = boards.load('sc16a')
        names = ('joint_1', 'joint_2')
        core = SC16ACore(SC16AConfig(port='/nonexistent', joint_names=names, channels=(1, 2),
                                     calibration=default_calibration(names)), lambda: 0.0)
        core.service(0.0)
        loaded = sorted(m for m in sys.modules if m.split('.')[0] == 'dynamixel_sdk'
                        or m.startswith('snake_servo_driver.dynamixel'))
        print(','.join(loaded))
    ''')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == '', f'an SC16A run imported {out.stdout.strip()}'


def test_a_dynamixel_run_loads_its_board_only_when_chosen():
    code = ("import sys; from snake_servo_driver import boards; boards.load('dynamixel');"
            " print('dynamixel_sdk' in sys.modules, 'snake_servo_driver.sc16a.core' in sys.modules)")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ['True', 'False']
