"""Declare a node's parameters from ``ParamSpec``s, with descriptors and ranges, defaults from config/.

Defaults come from the installed params files (``config/*.yaml`` through the ament index), so the
YAML files are the one place where values live; ``--ros-args --params-file`` / ``-p`` override them
as usual. Every value is validated against its spec; a bad one raises ParameterValidationError naming
the parameter and its allowed range, which ``node_main`` turns into a clean non-zero exit.
"""
from __future__ import annotations

from typing import Any, Iterable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.node import Node

from .param_spec import ParameterValidationError, ParamSpec, validate
from .params_file import config_path, node_parameters

_ROS_TYPES = {
    'double': ParameterType.PARAMETER_DOUBLE,
    'integer': ParameterType.PARAMETER_INTEGER,
    'bool': ParameterType.PARAMETER_BOOL,
    'string': ParameterType.PARAMETER_STRING,
    'double_array': ParameterType.PARAMETER_DOUBLE_ARRAY,
    'integer_array': ParameterType.PARAMETER_INTEGER_ARRAY,
    'string_array': ParameterType.PARAMETER_STRING_ARRAY,
}


def descriptor_for(spec: ParamSpec) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(
        name=spec.name,
        type=_ROS_TYPES[spec.type],
        description=spec.description + (f' [{spec.unit}]' if spec.unit else ''),
        additional_constraints=f'allowed: {spec.allowed()}',
        read_only=True,
        # Ints are accepted for doubles (`-p gain:=67`) and converted by validate(); rclpy would
        # otherwise reject them with a type error that does not name the allowed range.
        dynamic_typing=True,
    )
    if spec.min_value is not None and spec.max_value is not None:
        if spec.type == 'double':
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(spec.min_value), to_value=float(spec.max_value), step=0.0)]
        elif spec.type == 'integer':
            descriptor.integer_range = [IntegerRange(
                from_value=int(spec.min_value), to_value=int(spec.max_value), step=0)]
    return descriptor


def config_defaults(node_name: str, config_files: Iterable[str]) -> dict[str, Any]:
    return node_parameters([config_path(name) for name in config_files], node_name)


def declare_parameters(node: Node, specs: Iterable[ParamSpec],
                       config_files: Iterable[str] = ('leg.yaml',)) -> dict[str, Any]:
    """Declare ``specs`` on ``node`` and return ``{name: validated value}``."""
    specs = tuple(specs)
    defaults = config_defaults(node.get_name(), config_files)
    overrides = getattr(node, '_parameter_overrides', {})  # rclpy keeps --ros-args values here
    values: dict[str, Any] = {}
    for spec in specs:
        default = defaults.get(spec.name)
        if default is None and spec.name not in overrides:
            raise ParameterValidationError(
                f"parameter '{spec.name}' has no value in {', '.join(config_files)} and none was "
                f'given (allowed: {spec.allowed()})')
        try:
            parameter = node.declare_parameter(spec.name, default, descriptor_for(spec))
        except (InvalidParameterValueException, InvalidParameterTypeException,
                ParameterException) as error:
            given = overrides[spec.name].value if spec.name in overrides else default
            raise ParameterValidationError(
                f"parameter '{spec.name}' = {given!r} is invalid (allowed: {spec.allowed()})"
            ) from error
        values[spec.name] = validate(spec, parameter.value)
    known = {spec.name for spec in specs} | set(defaults) | {'use_sim_time'}
    for name in sorted(set(overrides) - known):
        node.get_logger().warning(f"parameter '{name}' is not used by {node.get_name()}; ignored")
    return values
