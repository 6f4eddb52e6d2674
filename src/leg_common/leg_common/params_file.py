"""Read ROS 2 params files (the ``config/*.yaml`` format) without rclpy.

The same files configure the nodes (``--ros-args --params-file``) and the pure cores (the rig, the
in-process trial path), so both see one set of values. A params file maps node names (or the ``/**``
wildcard) to ``ros__parameters``; nested mappings become dotted parameter names, as in ROS.
"""
from __future__ import annotations

import copy
import hashlib
import os
from typing import Any, Iterable, Mapping

import yaml

WILDCARD_KEYS = ('/**', '**')
CONFIG_PACKAGE = 'leg_common'


class ParamsFileError(ValueError):
    """A params file that cannot be read or does not have the params-file shape."""


def flatten(params: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested mappings -> dotted names (``{'a': {'b': 1}}`` -> ``{'a.b': 1}``)."""
    flat: dict[str, Any] = {}
    for key, value in params.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


_PARSED: dict[bytes, dict[str, dict[str, Any]]] = {}   # digest of the file's bytes -> its sections
_PARSED_LIMIT = 256


def load_params_file(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """Return ``{node_key: {dotted_param: value}}`` for one params file (a copy the caller may change).

    Each content is parsed once per process (keyed by its bytes, so a rewritten file is read again):
    a sweep reads the same config files for every one of its trials."""
    try:
        with open(path, 'rb') as stream:
            raw = stream.read()
    except OSError as error:
        raise ParamsFileError(f'cannot read params file {path}: {error.strerror}') from error
    key = hashlib.sha1(raw).digest()
    if key not in _PARSED:
        if len(_PARSED) >= _PARSED_LIMIT:
            _PARSED.clear()
        _PARSED[key] = _parse_params_file(path, raw)
    return copy.deepcopy(_PARSED[key])


def _parse_params_file(path: str | os.PathLike, raw: bytes) -> dict[str, dict[str, Any]]:
    try:
        # libyaml's parser when PyYAML has it: the same documents, ~10 x faster
        document = yaml.load(raw.decode('utf-8'), Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))
    except UnicodeDecodeError as error:
        raise ParamsFileError(f'params file {path} is not UTF-8 text: {error}') from error
    except yaml.YAMLError as error:
        raise ParamsFileError(f'params file {path} is not valid YAML: {error}') from error
    if document is None:
        return {}
    if not isinstance(document, Mapping):
        raise ParamsFileError(f'params file {path}: top level must map node names to ros__parameters')
    sections: dict[str, dict[str, Any]] = {}
    for node_key, body in document.items():
        if not isinstance(body, Mapping) or 'ros__parameters' not in body:
            raise ParamsFileError(
                f"params file {path}: section '{node_key}' has no 'ros__parameters' mapping")
        params = body['ros__parameters'] or {}
        if not isinstance(params, Mapping):
            raise ParamsFileError(f"params file {path}: '{node_key}.ros__parameters' must be a mapping")
        sections[str(node_key)] = flatten(params)
    return sections


def _matches(node_key: str, node_name: str) -> bool:
    key = node_key.lstrip('/')
    return node_key in WILDCARD_KEYS or key == node_name or key.endswith('/' + node_name)


def node_parameters(paths: Iterable[str | os.PathLike], node_name: str) -> dict[str, Any]:
    """Parameters for ``node_name`` from several files, later files and exact names winning."""
    merged: dict[str, Any] = {}
    for path in paths:
        sections = load_params_file(path)
        # Wildcard sections first, then the node's own section, so the specific value wins (as in ROS).
        for node_key in sorted(sections, key=lambda k: k not in WILDCARD_KEYS):
            if _matches(node_key, node_name):
                merged.update(sections[node_key])
    return merged


def config_dir() -> str:
    """The installed ``config/`` folder, found through the ament index (never the current directory)."""
    from ament_index_python.packages import get_package_share_directory

    return os.path.join(get_package_share_directory(CONFIG_PACKAGE), 'config')


def config_path(name: str) -> str:
    """Path of an installed config file, e.g. ``config_path('leg.yaml')``."""
    path = os.path.join(config_dir(), name)
    if not os.path.isfile(path):
        raise ParamsFileError(f'config file {name} is not installed in {config_dir()}')
    return path
