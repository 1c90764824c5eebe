"""The board parameters' dotted names (sc16a.*, dynamixel.*) as overrides and in a parameter
file, and the old names, which still work for one release with a deprecation warning."""

from snake_msgs_py.testing import isolated_env, wait_until


def _started(drv) -> str:
    """The driver's stderr once its start-up line ('servo_driver on ... at N baud, ...') is out."""
    return wait_until(lambda: (e := drv.stderr()) and ' baud, ' in e and e
                      or (not drv.alive() and drv.stderr()), 60, 'the start-up line')


def test_dotted_overrides_set_the_board_parameters(processes):
    env = isolated_env()
    drv = processes.servo_driver(env, 'port:=/dev/null', 'sc16a.baudrate:=115200', 'sc16a.channels:=[5, 6]')
    err = _started(drv)
    assert "at 115200 baud, channels [5, 6]" in err and 'deprecated' not in err, err
    dxl = processes.servo_driver(env, 'port:=/dev/null', 'board:=dynamixel', 'dynamixel.baudrate:=1000000',
                                 'dynamixel.ids:=[7, 8, 9, 10]')
    err = _started(dxl)
    assert 'at 1000000 baud, IDs [7, 8, 9, 10]' in err and 'deprecated' not in err, err


def test_a_nested_parameter_file_sets_the_board_parameters(processes, tmp_path):
    params = tmp_path / 'params.yaml'
    params.write_text('servo_driver:\n  ros__parameters:\n    port: /dev/null\n'
                      '    sc16a:\n      baudrate: 19200\n      channels: [2, 3]\n'
                      '    dynamixel:\n      baudrate: 1000000\n')
    import shutil
    from snake_msgs_py.testing import NodeProcess
    drv = NodeProcess([shutil.which('servo_driver'), '--ros-args', '--params-file', str(params)],
                      isolated_env(), name='servo_driver')
    processes.procs.append(drv)   # stopped at teardown
    err = _started(drv)
    assert 'at 19200 baud, channels [2, 3]' in err and 'deprecated' not in err, err


def test_old_names_still_work_and_warn_and_the_new_name_wins(processes):
    env = isolated_env()
    drv = processes.servo_driver(env, 'port:=/dev/null', 'baudrate:=19200', 'channels:=[3, 4]')
    err = _started(drv)
    assert 'parameter baudrate is deprecated; use sc16a.baudrate' in err, err
    assert 'parameter channels is deprecated; use sc16a.channels' in err, err
    assert 'at 19200 baud, channels [3, 4]' in err, err
    dxl = processes.servo_driver(env, 'port:=/dev/null', 'board:=dynamixel', 'dxl_baudrate:=1000000',
                                 'dxl_ids:=[1, 2, 3, 4]', 'dynamixel.ids:=[5, 6, 7, 8]')
    err = _started(dxl)
    assert 'parameter dxl_baudrate is deprecated; use dynamixel.baudrate' in err, err
    assert 'at 1000000 baud, IDs [5, 6, 7, 8]' in err, err   # both given: the new name wins
