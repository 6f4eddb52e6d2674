"""Declarative parameter specs (the shape of generate_parameter_library), checked without rclpy.

One ``ParameterSet`` per node: every parameter once (name, type, unit, range or choices, read-only or
live, description) and the rules between parameters once, as named validators
(``less_than('contact.release_threshold', 'contact.force_threshold')``). The node path
(``leg_common.ros_params.declare_parameters``) and the pure path (``leg_common.config.load_config``)
both resolve values through it, so a bad value gets the same message everywhere: it names the
parameter and what is allowed.

Defaults: the installed ``config/*.yaml`` value is the default (the one place values live; users
override it with a params file or ``-p``). A spec carries no second copy; a test checks, key by key,
that every spec parameter has a YAML value and every YAML key has a spec.

The core receives ``ParameterSet.build(values)``: a nested frozen ``Config`` generated from the dotted
names (``config.contact.force_threshold``). Typed flat views shared by several packages
(``LegConfig``, ``SimConfig``) are filled by ``ParameterSet.view`` from each spec's ``field`` name.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator, Mapping, Sequence

import numpy as np

TYPES = ('double', 'integer', 'bool', 'string', 'double_array', 'integer_array', 'string_array')


class ParameterValidationError(ValueError):
    """A parameter value outside its type, range or choices, or breaking a rule between parameters."""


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
    live: bool = False                 # writable at run time (applied by the node at a safe point)
    field: str | None = None           # attribute in a flat view (default: the last dotted part)

    def __post_init__(self):
        if self.type not in TYPES:
            raise ValueError(f'ParamSpec {self.name}: unknown type {self.type}')

    @property
    def field_name(self) -> str:
        return self.field or self.name.rsplit('.', 1)[-1]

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
    # arrays (rclpy hands them over as array.array, a Sequence for our purpose)
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__') or not hasattr(value, '__iter__'):
        raise _fail(spec, value, 'expected a list')
    value = list(value)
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
    return value


# -- rules between parameters ---------------------------------------------------------------------
@dataclass(frozen=True)
class Validator:
    """A named rule over several parameters: ``check(values)`` returns None or the reason it fails."""
    name: str
    parameters: tuple[str, ...]
    check: Callable[[Mapping[str, Any]], str | None]

    def __call__(self, values: Mapping[str, Any]) -> None:
        reason = self.check(values)
        if reason is not None:
            raise ParameterValidationError(f'{reason}; rule {self.name}')


def _shown(values: Mapping[str, Any], name: str) -> str:
    return f"'{name}' = {values[name]!r}"


def _invalid(values: Mapping[str, Any], name: str, allowed: str, why: str = '') -> str:
    return f"parameter {_shown(values, name)} is invalid (allowed: {allowed}{', ' + why if why else ''})"


def less_than(low: str, high: str, why: str = '') -> Validator:
    """``values[low] < values[high]`` (element-wise for arrays)."""
    def check(v):
        if np.all(np.asarray(v[low]) < np.asarray(v[high])):
            return None
        return _invalid(v, low, f'below {_shown(v, high)}', why)
    return Validator(f'less_than({low}, {high})', (low, high), check)


def not_greater(low: str, high: str, why: str = '') -> Validator:
    """``values[low] <= values[high]`` (element-wise for arrays)."""
    def check(v):
        if np.all(np.asarray(v[low]) <= np.asarray(v[high])):
            return None
        return _invalid(v, low, f'at most {_shown(v, high)}', why)
    return Validator(f'not_greater({low}, {high})', (low, high), check)


def within(name: str, low: str, high: str) -> Validator:
    """``values[low] <= values[name] <= values[high]`` (element-wise for arrays)."""
    def check(v):
        x = np.asarray(v[name])
        if np.all(np.asarray(v[low]) <= x) and np.all(x <= np.asarray(v[high])):
            return None
        return _invalid(v, name, f"within {_shown(v, low)} .. {_shown(v, high)}")
    return Validator(f'within({name}, {low}, {high})', (name, low, high), check)


def non_zero(name: str) -> Validator:
    return Validator(f'non_zero({name})', (name,),
                     lambda v: None if v[name] != 0 else _invalid(v, name, 'non-zero'))


def distinct(name: str, why: str = '') -> Validator:
    """Every element of the array ``values[name]`` once (names that index something)."""
    def check(v):
        seen, repeated = set(), []
        for item in v[name]:
            if item in seen and item not in repeated:
                repeated.append(item)
            seen.add(item)
        if not repeated:
            return None
        return _invalid(v, name, 'each element once',
                        f"{', '.join(repr(r) for r in repeated)} repeated" + (f'; {why}' if why else ''))
    return Validator(f'distinct({name})', (name,), check)


def rule(name: str, parameters: Sequence[str], check: Callable[[Mapping[str, Any]], str | None]) -> Validator:
    """A custom named rule (``check`` returns the reason, naming the parameter, or None)."""
    return Validator(name, tuple(parameters), check)


# -- the generated configuration ------------------------------------------------------------------
class Config:
    """A nested, frozen view of resolved values: ``Config.build({'a.b': 1}).a.b == 1``.

    Arrays become tuples (immutable). Plain attributes (no __getattr__), so the per-sample reads in
    the cores cost what a dataclass field costs.
    """

    def __init__(self, values: Mapping[str, Any], prefix: str = ''):
        groups: dict[str, dict[str, Any]] = {}
        for name, value in values.items():
            head, _, rest = name.partition('.')
            if rest:
                groups.setdefault(head, {})[rest] = value
            else:
                object.__setattr__(self, head, tuple(value) if isinstance(value, list) else value)
        for head, sub in groups.items():
            if head in self.__dict__:
                raise ValueError(f"parameter '{prefix}{head}' is both a value and a group")
            object.__setattr__(self, head, Config(sub, f'{prefix}{head}.'))
        object.__setattr__(self, '_prefix', prefix)

    def __setattr__(self, name, value):
        raise AttributeError(f'configuration is frozen (cannot set {self._prefix}{name})')

    def __delattr__(self, name):
        raise AttributeError('configuration is frozen')

    def as_dict(self) -> dict[str, Any]:
        """Back to dotted names."""
        out: dict[str, Any] = {}
        for key, value in self.__dict__.items():
            if key == '_prefix':
                continue
            if isinstance(value, Config):
                out.update({f'{key}.{k}': v for k, v in value.as_dict().items()})
            else:
                out[key] = value
        return out

    def __eq__(self, other):
        return isinstance(other, Config) and self.as_dict() == other.as_dict()

    def __hash__(self):
        return hash(tuple(sorted((k, repr(v)) for k, v in self.as_dict().items())))

    def __repr__(self):
        return f'Config({self.as_dict()!r})'


# -- the set of a node's parameters -----------------------------------------------------------------
class ParameterSet:
    """A node's parameters and the rules between them. Iterating yields the ``ParamSpec``s."""

    def __init__(self, params: Iterable[ParamSpec], validators: Iterable[Validator] = ()):
        self.params: tuple[ParamSpec, ...] = tuple(params)
        self.validators: tuple[Validator, ...] = tuple(validators)
        self.by_name: dict[str, ParamSpec] = {}
        for spec in self.params:
            if spec.name in self.by_name:
                raise ValueError(f"parameter '{spec.name}' is specified twice")
            self.by_name[spec.name] = spec
        for validator in self.validators:
            unknown = [n for n in validator.parameters if n not in self.by_name]
            if unknown:
                raise ValueError(f'rule {validator.name} names unknown parameters {unknown}')

    @classmethod
    def of(cls, specs: 'ParameterSet | Iterable[ParamSpec]') -> 'ParameterSet':
        return specs if isinstance(specs, ParameterSet) else cls(specs)

    def __add__(self, other: 'ParameterSet | Iterable[ParamSpec]') -> 'ParameterSet':
        other = ParameterSet.of(other)
        return ParameterSet(self.params + other.params, self.validators + other.validators)

    def read_only(self) -> 'ParameterSet':
        """The same set with nothing writable at run time (a node that cannot apply changes)."""
        return ParameterSet((dataclasses.replace(spec, live=False) for spec in self.params),
                            self.validators)

    def __iter__(self) -> Iterator[ParamSpec]:
        return iter(self.params)

    def __len__(self) -> int:
        return len(self.params)

    def __contains__(self, name: str) -> bool:
        return name in self.by_name

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.by_name)

    @property
    def live_names(self) -> tuple[str, ...]:
        return tuple(spec.name for spec in self.params if spec.live)

    def check_rules(self, values: Mapping[str, Any]) -> None:
        """Every rule whose parameters are all in ``values``."""
        for validator in self.validators:
            if all(name in values for name in validator.parameters):
                validator(values)

    def resolve(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """Validate every parameter's value from ``values`` and the rules between them.

        A missing value is an error naming it; extra keys are ignored.
        """
        resolved = {}
        for spec in self.params:
            if spec.name not in values:
                raise ParameterValidationError(
                    f"parameter '{spec.name}' has no value (allowed: {spec.allowed()}); "
                    'set it in the params file or with -p')
            resolved[spec.name] = validate(spec, values[spec.name])
        self.check_rules(resolved)
        return resolved

    def changed(self, current: Mapping[str, Any], changes: Mapping[str, Any]) -> dict[str, Any]:
        """``current`` with ``changes`` applied, each change and every rule validated."""
        merged = dict(current)
        for name, value in changes.items():
            spec = self.by_name.get(name)
            if spec is None:
                raise ParameterValidationError(f"parameter '{name}' is not a parameter of this node")
            merged[name] = validate(spec, value)
        self.check_rules(merged)
        return merged

    def config(self, values: Mapping[str, Any]) -> Config:
        """``build(resolve(values))``: checked, then the nested frozen configuration."""
        return self.build(self.resolve(values))

    def build(self, values: Mapping[str, Any]) -> Config:
        """The nested frozen configuration of this set's parameters (extra keys ignored)."""
        return Config({spec.name: values[spec.name] for spec in self.params})

    def view(self, values: Mapping[str, Any], cls: type):
        """Fill the frozen dataclass ``cls`` from this set's parameters, by each spec's field name.

        A field annotated ``np.ndarray`` gets a read-only float array, ``tuple`` a tuple.
        """
        fields = {f.name: f for f in dataclasses.fields(cls)}
        mapped = {spec.field_name: spec for spec in self.params}
        if set(fields) != set(mapped):
            raise TypeError(f'{cls.__name__} fields {sorted(set(fields) ^ set(mapped))} do not match '
                            'the parameter spec')
        kwargs = {}
        for name, field in fields.items():
            value = values[mapped[name].name]
            annotation = field.type if isinstance(field.type, str) else getattr(
                field.type, '__name__', str(field.type))
            if annotation.startswith(('np.ndarray', 'ndarray')):
                value = np.array(value, float)
                value.setflags(write=False)
            elif annotation.startswith('tuple'):
                value = tuple(value)
            kwargs[name] = value
        return cls(**kwargs)


def resolve(specs: 'ParameterSet | Iterable[ParamSpec]', values: Mapping[str, Any]) -> dict[str, Any]:
    """Validate every spec's value from ``values`` (and the set's rules); a missing one is an error."""
    return ParameterSet.of(specs).resolve(values)
