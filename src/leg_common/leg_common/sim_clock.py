"""Stamping samples with sim time without racing /clock (rclpy; used by nodes that stamp messages).

Under ``use_sim_time`` a node's clock is set by rclpy's /clock subscription (best effort, depth 1).
The sim bridge publishes step k's /clock before step k's sensor messages, but they are different
topics: the executor can run the sensor callback before the clock callback of the same step, and under
load the best-effort clock sample can even be dropped; the message then carries the previous step's
time (a duplicated stamp, and a gap after it). ``MonotonicStamper`` keeps its own RELIABLE /clock
subscription and, when a stamp would not advance, takes the /clock messages DDS already holds and waits
briefly for the step's one.
"""
from __future__ import annotations

import time

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rosgraph_msgs.msg import Clock

from .take import take_pending

CLOCK_WAIT = 0.02       # [s wall] longest wait for the step's /clock before stamping with the old time
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                       reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


class MonotonicStamper:
    def __init__(self, node, wait: float = CLOCK_WAIT):
        self._node = node
        self._wait = wait
        self._last_ns: int | None = None
        self._clock_ns: int | None = None       # newest /clock seen by this stamper
        self._subscription = node.create_subscription(Clock, '/clock', self._on_clock, CLOCK_QOS)

    def _on_clock(self, message: Clock) -> None:
        ns = message.clock.sec * 1_000_000_000 + message.clock.nanosec
        if self._clock_ns is None or ns > self._clock_ns:
            self._clock_ns = ns

    def _take_pending_clock(self) -> None:
        for message, _ in take_pending(self._subscription):
            self._on_clock(message)

    def _newest(self) -> int:
        ns = self._node.get_clock().now().nanoseconds
        return max(ns, self._clock_ns) if self._clock_ns is not None else ns

    def now(self) -> Time:
        """The node clock's time, later than the previous stamp whenever /clock allows it."""
        clock = self._node.get_clock()
        if not clock.ros_time_is_active:
            stamp = clock.now()
            self._last_ns = stamp.nanoseconds
            return stamp
        self._take_pending_clock()
        ns = self._newest()
        if self._last_ns is not None and ns <= self._last_ns:
            deadline = time.monotonic() + self._wait
            while ns <= self._last_ns and time.monotonic() < deadline:
                time.sleep(0.0001)
                self._take_pending_clock()
                ns = self._newest()
        self._last_ns = ns
        return Time(nanoseconds=ns, clock_type=clock.clock_type)
