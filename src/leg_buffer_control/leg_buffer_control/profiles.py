"""Hip (body + thigh) vertical velocity plans after touchdown, S(t) for 0 <= t <= duration.

Sign convention: z up, so the touchdown velocity v_r is NEGATIVE (falling) and each plan brings it
monotonically to zero. Every profile gives velocity S(t), acceleration S'(t), displacement
z(t) - z(0) (negative: the hip goes down), its ``duration`` and its ``stroke`` (the hip travel, a
positive distance). Before 0 a plan reads as its start, after ``duration`` as its end (hip at rest).
"""
from __future__ import annotations

import math
from dataclasses import dataclass


class HipProfile:
    """Base: subclasses implement the motion on [0, duration]."""

    touchdown_velocity: float
    duration: float

    def velocity(self, t: float) -> float:
        raise NotImplementedError

    def acceleration(self, t: float) -> float:
        raise NotImplementedError

    def displacement(self, t: float) -> float:
        raise NotImplementedError

    @property
    def stroke(self) -> float:
        return -self.displacement(self.duration)

    def peak_deceleration(self, samples: int = 2001) -> float:
        """Largest upward acceleration on [0, duration] (numerically)."""
        return max(self.acceleration(self.duration * i / (samples - 1)) for i in range(samples))


def _check_touchdown(velocity: float) -> float:
    velocity = float(velocity)
    if not math.isfinite(velocity) or velocity >= 0.0:
        raise ValueError(f'touchdown velocity must be negative (z up, falling), got {velocity}')
    return velocity


class CubicProfile(HipProfile):
    """The paper's cubic (Eq. 11): S(t) = a t³ + b t² + c t + d with
    S(0) = v_r, S'(0) = 0, S(T) = 0, S'(T) = a_end.

    Solving the four conditions: d = v_r, c = 0, a = a_end/T² + 2 v_r/T³, b = -3 v_r/T² - a_end/T.
    With T = 0.3 s and a_end = 3 m/s² this is Eq. 12: a = 100/3 + 2000/27 v_r, b = -(10 + 100/3 v_r).
    It is monotone (S' >= 0 on [0, T]) when v_r <= -a_end T / 2 (tested).
    """

    def __init__(self, touchdown_velocity: float, duration: float = 0.3, end_acceleration: float = 3.0):
        self.touchdown_velocity = _check_touchdown(touchdown_velocity)
        if duration <= 0.0:
            raise ValueError('duration must be positive')
        self.duration = float(duration)
        self.end_acceleration = float(end_acceleration)
        T, v = self.duration, self.touchdown_velocity
        self.a = self.end_acceleration / T ** 2 + 2.0 * v / T ** 3
        self.b = -3.0 * v / T ** 2 - self.end_acceleration / T
        self.c = 0.0
        self.d = v

    @property
    def coefficients(self) -> tuple[float, float, float, float]:
        """(a, b, c, d) of Eq. 11."""
        return self.a, self.b, self.c, self.d

    @property
    def is_monotone(self) -> bool:
        # S' = t (3 a t + 2 b) is linear in t after the factor t: check the end point.
        return self.b >= 0.0 and 3.0 * self.a * self.duration + 2.0 * self.b >= 0.0

    def velocity(self, t: float) -> float:
        if t <= 0.0:
            return self.d
        if t >= self.duration:
            return 0.0
        return ((self.a * t + self.b) * t) * t + self.d

    def acceleration(self, t: float) -> float:
        if t < 0.0 or t > self.duration:
            return 0.0
        return (3.0 * self.a * t + 2.0 * self.b) * t

    def displacement(self, t: float) -> float:
        t = min(max(t, 0.0), self.duration)
        return ((self.a / 4.0 * t + self.b / 3.0) * t * t + self.d) * t


