"""The one parameter toolkit of the stack's nodes: descriptors, declaration, the on-set idiom.

Every node declares each parameter in ``__init__`` with a descriptor made here (description,
type, range, read-only), so rclpy enforces ranges at start and on every ``ros2 param set``;
what a range cannot say, a node checks in one on-set callback (``on_set``) that returns a
reason text ('' = accepted), so a refusal always names the parameter and the bad value.
A renamed parameter keeps its old name working for one release (``declare_renamed``).
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType,
                                SetParametersResult)
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.node import Node
from rclpy.parameter import Parameter

from snake_msgs_py.contract import cap_reason, quote
from snake_msgs_py.errors import ConfigurationError

# The parameter every node has: which rclpy executor spins it.
EXECUTOR_PARAMETER = 'executor'
EXECUTOR_KINDS = ('python', 'events')
EXECUTOR_DESCRIPTION = ("python: rclpy's SingleThreadedExecutor; events: rclpy's C++"
                        ' EventsExecutor (rclpy.experimental), cheaper per callback')

# A reason text: '' if the parameters are accepted, else why not (names the bad value).
Check = Callable[[Sequence[Parameter]], str]


def descriptor(description: str, type_: int = ParameterType.PARAMETER_NOT_SET, *,
               read_only: bool = False, float_range: tuple[float, float] | None = None,
               int_range: tuple[int, int] | None = None, constraints: str = '') -> ParameterDescriptor:
    """A ParameterDescriptor: ``float_range``/``int_range`` are inclusive (low, high), no step."""
    d = ParameterDescriptor(description=description, type=type_, read_only=read_only,
                            additional_constraints=constraints)
    if float_range is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(float_range[0]),
                                                     to_value=float(float_range[1]), step=0.0)]
    if int_range is not None:
        d.integer_range = [IntegerRange(from_value=int(int_range[0]), to_value=int(int_range[1]),
                                        step=1)]
    return d


def declare(node: Node, name: str, default: Any, desc: ParameterDescriptor,
            error: type[ConfigurationError] = ConfigurationError) -> Any:
    """Declare ``name`` on ``node``; its value. An override of the wrong type or out of range raises ``error``."""
    try:
        return node.declare_parameter(name, default, desc).value
    except (InvalidParameterTypeException, InvalidParameterValueException) as err:
        raise error(cap_reason(f'parameter {name}: {err}')) from err


def declare_renamed(node: Node, name: str, old_name: str, default: Any, desc: ParameterDescriptor,
                    error: type[ConfigurationError] = ConfigurationError) -> Any:
    """Declare ``name``, taking a value given under its deprecated ``old_name`` (with a warning); its value.

    The old name is declared too (typed, without a value, read-only), so ``ros2 param list``
    shows it and an override of it is found; when both are given, ``name`` wins.
    """
    old_desc = ParameterDescriptor(description=f'deprecated: use {name}', read_only=True,
                                   type=Parameter.Type.from_parameter_value(default).value)
    try:
        old_value = node.declare_parameter(old_name, Parameter.Type.from_parameter_value(default),
                                           old_desc).value
    except ParameterUninitializedException:
        old_value = None
    except (InvalidParameterTypeException, InvalidParameterValueException) as err:
        raise error(cap_reason(f'parameter {old_name} (deprecated, use {name}): {err}')) from err
    if old_value is not None:
        node.get_logger().warning(f'parameter {old_name} is deprecated; use {name}'
                                  ' (the old name goes in the next release)')
        default = old_value
    return declare(node, name, default, desc, error)


def on_set(node: Node, check: Check) -> None:
    """Refuse a run-time change when ``check`` gives a reason (capped), accept it when it gives ''."""
    def callback(params: list[Parameter]) -> SetParametersResult:
        reason = check(params)
        return SetParametersResult(successful=not reason, reason=cap_reason(reason))
    node.add_on_set_parameters_callback(callback)


def executor(node: Node, default: str = 'python',
             error: type[ConfigurationError] = ConfigurationError, *,
             description: str = EXECUTOR_DESCRIPTION) -> str:
    """The node's read-only ``executor`` parameter (declared here if it is not yet); one of EXECUTOR_KINDS.

    A node whose choice of executor changes what it does (the recorder's publish_time) says
    so in its own ``description``; the declaration, the kinds and the check stay here.
    """
    if not node.has_parameter(EXECUTOR_PARAMETER):
        declare(node, EXECUTOR_PARAMETER, default,
                descriptor(description, ParameterType.PARAMETER_STRING, read_only=True),
                error)
    kind = node.get_parameter(EXECUTOR_PARAMETER).value
    if kind not in EXECUTOR_KINDS:
        raise error(f'parameter {EXECUTOR_PARAMETER} is {quote(kind)}; expected one of'
                    f' {", ".join(EXECUTOR_KINDS)}')
    return str(kind)
