"""SIGINT/SIGTERM that end a node's spin between two callbacks (rclpy nodes that must not lose work).

Python raises KeyboardInterrupt at whatever bytecode runs when SIGINT arrives, which can be after the
executor took a message from DDS and before the callback used it (a recorder would lose it), and
rclpy's SIGTERM handler shuts the context down under the executor, which can fail the next wait set
with an RCLError (exit code 1) instead of a clean ExternalShutdownException. ``install_stop_signals``
makes both only trigger a guard condition; its callback, run by the executor between two callbacks,
ends the spin, and ``leg_common.node_main`` then runs the node's ``on_shutdown()``.

Replacing rclpy's C signal handler also removes what woke the executor's wait: a Python handler runs
only when the main thread is back in the interpreter, and a node with nothing due (no timer, no
message) would wait forever. A steady 10 Hz no-op timer bounds that wait, so a stop takes <= 0.1 s.
"""
from __future__ import annotations

import signal

from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException

# The longest a stop waits for an idle executor to come back to the interpreter (see above).
WAKE_PERIOD = 0.1   # [s]


def install_stop_signals(node) -> None:
    state = {'signal': None}

    def stop_spinning() -> None:
        if state['signal'] == signal.SIGINT:
            raise KeyboardInterrupt
        raise ExternalShutdownException()

    guard = node.create_guard_condition(stop_spinning)
    node.create_timer(WAKE_PERIOD, lambda: None, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def request_stop(signum, frame):
        state['signal'] = signum
        guard.trigger()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, request_stop)
