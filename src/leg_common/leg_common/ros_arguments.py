"""The parameter part of a ROS command line (``--ros-args -p name:=value --params-file F``), checked
without rclpy.

rcl parses these itself, but a params file it cannot read, a ``-p`` without ``:=`` or a value that is
not YAML make ``rclpy.init`` raise an ``RCLError`` whose text is rcl's C error stack. Checking them
first gives the node's usual refusal instead: the file and line, or the argument, named (exit code 2).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import yaml

from .params_file import ParamsFileError, load_params_file

ROS_ARGS, END = '--ros-args', '--'
PARAM_FLAGS = ('-p', '--param')
PARAMS_FILE_FLAG = '--params-file'
# rcl's other flags that take a value (rcl/arguments.h); flags without a value need no entry.
FLAGS_WITH_VALUE = ('-r', '--remap', '-e', '--enclave', '--log-level', '--log-config-file',
                    '--log-file-name')


@dataclass
class RosArguments:
    own: list[str] = field(default_factory=list)             # the program's arguments (outside --ros-args)
    parameters: list[tuple[str, str]] = field(default_factory=list)   # (name, value text) of each -p
    params_files: list[str] = field(default_factory=list)
    node_name: str | None = None                              # -r __node:=NAME


def split_ros_args(argv: list[str]) -> RosArguments:
    """Split a command line into the program's own arguments and the ROS parameters and params files.

    Raises ParamsFileError for a ``-p`` or ``--params-file`` that rcl would refuse (no value, no
    ``:=``, an empty name, a value that is not YAML); the params files themselves are not read here.
    """
    parsed = RosArguments()
    i = 0
    while i < len(argv):
        if argv[i] != ROS_ARGS:
            parsed.own.append(argv[i])
            i += 1
            continue
        i += 1
        while i < len(argv) and argv[i] not in (END, ROS_ARGS):
            flag = argv[i]
            value = argv[i + 1] if i + 1 < len(argv) and argv[i + 1] not in (END, ROS_ARGS) else None
            if flag in PARAM_FLAGS or flag == PARAMS_FILE_FLAG or flag in FLAGS_WITH_VALUE:
                if value is None:
                    what = 'NAME:=VALUE' if flag in PARAM_FLAGS else 'a file' if flag == PARAMS_FILE_FLAG \
                        else 'a value'
                    raise ParamsFileError(f'{flag} at the end of the ROS arguments: expected {what} after it')
                if flag in PARAM_FLAGS:
                    parsed.parameters.append(_parameter(flag, value))
                elif flag == PARAMS_FILE_FLAG:
                    parsed.params_files.append(value)
                elif flag in ('-r', '--remap') and value.startswith('__node:='):
                    parsed.node_name = value.partition(':=')[2]
                i += 2
            else:
                i += 1
        if i < len(argv) and argv[i] == END:
            i += 1
    return parsed


def _parameter(flag: str, item: str) -> tuple[str, str]:
    name, sep, text = item.partition(':=')
    if not sep:
        raise ParamsFileError(f"{flag} {item!r}: expected NAME:=VALUE (e.g. {flag} {item or 'name'}:=VALUE)")
    if not name.strip() or any(c.isspace() for c in name):
        raise ParamsFileError(f"{flag} {item!r}: the parameter name is empty or has spaces")
    try:
        yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ParamsFileError(f"{flag} {item!r}: the value is not YAML "
                              f"({getattr(error, 'problem', None) or error})") from None
    return name, text


def check_ros_args(argv: list[str]) -> RosArguments:
    """``split_ros_args`` and every params file read: the first problem raises ParamsFileError naming
    the argument, or the file and line."""
    parsed = split_ros_args(argv)
    for path in parsed.params_files:
        if os.path.isdir(path):
            raise ParamsFileError(f'cannot read params file {path}: it is a directory')
        load_params_file(path)
    return parsed
