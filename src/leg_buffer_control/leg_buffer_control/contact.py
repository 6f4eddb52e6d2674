"""Touchdown detection from the foot's axial force, free-fall detection from the IMU, and the
touchdown speed estimate. Plain Python on sample stamps (no wall clock), so replays are exact.

The detectors take their settings group of the controller's configuration (``config.contact``,
``config.free_fall``: the spec in parameters.py, which also checks release < force threshold).
"""
from __future__ import annotations

import math

from .stamps import exceeded, reached


class ContactDetector:
    """One touchdown per arming: force threshold with hysteresis and persistence, optional rate
    trigger, optional cross-check with the IMU deceleration or the joint motion.

    The detector is ready only after it has seen the foot unloaded (below ``release_threshold``),
    so a leg standing on the ground when armed does not trigger; after a touchdown it latches until
    ``reset()``, so a bounce (load falling and rising again) never triggers a second time.
    ``in_contact`` follows the load with hysteresis for monitoring.

    A *candidate* is ``debounce_samples`` consecutive samples at or above the threshold that also
    span ``persistence_time`` (or a rate trigger). With ``confirmation`` 'none' it is the touchdown.
    With 'imu' (or 'imu_or_joints') it becomes one only if, within ``confirmation_window`` of its
    first sample and while the load stays above the release level, the hip's specific force rose by
    ``imu_deceleration`` over its level before the candidate (a foot that takes load decelerates
    the leg: a_z - a_ref ≈ F / M), or (with 'imu_or_joints') a joint rate moved by
    ``joint_rate_change`` from its value before the candidate (the impact deflects the held joints).
    A load-cell glitch moves neither, so it is rejected (counted in ``rejected_candidates``) and the
    detector waits for the next candidate. With a confirmation, ``touchdown_time`` is the candidate's
    first loaded sample: the buffer's plan runs from there, so the confirmation delay is not added to
    the plan's timing (without one it is the detecting sample, as the debounce always did).
    """

    HISTORY = 0.1       # [s] of IMU and joint samples kept
    REFERENCE = 0.01    # [s] before a candidate: the IMU's mean over it is the reference level

    def __init__(self, settings):
        # settings: force_threshold, release_threshold (< force_threshold), debounce_samples,
        # force_rate_threshold (0 disables), force_rate_min_force, persistence_time,
        # confirmation ('none' | 'imu' | 'imu_or_joints'), confirmation_window, imu_deceleration,
        # joint_rate_change
        self.settings = settings
        self.rejected_candidates = 0
        self.reset()

    def reset(self) -> None:
        self.ready = False
        self.touchdown_time: float | None = None
        self.confirmed_time: float | None = None
        self.in_contact = False
        self._above = 0
        self._above_since: float | None = None
        self._last: tuple[float, float] | None = None
        self._candidate: float | None = None
        self._imu: list[tuple[float, float]] = []
        self._joints: list[tuple[float, tuple[float, float]]] = []
        self._imu_reference: float | None = None
        self._joint_reference: tuple[float, float] | None = None
        self._corroborated = False

    @property
    def triggered(self) -> bool:
        return self.touchdown_time is not None

    def _confirmation(self) -> str:
        return getattr(self.settings, 'confirmation', 'none')

    def observe_imu(self, t: float, vertical_specific_force: float) -> None:
        """The IMU's a_z (accelerometer convention, +g at rest, ~0 in free fall)."""
        if self._confirmation() == 'none':
            return
        a = float(vertical_specific_force)
        _keep(self._imu, (t, a), t - self.HISTORY)
        if (self._candidate is not None and self._imu_reference is not None
                and a - self._imu_reference >= self.settings.imu_deceleration):
            self._corroborated = True

    def observe_joints(self, t: float, velocity) -> None:
        """The measured joint rates [hip, knee] (rad/s)."""
        if self._confirmation() != 'imu_or_joints':
            return
        qd = (float(velocity[0]), float(velocity[1]))
        _keep(self._joints, (t, qd), t - self.HISTORY)
        if self._candidate is not None and self._joint_reference is not None and max(
                abs(qd[i] - self._joint_reference[i]) for i in range(2)) >= self.settings.joint_rate_change:
            self._corroborated = True

    def update(self, t: float, force: float) -> bool:
        """Feed one sample; True exactly on the sample that detects (confirms) the touchdown."""
        s = self.settings
        rate = 0.0
        if self._last is not None and t > self._last[0]:
            rate = (force - self._last[1]) / (t - self._last[0])
        self._last = (t, force)
        if force >= s.force_threshold:
            if self._above == 0:
                self._above_since = t
            self._above += 1
            self.in_contact = True
        else:
            self._above = 0
            self._above_since = None
            if force < s.release_threshold:
                self.in_contact = False
                self.ready = True
        if not self.ready or self.triggered:
            return False
        if self._candidate is not None:
            return self._check_candidate(t, force)
        persistence = getattr(s, 'persistence_time', 0.0)
        by_level = (self._above >= s.debounce_samples
                    and reached(t - self._above_since, persistence))
        by_rate = (s.force_rate_threshold > 0.0 and rate >= s.force_rate_threshold
                   and force >= s.force_rate_min_force)
        if not (by_level or by_rate):
            return False
        onset = self._above_since if by_level else t
        if self._confirmation() == 'none':
            self.touchdown_time = self.confirmed_time = t     # the detecting sample, as always
            return True
        self._open_candidate(onset)
        return self._check_candidate(t, force)

    def _open_candidate(self, onset: float) -> None:
        self._candidate = onset
        self._corroborated = False
        before = [a for (ti, a) in self._imu if onset - self.REFERENCE <= ti < onset]
        self._imu_reference = sum(before) / len(before) if before else None
        joints = [qd for (ti, qd) in self._joints if ti < onset]
        self._joint_reference = joints[-1] if joints else None
        # Samples at and after the onset already seen count as evidence.
        for ti, a in self._imu:
            if ti >= onset and self._imu_reference is not None and \
                    a - self._imu_reference >= self.settings.imu_deceleration:
                self._corroborated = True
        if self._confirmation() == 'imu_or_joints' and self._joint_reference is not None:
            for ti, qd in self._joints:
                if ti >= onset and max(abs(qd[i] - self._joint_reference[i]) for i in range(2)) \
                        >= self.settings.joint_rate_change:
                    self._corroborated = True

    def _check_candidate(self, t: float, force: float) -> bool:
        s = self.settings
        if self._corroborated:
            self.touchdown_time, self.confirmed_time = self._candidate, t
            self._candidate = None
            return True
        if force < s.release_threshold or exceeded(t - self._candidate, s.confirmation_window):
            self.rejected_candidates += 1        # a glitch: the leg did not feel it
            self._candidate = None
            self.ready = False                   # the next candidate needs the foot unloaded first
        return False


def _keep(history: list, item, oldest: float) -> None:
    history.append(item)
    while history and history[0][0] < oldest:
        history.pop(0)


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
            if not self.confirmed and reached(t - self.fall_start, self.settings.min_duration):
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
    def speed_so_far(self) -> float:
        """Speed gained since the fall started (m/s, >= 0; 0 before a fall was seen)."""
        return self._speed if self._start is not None else 0.0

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
