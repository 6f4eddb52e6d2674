"""Parameter specifications with types and allowed ranges, checked without rclpy.

A node declares its parameters from a tuple of ``ParamSpec``; the values come from the installed
``config/*.yaml`` (the single source of defaults) overridden by ``--ros-args``. The same specs validate
the values the pure cores take from params files, so a bad value gets the same message everywhere:
it names the parameter and the allowed range.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

TYPES = ('double', 'integer', 'bool', 'string', 'double_array', 'integer_array', 'string_array')


class ParameterValidationError(ValueError):
    """A parameter value outside its type, range or choices."""


@dataclass(frozen=True)
class ParamSpec:
    name: str
    type: str
    description: str
    min_value: float | None = None
    max_value: float | None = None
    choices: tuple[str, ...] | None = None
    length: int | None = None          # arrays: required number of elements
    unit: str = ''

    def __post_init__(self):
        if self.type not in TYPES:
            raise ValueError(f'ParamSpec {self.name}: unknown type {self.type}')

    def allowed(self) -> str:
        """Human-readable allowed values, used in error messages and descriptors."""
        parts = []
        if self.choices:
            parts.append('one of ' + ', '.join(repr(c) for c in self.choices))
        if self.min_value is not None or self.max_value is not None:
            low = '-inf' if self.min_value is None else f'{self.min_value:g}'
            high = 'inf' if self.max_value is None else f'{self.max_value:g}'
            parts.append(f'in [{low}, {high}]{(" " + self.unit) if self.unit else ""}')
        if self.length is not None:
            parts.append(f'{self.length} elements')
        return '; '.join(parts) if parts else f'any {self.type}'


def _fail(spec: ParamSpec, value: Any, why: str) -> ParameterValidationError:
    return ParameterValidationError(
        f"parameter '{spec.name}' = {value!r} is invalid: {why} (allowed: {spec.allowed()})")


def _check_number(spec: ParamSpec, value: Any, shown: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(spec, shown, f'expected a number, got {type(value).__name__}')
    if isinstance(value, float) and not math.isfinite(value):
        raise _fail(spec, shown, 'not a finite number')
    if spec.min_value is not None and value < spec.min_value:
        raise _fail(spec, shown, 'below the minimum')
    if spec.max_value is not None and value > spec.max_value:
        raise _fail(spec, shown, 'above the maximum')
    return value


def validate(spec: ParamSpec, value: Any) -> Any:
    """Return the value (ints accepted for doubles, as floats) or raise ParameterValidationError."""
    if value is None:
        raise _fail(spec, value, 'no value given')
    if spec.type == 'double':
        return float(_check_number(spec, value, value))
    if spec.type == 'integer':
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(spec, value, 'expected an integer')
        return int(_check_number(spec, value, value))
    if spec.type == 'bool':
        if not isinstance(value, bool):
            raise _fail(spec, value, 'expected true or false')
        return value
    if spec.type == 'string':
        if not isinstance(value, str):
            raise _fail(spec, value, 'expected a string')
        if spec.choices and value not in spec.choices:
            raise _fail(spec, value, 'not an allowed choice')
        return value
    # arrays
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise _fail(spec, value, 'expected a list')
    if spec.length is not None and len(value) != spec.length:
        raise _fail(spec, value, f'has {len(value)} elements')
    if spec.type == 'double_array':
        return [float(_check_number(spec, v, value)) for v in value]
    if spec.type == 'integer_array':
        out = []
        for v in value:
            if isinstance(v, bool) or not isinstance(v, int):
                raise _fail(spec, value, 'expected integers')
            out.append(int(_check_number(spec, v, value)))
        return out
    for v in value:
        if not isinstance(v, str):
            raise _fail(spec, value, 'expected strings')
        if spec.choices and v not in spec.choices:
            raise _fail(spec, value, f'{v!r} is not an allowed choice')
    return list(value)


def resolve(specs: Iterable[ParamSpec], values: Mapping[str, Any]) -> dict[str, Any]:
    """Validate every spec's value from ``values``; a missing one is an error naming it."""
    resolved = {}
    for spec in specs:
        if spec.name not in values:
            raise ParameterValidationError(
                f"parameter '{spec.name}' has no value (allowed: {spec.allowed()}); "
                'set it in the params file or with -p')
        resolved[spec.name] = validate(spec, values[spec.name])
    return resolved
