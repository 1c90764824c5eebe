"""parameters: the one toolkit every node declares and checks its parameters with."""

from __future__ import annotations

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from snake_msgs_py import parameters
from snake_msgs_py.errors import ConfigurationError


def make_node(context: Context, *overrides: str) -> Node:
    return Node('params_test', context=context, cli_args=['--ros-args', *overrides],
                start_parameter_services=False)


def rate(read_only: bool = False):
    return parameters.descriptor('rate (Hz)', ParameterType.PARAMETER_DOUBLE, read_only=read_only,
                                 float_range=(1.0, 50.0))


def test_descriptor_carries_ranges_and_read_only():
    d = parameters.descriptor('ids', ParameterType.PARAMETER_INTEGER, read_only=True,
                              int_range=(0, 252), constraints='no repeats')
    assert (d.read_only, d.additional_constraints) == (True, 'no repeats')
    assert (d.integer_range[0].from_value, d.integer_range[0].to_value, d.integer_range[0].step) == (0, 252, 1)
    assert not d.floating_point_range


def test_declare_gives_the_override_and_refuses_one_out_of_range(context):
    node = make_node(context, '-p', 'rate:=20.0')
    assert parameters.declare(node, 'rate', 10.0, rate()) == 20.0
    node.destroy_node()
    node = make_node(context, '-p', 'rate:=500.0')
    with pytest.raises(ConfigurationError, match='parameter rate'):
        parameters.declare(node, 'rate', 10.0, rate())
    node.destroy_node()


def test_on_set_refuses_with_the_reason_and_accepts_an_empty_one(context):
    node = make_node(context)
    parameters.declare(node, 'rate', 10.0, rate())
    parameters.on_set(node, lambda ps: 'rate 13.0: unlucky' if any(p.value == 13.0 for p in ps) else '')
    refused = node.set_parameters([Parameter('rate', value=13.0)])[0]
    assert (refused.successful, refused.reason) == (False, 'rate 13.0: unlucky')
    assert node.set_parameters([Parameter('rate', value=12.0)])[0].successful
    assert node.get_parameter('rate').value == 12.0
    node.destroy_node()


@pytest.mark.parametrize('overrides, expected', [
    ((), 10.0),                                           # neither name: the default
    (('-p', 'old_rate:=30.0'), 30.0),                     # the old name still works
    (('-p', 'old_rate:=30.0', '-p', 'rate:=40.0'), 40.0),  # both: the new name wins
])
def test_a_renamed_parameter_keeps_its_old_name_for_a_release(context, overrides, expected):
    node = make_node(context, *overrides)
    warnings = []
    node.get_logger().warning = warnings.append   # type: ignore[method-assign]
    assert parameters.declare_renamed(node, 'rate', 'old_rate', 10.0, rate()) == expected
    assert node.has_parameter('old_rate')
    assert bool(warnings) == ('-p' in overrides and 'old_rate:=30.0' in overrides)
    assert all('old_rate is deprecated; use rate' in w for w in warnings)
    node.destroy_node()


def test_an_old_name_out_of_range_is_refused_by_the_new_names_range(context):
    node = make_node(context, '-p', 'old_rate:=500.0')
    node.get_logger().warning = lambda text: None   # type: ignore[method-assign]
    with pytest.raises(ConfigurationError, match='parameter rate'):
        parameters.declare_renamed(node, 'rate', 'old_rate', 10.0, rate())
    node.destroy_node()


def test_executor_is_declared_once_and_checked(context):
    node = make_node(context)
    assert parameters.executor(node, 'events') == 'events'
    assert node.describe_parameter('executor').read_only
    node.destroy_node()
    node = make_node(context, '-p', 'executor:=threads')
    with pytest.raises(ConfigurationError, match="parameter executor is 'threads'; expected one of python, events"):
        parameters.executor(node)
    node.destroy_node()


def test_executor_takes_a_nodes_own_description_and_is_declared_once(context):
    node = make_node(context, '-p', 'executor:=python')
    assert parameters.executor(node, 'events', description='events: cheaper; python: exact') == 'python'
    d = node.describe_parameter('executor')
    assert (d.description, d.read_only) == ('events: cheaper; python: exact', True)
    # Asked again (the runner after the node's constructor): the declared value, no redeclaration.
    assert parameters.executor(node) == 'python'
    assert node.describe_parameter('executor').description == 'events: cheaper; python: exact'
    node.destroy_node()
