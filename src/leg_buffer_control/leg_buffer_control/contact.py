"""Touchdown detection from the foot's axial force, free-fall detection from the IMU, and the
touchdown speed estimate. Plain Python on sample stamps (no wall clock), so replays are exact.

The detectors take their settings group of the controller's configuration (``config.contact``,
``config.free_fall``: the spec in parameters.py, which also checks release < force threshold).
"""
from __future__ import annotations

import math


class ContactDetector:
    """One touchdown per arming: force threshold with hysteresis and debounce, optional rate trigger.

    The detector is ready only after it has seen the foot unloaded (below ``release_threshold``),
    so a leg standing on the ground when armed does not trigger; after a touchdown it latches until
    ``reset()``, so a bounce (load falling and rising again) never triggers a second time.
    ``in_contact`` follows the load with hysteresis for monitoring.
    """

    def __init__(self, settings):
        # settings: force_threshold, release_threshold (< force_threshold), debounce_samples,
        # force_rate_threshold (0 disables), force_rate_min_force
        self.settings = settings
        self.reset()

    def reset(self) -> None:
        self.ready = False
        self.touchdown_time: float | None = None
        self.in_contact = False
        self._above = 0
        self._last: tuple[float, float] | None = None

    @property
    def triggered(self) -> bool:
        return self.touchdown_time is not None

    def update(self, t: float, force: float) -> bool:
        """Feed one sample; True exactly on the sample that detects the touchdown."""
        s = self.settings
        rate = 0.0
        if self._last is not None and t > self._last[0]:
            rate = (force - self._last[1]) / (t - self._last[0])
        self._last = (t, force)
        if force >= s.force_threshold:
            self._above += 1
            self.in_contact = True
        else:
            self._above = 0
            if force < s.release_threshold:
                self.in_contact = False
                self.ready = True
        if not self.ready or self.triggered:
            return False
        by_level = self._above >= s.debounce_samples
        by_rate = (s.force_rate_threshold > 0.0 and rate >= s.force_rate_threshold
                   and force >= s.force_rate_min_force)
        if by_level or by_rate:
            self.touchdown_time = t
            return True
        return False


class FreeFallDetector:
    """Free fall: the accelerometer's specific force |a| stays well below g for ``min_duration``.

    ``fall_start`` is the stamp of the first sample of the run, so the fall time includes the
    confirmation delay. A sample above the threshold before confirmation restarts the run.
    """

    def __init__(self, settings):
        # settings: acceleration_threshold, min_duration
        self.settings = settings
        self.reset()

    def reset(self) -> None:
        self.fall_start: float | None = None
        self.confirmed = False

    def update(self, t: float, acceleration) -> bool:
        """Feed one IMU sample; True on the sample that confirms free fall."""
        magnitude = math.sqrt(sum(float(a) * float(a) for a in acceleration))
        if magnitude < self.settings.acceleration_threshold:
            if self.fall_start is None:
                self.fall_start = t
            if not self.confirmed and t - self.fall_start >= self.settings.min_duration:
                self.confirmed = True
                return True
        elif not self.confirmed:
            self.fall_start = None
        return False


class TouchdownSpeedEstimator:
    """Vertical speed at touchdown: from the IMU during the fall, else from the drop height.

    During the fall the hip's vertical acceleration is a_z - g (the accelerometer reads specific
    force), so the speed gained is the integral of g - a_z from the fall start: g × fall time in a
    clean free fall, less if a rope or rail friction brakes the fall. Without an observed fall (armed
    by the service) the fallback is sqrt(2 g h) for the configured drop height.
    """

    def __init__(self, gravity: float, drop_height: float, min_speed: float, max_speed: float):
        self.gravity = float(gravity)
        self.drop_height = float(drop_height)
        self.min_speed = float(min_speed)
        self.max_speed = float(max_speed)
        self.reset()

    def reset(self) -> None:
        self._start: float | None = None
        self._last_t: float | None = None
        self._last_deficit = 0.0
        self._speed = 0.0

    def start_fall(self, t_start: float) -> None:
        self._start = t_start
        self._last_t = t_start
        self._last_deficit = self.gravity
        self._speed = 0.0

    def update(self, t: float, vertical_acceleration: float) -> None:
        """Integrate one IMU sample (trapezoid) once the fall has started."""
        if self._start is None or self._last_t is None or t <= self._last_t:
            return
        deficit = self.gravity - float(vertical_acceleration)
        self._speed += 0.5 * (deficit + self._last_deficit) * (t - self._last_t)
        self._last_t, self._last_deficit = t, deficit

    @property
    def fallback_speed(self) -> float:
        return math.sqrt(2.0 * self.gravity * self.drop_height)

    def estimate(self, t_touchdown: float) -> tuple[float, str]:
        """(speed > 0, source) at touchdown; source is 'imu' or 'drop_height'."""
        if self._start is None or self._last_t is None:
            return self.fallback_estimate()
        # Samples between the last IMU reading and the touchdown: still falling at g - a_z.
        speed = self._speed + self._last_deficit * max(0.0, t_touchdown - self._last_t)
        return self.clamp(speed), 'imu'

    def fallback_estimate(self) -> tuple[float, str]:
        """(sqrt(2 g h) clamped, 'drop_height'): the estimate when no fall was observed."""
        return self.clamp(self.fallback_speed), 'drop_height'

    def clamp(self, speed: float) -> float:
        return min(self.max_speed, max(self.min_speed, speed))
