"""A node clock's time without building an rclpy ``Time`` on every read.

``rclpy.clock.Clock.now()`` locks the clock handle, reads it and builds a ``Time`` object: 60 µs on an
idle core here, over 200 µs under load — and the hot loop read it three times per sample and once per
wake-up (leg_buffer_stack's profile: the largest single cost after DDS publish). When the clock is the
system clock (``ROS_TIME`` with no sim-time override, or ``SYSTEM_TIME``) rcl reads exactly
``CLOCK_REALTIME``, so ``time.time_ns()`` gives the same value for ~1 µs; ``STEADY_TIME`` is
``CLOCK_MONOTONIC`` (``time.monotonic_ns()``). Under sim time (the override active) it falls back to
the clock itself. Whether the override is active is re-read every ``REFRESH`` seconds (it changes only
when ``use_sim_time`` is set, at start-up in practice).
"""
from __future__ import annotations

import time

from rclpy.clock import ClockType

REFRESH = 0.05      # [s] between re-reads of the sim-time override


class FastClock:
    def __init__(self, clock):
        self._clock = clock
        self._checked = -1.0
        self._sim = False
        self._read = clock_reader(clock)

    def now_ns(self) -> int:
        self._refresh()
        return self._read()

    @property
    def is_sim_time(self) -> bool:
        """The sim-time override is active (as of the last ``REFRESH``)."""
        self._refresh()
        return self._sim

    def _refresh(self) -> None:
        checked = time.monotonic()
        if checked - self._checked > REFRESH:
            self._checked = checked
            self._read = clock_reader(self._clock)
            self._sim = self._clock.clock_type == ClockType.ROS_TIME and self._clock.ros_time_is_active

    def now_s(self) -> float:
        return self.now_ns() * 1e-9


def clock_reader(clock):
    """The cheapest function returning ``clock``'s present time in ns (see the module doc)."""
    kind = clock.clock_type
    if kind == ClockType.SYSTEM_TIME or (kind == ClockType.ROS_TIME and not clock.ros_time_is_active):
        return time.time_ns
    if kind == ClockType.STEADY_TIME:
        return time.monotonic_ns
    return lambda: clock.now().nanoseconds
