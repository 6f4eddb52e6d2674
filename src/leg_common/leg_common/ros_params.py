"""Declare a node's parameters from its ``ParameterSet``: descriptors, ranges, defaults, live sets.

Defaults come from the installed params files (``config/*.yaml`` through the ament index), so the
YAML files are the one place where values live; ``--ros-args --params-file`` / ``-p`` override them
as usual. Every value and every rule between values is checked by the spec; a bad one raises
ParameterValidationError naming the parameter, which ``node_main`` turns into exit code 2.

At run time a ``live`` parameter may be set (``ros2 param set``, a parameter client): the change is
validated by the same spec and rules in an on-set-parameters callback (a rejected set returns
``successful=False`` with the reason) and, once stored, handed to the node's ``on_change`` so the
node applies it at its next safe point. Every other parameter, and ``use_sim_time``, is read-only
and its descriptor says so: switching the clock under a running node is never safe.
"""
from __future__ import annotations

from typing import Any, Callable, Iterable

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType,
                                SetParametersResult)
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.node import Node

from .param_spec import ParameterSet, ParameterValidationError, ParamSpec, validate
from .params_file import config_path, node_parameters

USE_SIM_TIME = 'use_sim_time'

_ROS_TYPES = {
    'double': ParameterType.PARAMETER_DOUBLE,
    'integer': ParameterType.PARAMETER_INTEGER,
    'bool': ParameterType.PARAMETER_BOOL,
    'string': ParameterType.PARAMETER_STRING,
    'double_array': ParameterType.PARAMETER_DOUBLE_ARRAY,
    'integer_array': ParameterType.PARAMETER_INTEGER_ARRAY,
    'string_array': ParameterType.PARAMETER_STRING_ARRAY,
}

OnChange = Callable[[tuple[str, ...], dict[str, Any]], None]


def descriptor_for(spec: ParamSpec) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(
        name=spec.name,
        type=_ROS_TYPES[spec.type],
        description=spec.description + (f' [{spec.unit}]' if spec.unit else ''),
        additional_constraints=(f'allowed: {spec.allowed()}; '
                                + ('live: applied at the next safe point' if spec.live
                                   else 'read-only at run time')),
        read_only=not spec.live,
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


class _LiveSets:
    """The on-set (validate) and post-set (store, notify) callbacks of one node."""

    def __init__(self, node: Node, spec_set: ParameterSet, values: dict[str, Any],
                 on_change: OnChange | None):
        self._node, self._specs, self._values, self._on_change = node, spec_set, values, on_change
        self._pending: tuple[tuple[str, ...], dict[str, Any]] | None = None
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._store)

    def _validate(self, parameters) -> SetParametersResult:
        self._pending = None
        changes = {}
        for parameter in parameters:
            if parameter.name == USE_SIM_TIME:
                return SetParametersResult(successful=False, reason=(
                    f"parameter '{USE_SIM_TIME}' is read-only at run time (restart the node to change "
                    'the clock source)'))
            spec = self._specs.by_name.get(parameter.name)
            if spec is None:
                continue                        # not ours (declared elsewhere)
            if not spec.live:
                return SetParametersResult(successful=False, reason=(
                    f"parameter '{spec.name}' is read-only at run time"))
            changes[spec.name] = parameter.value
        try:
            merged = self._specs.changed(self._values, changes)
        except ParameterValidationError as error:
            return SetParametersResult(successful=False, reason=str(error))
        self._pending = (tuple(changes), merged)
        return SetParametersResult(successful=True)

    def _store(self, parameters) -> None:
        if self._pending is None:
            return
        names, merged = self._pending
        self._pending = None
        if not names:
            return
        self._values.update(merged)
        self._node.get_logger().info(
            'parameters set: ' + ', '.join(f'{n}={merged[n]!r}' for n in names))
        if self._on_change is not None:
            self._on_change(names, self._values)


def _freeze_use_sim_time(node: Node) -> None:
    if node.has_parameter(USE_SIM_TIME) and not node.describe_parameter(USE_SIM_TIME).read_only:
        node.set_descriptor(USE_SIM_TIME, ParameterDescriptor(
            name=USE_SIM_TIME, type=ParameterType.PARAMETER_BOOL, read_only=True,
            description='use /clock instead of the system clock',
            additional_constraints='read-only at run time (set at start-up: -p use_sim_time:=true)'))


# The parameters of every node composed in this process (leg_buffer_stack registers them before it builds
# its nodes): rclpy gives a ``-p`` override to every node of the process, so a name that another node of
# the composition declares is that node's, not "ignored" — each composed node had warned about the
# others' (`strategy`, `touchdown.drop_height`, `realtime_priority`) in every stack trial's log.
_COMPOSED_PARAMETER_NAMES: set[str] = set()


def compose_parameter_names(names: Iterable[str]) -> None:
    """Declare that this process composes nodes with these parameters (see _COMPOSED_PARAMETER_NAMES)."""
    _COMPOSED_PARAMETER_NAMES.update(names)


def declare_parameters(node: Node, specs: ParameterSet | Iterable[ParamSpec],
                       config_files: Iterable[str] = ('leg.yaml',),
                       on_change: OnChange | None = None, config_node: str | None = None) -> dict[str, Any]:
    """Declare ``specs`` on ``node`` and return ``{name: validated value}``.

    Defaults come from the ``config_node`` section of the config files (default: the node's name; a
    node renamed with ``-r __node:=`` passes its own, so the installed defaults still apply).

    The returned dict is kept current: an accepted run-time set of a live parameter updates it
    before ``on_change(changed_names, values)`` is called.
    """
    spec_set = ParameterSet.of(specs)
    config_files = tuple(config_files)
    defaults = config_defaults(config_node or node.get_name(), config_files)
    overrides = getattr(node, '_parameter_overrides', {})  # rclpy keeps --ros-args values here
    values: dict[str, Any] = {}
    for spec in spec_set:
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
    spec_set.check_rules(values)
    known = set(spec_set.names) | set(defaults) | {USE_SIM_TIME} | _COMPOSED_PARAMETER_NAMES
    for name in sorted(set(overrides) - known):
        node.get_logger().warning(f"parameter '{name}' is not used by {node.get_name()}; ignored")
    _freeze_use_sim_time(node)
    _LiveSets(node, spec_set, values, on_change)
    return values
