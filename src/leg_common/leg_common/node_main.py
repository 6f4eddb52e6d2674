"""The one entry point shape every node uses (``ros2 run`` and the console script alike).

* ``--ros-args`` are parsed by ``rclpy.init``;
* a bad parameter or params file stops the node before anything is published: the message names the
  parameter and its allowed range, exit code 2;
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
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from .param_spec import ParameterValidationError
from .params_file import ParamsFileError
from .stop_signals import install_stop_signals
from .sros2 import enclave_args

EXIT_BAD_PARAMETER = 2


def _snake_case(name: str) -> str:
    return re.sub(r'(?<!^)(?=[A-Z])', '_', name).lower()


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    name = getattr(factory, 'NODE_NAME', None) or _snake_case(getattr(factory, '__name__', 'node'))
    # With ROS_SECURITY_ENABLE=true every node takes its own SROS2 enclave (docs/reliability.md).
    rclpy.init(args=[*(sys.argv if args is None else args), *enclave_args(name, os.environ)])
    node = None
    try:
        try:
            node = factory()
        except (ParameterValidationError, ParamsFileError) as error:
            print(f'[{name}] refusing to start: {error}', file=sys.stderr, flush=True)
            return EXIT_BAD_PARAMETER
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