class SigmoidProfile(HipProfile):
    """The bench variant: an S-shaped (logistic) deceleration of the HIP velocity.

    S(t) = v_r (1 - n(t)), n(t) = (s(t) - s(0)) / (s(T) - s(0)), s(t) = 1 / (1 + exp(-k (t/T - 1/2))).
    ``steepness`` k sets how sharp the S is (k -> 0: linear ramp; large k: a step at T/2).
    Applied to the knee rate instead (as on the paper's bench) it over-retracts the leg, because the
    knee rate that keeps the foot pinned changes with the pose; so it is planned for the hip here.
    """

    def __init__(self, touchdown_velocity: float, duration: float = 0.3, steepness: float = 10.0):
        self.touchdown_velocity = _check_touchdown(touchdown_velocity)
        if duration <= 0.0 or steepness <= 0.0:
            raise ValueError('duration and steepness must be positive')
        self.duration = float(duration)
        self.steepness = float(steepness)
        self._s0 = self._logistic(0.0)
        self._span = self._logistic(self.duration) - self._s0
        self._softplus0 = self._softplus(0.0)

    def _logistic(self, t: float) -> float:
        return 1.0 / (1.0 + math.exp(-self.steepness * (t / self.duration - 0.5)))

    def _softplus(self, t: float) -> float:
        # ∫ s dt = (T/k) ln(1 + exp(k (t/T - 1/2)))
        z = self.steepness * (t / self.duration - 0.5)
        value = z + math.log1p(math.exp(-z)) if z > 0.0 else math.log1p(math.exp(z))
        return self.duration / self.steepness * value

    def velocity(self, t: float) -> float:
        if t <= 0.0:
            return self.touchdown_velocity
        if t >= self.duration:
            return 0.0
        return self.touchdown_velocity * (1.0 - (self._logistic(t) - self._s0) / self._span)

    def acceleration(self, t: float) -> float:
        if t < 0.0 or t > self.duration:
            return 0.0
        s = self._logistic(t)
        return -self.touchdown_velocity * self.steepness / self.duration * s * (1.0 - s) / self._span

    def displacement(self, t: float) -> float:
        t = min(max(t, 0.0), self.duration)
        integral_n = (self._softplus(t) - self._softplus0 - self._s0 * t) / self._span
        return self.touchdown_velocity * (t - integral_n)


@dataclass(frozen=True)
class _JerkSegment:
    start: float
    acceleration: float
    jerk: float
    velocity: float
    displacement: float


