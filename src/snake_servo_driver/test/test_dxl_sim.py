"""dxl_sim's command line: ID lists, hardware error bits, refusals naming the bad value."""

import pytest

from snake_servo_driver.dynamixel import table as tbl
from snake_servo_driver.errors import DxlError
from snake_servo_driver.sim.dynamixel_sim import main, parse_hw_error, parse_ids


def test_parse_ids():
    assert parse_ids('1-4') == [1, 2, 3, 4]
    assert parse_ids('1-3,7, 9') == [1, 2, 3, 7, 9]
    for bad in ('0-253', '4-1', 'x', '1,1', '', '1-2-3', '9' * 2000):
        with pytest.raises(DxlError):
            parse_ids(bad)


def test_parse_hw_error():
    assert parse_hw_error('3:overload') == (3, tbl.HW_ERROR_OVERLOAD)
    assert parse_hw_error('2:overheating+input_voltage') == (2, tbl.HW_ERROR_OVERHEATING | tbl.HW_ERROR_INPUT_VOLTAGE)
    assert parse_hw_error('1:0x10') == (1, tbl.HW_ERROR_ELECTRICAL_SHOCK)
    for bad in ('3', '3:', '3:melted', 'a:overload', '3:0', '3:256'):
        with pytest.raises(DxlError):
            parse_hw_error(bad)


@pytest.mark.parametrize('argv,word', [
    (['--ids', '1-300'], '252'), (['--baud', '12345'], '12345'), (['--silent', '9'], '--silent 9'),
    (['--hw-error', '9:overload'], '--hw-error'), (['--return-delay', '255'], '255'),
    (['--model', 'AX-12'], 'AX-12')])
def test_bad_options_exit_2_naming_the_value(argv, word, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert word in capsys.readouterr().err
