"""The one entry point shape every node uses (``ros2 run`` and the console script alike).

* ``--ros-args`` are parsed by ``rclpy.init``;
* a bad parameter or params file stops the node before anything is published: the message names the
  parameter and its allowed range, or the params file and line (a file rcl cannot read is checked
  before ``rclpy.init``, which would raise its C error stack), exit code 2; a params file section for
  no node of the project (a misspelled node name) is warned about, naming the file and line;
* SIGINT (KeyboardInterrupt) and SIGTERM (ExternalShutdownException) end the spin cleanly, between two
  callbacks (``stop_signals``), and run the node's ``on_shutdown()`` (leave motor mode, close the bag, ...), exit code 0.
* SingleThreadedExecutor only: the MultiThreadedExecutor drops messages at kHz rates (rclpy#1223).
* A composition (``leg_buffer_stack``: several nodes, one loop) is run the same way: the factory's object
  lists its nodes in ``nodes``, has its own ``spin(executor)``, installs the stop signals on one of its
  nodes, and ``destroy_node()`` destroys them all.
"""
from __future__ import annotations

import os
import re
import sys
from typing import Callable

import rclpy
import rclpy.logging
from rclpy._rclpy_pybind11 import RCLError, UnknownROSArgsError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from .param_spec import ParameterValidationError
from .params_file import ParamsFileError, known_sections, unknown_entries
from .ros_arguments import check_ros_args
from .stop_signals import install_stop_signals
from .sros2 import enclave_args

EXIT_BAD_PARAMETER = 2


def _snake_case(name: str) -> str:
    return re.sub(r'(?<!^)(?=[A-Z])', '_', name).lower()


class RosArgumentsError(ParamsFileError):
    """ROS arguments that rcl refused (the text is rcl's)."""


def init_ros(name: str, argv: list[str]) -> None:
    """``rclpy.init(argv)`` after checking its parameters and params files the way the nodes' own
    values are checked (ParamsFileError names the argument or the file and line), then a warning for
    each params file section that no node of the project reads."""
    parsed = check_ros_args(argv)
    try:
        rclpy.init(args=argv)
    except UnknownROSArgsError as error:
        raise RosArgumentsError(f'unknown ROS arguments {error}') from None
    except RCLError as error:     # what the checks above do not catch: rcl's own YAML rules
        text = re.sub(r',? at /\S+:\d+', '', ' '.join(str(error).split()))   # rcl's C source positions
        raise RosArgumentsError(f'the ROS arguments were refused: {text}') from None
    if parsed.params_files:
        logger = rclpy.logging.get_logger(parsed.node_name or name)
        try:
            known = known_sections()
        except ParamsFileError:
            return                # an installation without config/ refuses elsewhere, naming it
        known.setdefault(parsed.node_name or name, set())
        for path in parsed.params_files:
            for problem in unknown_entries(path, known, sections_only=True):
                logger.warning(f'{problem}: ignored')


def refuse(name: str, error: Exception) -> int:
    print(f'[{name}] refusing to start: {error}', file=sys.stderr, flush=True)
    return EXIT_BAD_PARAMETER


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    name = getattr(factory, 'NODE_NAME', None) or _snake_case(getattr(factory, '__name__', 'node'))
    # With ROS_SECURITY_ENABLE=true every node takes its own SROS2 enclave (docs/reliability.md).
    try:
        init_ros(name, [*(sys.argv if args is None else args), *enclave_args(name, os.environ)])
    except ParamsFileError as error:
        rclpy.try_shutdown()
        return refuse(name, error)
    node = None
    try:
        try:
            node = factory()
        except (ParameterValidationError, ParamsFileError) as error:
            return refuse(name, error)
        members = getattr(node, 'nodes', None)
        if members is None:
            # SIGINT/SIGTERM end the spin between two callbacks: a KeyboardInterrupt raised inside rclpy's
            # take (pybind11) surfaced as "RuntimeError: Unable to convert call argument" with a traceback.
            install_stop_signals(node)
        executor = SingleThreadedExecutor()
        for member in members or (node,):
            executor.add_node(member)
        try:
            spin = getattr(node, 'spin', None)     # a node with a loop of its own (realtime pacing)
            spin(executor) if spin is not None else executor.spin()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except RCLError:
            # SIGTERM shuts the context down from the signal handler; if that lands while the
            # executor is busy between two waits (a recorder draining a 1 kHz trial), the next
            # wait set fails with "context is not valid" instead of ExternalShutdownException.
            if rclpy.ok():
                raise
        return 0
    finally:
        if node is not None:
            hook = getattr(node, 'on_shutdown', None)
            if hook is not None:
                hook()
            node.destroy_node()
        rclpy.try_shutdown()


def make_main(factory: Callable[[], Node]) -> Callable[[], None]:
    """``main`` for a console script / ros2 run executable."""
    def main(args: list[str] | None = None) -> None:
        sys.exit(run_node(factory, args if args is not None else sys.argv))
    return main