class MinPeakForceProfile(HipProfile):
    """The planner that minimises the peak contact force for a given hip stroke.

    The contact force on the hip mass m is m (g + a(t)); its peak is smallest when the upward
    acceleration a(t) is CONSTANT, a = v_r² / (2 d), using the whole available stroke d (the lower
    bound W + m v_r² / (2 d)). A step in a(t) would ring the foot's contact spring, so a(t) rises
    and falls with constant jerk over ``ramp_time``/``end_ramp_time`` (a trapezoid). For an
    undamped contact of natural period T_n a ramp lasting T_n leaves no residual oscillation.

    Given the ramps, the plateau length follows from the stroke: the hip travel of any deceleration
    pulse that stops v_r is |v_r| times the pulse's time centroid, d = |v_r| t̄, which is a quadratic
    in the plateau length. If the stroke is too short for the ramps they are shortened together.
    """

    def __init__(self, touchdown_velocity: float, stroke: float, ramp_time: float = 0.03,
                 end_ramp_time: float | None = None):
        self.touchdown_velocity = _check_touchdown(touchdown_velocity)
        if not stroke > 0.0:
            raise ValueError(f'stroke must be positive, got {stroke}')
        if ramp_time < 0.0 or (end_ramp_time is not None and end_ramp_time < 0.0):
            raise ValueError('ramp times must not be negative')
        speed = -self.touchdown_velocity
        centroid = float(stroke) / speed
        t1 = float(ramp_time)
        t3 = float(ramp_time if end_ramp_time is None else end_ramp_time)
        plateau = self._plateau(t1, t3, centroid)
        if plateau is None:
            # The pulse with no plateau has its centroid at (2 t1² + 3 t1 t3 + t3²) / (3 (t1 + t3)),
            # linear in a common scale of (t1, t3): shrink both to hit the required centroid.
            scale = centroid / self._centroid(t1, t3, 0.0)
            t1, t3, plateau = t1 * scale, t3 * scale, 0.0
        self.ramp_time, self.end_ramp_time, self.plateau_time = t1, t3, plateau
        self.duration = t1 + plateau + t3
        self.peak_acceleration = speed / (t1 / 2.0 + plateau + t3 / 2.0)
        self._segments = self._build(t1, plateau, t3)

    @staticmethod
    def _centroid(t1: float, t3: float, t2: float) -> float:
        area = t1 / 2.0 + t2 + t3 / 2.0
        moment = t1 * t1 / 3.0 + t2 * (t1 + t2 / 2.0) + t3 / 2.0 * (t1 + t2 + t3 / 3.0)
        return moment / area

    @staticmethod
    def _plateau(t1: float, t3: float, centroid: float) -> float | None:
        # moment - centroid * area = 0, quadratic in the plateau t2.
        b = t1 + t3 / 2.0 - centroid
        c = t1 * t1 / 3.0 + t1 * t3 / 2.0 + t3 * t3 / 6.0 - centroid * (t1 + t3) / 2.0
        discriminant = b * b - 2.0 * c
        if discriminant < 0.0:
            return None
        root = -b + math.sqrt(discriminant)
        return root if root >= 0.0 else None

    def _build(self, t1: float, t2: float, t3: float) -> list[_JerkSegment]:
        peak = self.peak_acceleration
        pieces = [(t1, 0.0, peak / t1 if t1 > 0 else 0.0), (t2, peak, 0.0),
                  (t3, peak, -peak / t3 if t3 > 0 else 0.0)]
        segments, start, v, x = [], 0.0, self.touchdown_velocity, 0.0
        for length, a0, jerk in pieces:
            if length <= 0.0:
                continue
            segments.append(_JerkSegment(start, a0, jerk, v, x))
            v, x = (v + a0 * length + jerk * length ** 2 / 2.0,
                    x + v * length + a0 * length ** 2 / 2.0 + jerk * length ** 3 / 6.0)
            start += length
        return segments

    def _segment(self, t: float) -> tuple[_JerkSegment, float]:
        chosen = self._segments[0]
        for segment in self._segments:
            if t >= segment.start:
                chosen = segment
        return chosen, t - chosen.start

    @property
    def jerk(self) -> float:
        """Jerk of the start ramp (m/s³)."""
        return self.peak_acceleration / self.ramp_time if self.ramp_time > 0 else math.inf

    def velocity(self, t: float) -> float:
        if t <= 0.0:
            return self.touchdown_velocity
        if t >= self.duration:
            return 0.0
        s, u = self._segment(t)
        return s.velocity + s.acceleration * u + s.jerk * u * u / 2.0

    def acceleration(self, t: float) -> float:
        if t < 0.0 or t > self.duration:
            return 0.0
        s, u = self._segment(t)
        return s.acceleration + s.jerk * u

    def displacement(self, t: float) -> float:
        t = min(max(t, 0.0), self.duration)
        s, u = self._segment(t)
        return s.displacement + s.velocity * u + s.acceleration * u * u / 2.0 + s.jerk * u ** 3 / 6.0


def constant_deceleration_bound(mass: float, gravity: float, touchdown_speed: float,
                                stroke: float) -> float:
    """Smallest possible peak force stopping ``mass`` from ``touchdown_speed`` within ``stroke``:
    W + m v² / (2 d) (constant deceleration; any other pulse of the same stroke peaks higher)."""
    return mass * gravity + mass * touchdown_speed ** 2 / (2.0 * stroke)
