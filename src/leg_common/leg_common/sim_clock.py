"""Stamping samples with sim time without racing /clock (rclpy; used by nodes that stamp messages).

Under ``use_sim_time`` a node's clock is set by rclpy's /clock subscription. The sim bridge publishes
step k's /clock before step k's sensor messages, but they are different topics: the executor can run
the sensor callback before the clock callback of the same step, and the message then carries the
previous step's time (a duplicated stamp, and a gap after it). ``MonotonicStamper.now()`` takes any
/clock message DDS already holds before giving a stamp that would not advance, and waits briefly for
the step's /clock when none has arrived yet.
"""
from __future__ import annotations

import time

from rclpy.time import Time

CLOCK_WAIT = 0.005      # [s wall] longest wait for the step's /clock before stamping with the old time


class MonotonicStamper:
    def __init__(self, node, wait: float = CLOCK_WAIT):
        self._node = node
        self._wait = wait
        self._last_ns: int | None = None

    def _take_pending_clock(self) -> bool:
        source = getattr(self._node, '_time_source', None)
        subscription = getattr(source, '_clock_sub', None)
        if subscription is None:
            return False
        taken = False
        while True:
            try:
                with subscription.handle:
                    message = subscription.handle.take_message(subscription.msg_type, False)
            except Exception:  # noqa: BLE001 - subscription gone (shutting down)
                return taken
            if message is None:
                return taken
            source.clock_callback(message[0])
            taken = True

    def now(self) -> Time:
        """The node clock's time, later than the previous stamp whenever /clock allows it."""
        clock = self._node.get_clock()
        stamp = clock.now()
        if self._last_ns is not None and stamp.nanoseconds <= self._last_ns and clock.ros_time_is_active:
            deadline = time.monotonic() + self._wait
            while True:
                self._take_pending_clock()
                stamp = clock.now()
                if stamp.nanoseconds > self._last_ns or time.monotonic() >= deadline:
                    break
                time.sleep(0.0001)
        self._last_ns = stamp.nanoseconds
        return stamp
