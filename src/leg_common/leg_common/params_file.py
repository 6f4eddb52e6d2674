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
USE_SIM_TIME = 'use_sim_time'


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


def _read_text(path: str | os.PathLike) -> str:
    try:
        with open(path, encoding='utf-8') as stream:
            return stream.read()
    except OSError as error:
        raise ParamsFileError(f'cannot read params file {path}: {error.strerror}') from error
    except UnicodeDecodeError as error:
        line = error.object[:error.start].count(b'\n') + 1
        raise ParamsFileError(f'params file {path}, line {line}: not UTF-8 text (byte '
                              f'0x{error.object[error.start]:02x})') from error


def _yaml_error(path, error: yaml.YAMLError, text: str = '') -> ParamsFileError:
    """The parser's complaint with the file, line and column it points at."""
    mark = getattr(error, 'problem_mark', None) or getattr(error, 'context_mark', None)
    problem = getattr(error, 'problem', None) or str(error)
    where = f', line {mark.line + 1}, column {mark.column + 1}' if mark is not None else ''
    lines = text.splitlines()
    tab = mark is not None and mark.line < len(lines) and '\t' in lines[mark.line][:mark.column + 1]
    return ParamsFileError(f'params file {path}{where}: not valid YAML: {problem}'
                           + (' (a tab: YAML indents with spaces only)' if tab else ''))


def _kind(node: yaml.Node) -> str:
    if isinstance(node, yaml.SequenceNode):
        return 'a list'
    if isinstance(node, yaml.MappingNode):
        return 'a mapping'
    return f'the value {node.value!r}'


def _compose(path, text: str) -> yaml.Node | None:
    try:
        return yaml.compose(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))
    except yaml.YAMLError as error:
        raise _yaml_error(path, error, text) from error


def _shape_error(path, text: str) -> ParamsFileError:
    """Why a document that parsed is not a params file, with the line (from the node tree's marks)."""
    root = _compose(path, text)
    if not isinstance(root, yaml.MappingNode):
        return ParamsFileError(f'params file {path}, line {root.start_mark.line + 1}: the top level must map '
                               f'node names to ros__parameters, found {_kind(root)}')
    for key, body in root.value:
        line = key.start_mark.line + 1
        if not isinstance(body, yaml.MappingNode):
            return ParamsFileError(f"params file {path}, line {line}: section '{key.value}' must be a "
                                   f'mapping with ros__parameters, found {_kind(body)}')
        inner = {k.value: v for k, v in body.value}
        if 'ros__parameters' not in inner:
            return ParamsFileError(f"params file {path}, line {line}: section '{key.value}' has no "
                                   "'ros__parameters' mapping")
        params = inner['ros__parameters']
        if not (isinstance(params, yaml.MappingNode)
                or isinstance(params, yaml.ScalarNode) and params.tag.endswith(':null')):
            return ParamsFileError(f"params file {path}, line {params.start_mark.line + 1}: "
                                   f"'{key.value}.ros__parameters' must be a mapping, found {_kind(params)}")
    return ParamsFileError(f'params file {path}: not a params file')


_PARSED: dict[bytes, dict[str, dict[str, Any]]] = {}   # digest of the file's text -> its sections
_PARSED_LIMIT = 256


def load_params_file(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """Return ``{node_key: {dotted_param: value}}`` for one params file (a copy the caller may change).

    Every error names the file and, where there is one, the line (ParamsFileError). Each content is
    parsed once per process (keyed by its text, so a rewritten file is read again): a sweep reads the
    same config files for every one of its trials.
    """
    text = _read_text(path)
    key = hashlib.sha1(text.encode('utf-8')).digest()
    if key not in _PARSED:
        if len(_PARSED) >= _PARSED_LIMIT:
            _PARSED.clear()
        _PARSED[key] = _parse_params_file(path, text)
    return copy.deepcopy(_PARSED[key])


def _parse_params_file(path: str | os.PathLike, text: str) -> dict[str, dict[str, Any]]:
    try:
        # libyaml's parser when PyYAML has it: the same documents, ~10 x faster
        document = yaml.load(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))
    except yaml.YAMLError as error:
        raise _yaml_error(path, error, text) from error
    if document is None:
        return {}
    if not isinstance(document, Mapping):
        raise _shape_error(path, text)
    sections: dict[str, dict[str, Any]] = {}
    for node_key, body in document.items():
        if not isinstance(body, Mapping) or 'ros__parameters' not in body:
            raise _shape_error(path, text)
        params = body['ros__parameters'] or {}
        if not isinstance(params, Mapping):
            raise _shape_error(path, text)
        sections[str(node_key)] = flatten(params)
    return sections


def section_lines(path: str | os.PathLike) -> dict[str, int]:
    """``{node_key: line}`` of a params file that loads (for messages naming a section)."""
    root = _compose(path, _read_text(path))
    if not isinstance(root, yaml.MappingNode):
        return {}
    return {str(key.value): key.start_mark.line + 1 for key, _ in root.value}


def is_wildcard(node_key: str) -> bool:
    return node_key in WILDCARD_KEYS or '*' in node_key


def section_node_name(node_key: str) -> str:
    """The node a section is for (``/ns/my_node`` -> ``my_node``)."""
    return node_key.strip('/').rsplit('/', 1)[-1]


def known_sections() -> dict[str, set[str]]:
    """``{node_name: parameter names}`` of every node the installed config files configure; the
    wildcard sections' names are in every node's set (they are shared)."""
    nodes: dict[str, set[str]] = {}
    shared: set[str] = set()
    for name in sorted(os.listdir(config_dir())):
        if not name.endswith('.yaml'):
            continue
        for node_key, params in load_params_file(os.path.join(config_dir(), name)).items():
            if is_wildcard(node_key):
                shared.update(params)
            else:
                nodes.setdefault(section_node_name(node_key), set()).update(params)
    return {node: names | shared for node, names in nodes.items()}


def unknown_entries(path: str | os.PathLike, known: Mapping[str, Iterable[str]],
                    sections_only: bool = False) -> list[str]:
    """What in one params file no node would use: sections for a node that ``known`` does not name
    (a misspelled ``buffer_controler:``) and, unless ``sections_only``, parameter names that the
    section's node does not have (a wildcard section's: that no node has).

    ``known`` maps node names to their parameter names (``known_sections()``). Each entry names the
    file and the line of the section.
    """
    import difflib

    known = {node: set(names) for node, names in known.items()}
    every = set().union(*known.values()) if known else set()
    sections = load_params_file(path)
    lines = section_lines(path) if sections else {}
    problems = []
    for node_key, params in sections.items():
        where = f'params file {path}, line {lines.get(node_key, "?")}'
        if is_wildcard(node_key):
            node, allowed = 'any node', every
        else:
            node = section_node_name(node_key)
            if node not in known:
                close = difflib.get_close_matches(node, known, n=1)
                problems.append(f"{where}: section '{node_key}' is for no node of this project"
                                + (f" (did you mean '{close[0]}'?)" if close
                                   else f" (nodes: {', '.join(sorted(known))})"))
                continue
            allowed = known[node]
        if sections_only:
            continue
        for name in sorted(set(params) - allowed - {USE_SIM_TIME}):
            close = difflib.get_close_matches(name, allowed, n=1)
            problems.append(f"{where}: '{name}' in section '{node_key}' is not a parameter of {node}"
                            + (f" (did you mean '{close[0]}'?)" if close else ''))
    return problems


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
