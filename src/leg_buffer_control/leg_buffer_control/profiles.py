"""Hip (body + thigh) vertical velocity plans after touchdown, S(t) for 0 <= t <= duration.

Sign convention: z up, so the touchdown velocity v_r is NEGATIVE (falling) and each plan brings it
monotonically to zero. Every profile gives velocity S(t), acceleration S'(t), displacement
z(t) - z(0) (negative: the hip goes down), its ``duration`` and its ``stroke`` (the hip travel, a
positive distance). Before 0 a plan reads as its start, after ``duration`` as its end (hip at rest).
"""
from __future__ import annotations

import math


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

    def state(self, t: float) -> tuple[float, float]:
        """(displacement, velocity) at ``t`` (one call for the controller's per-sample path)."""
        return self.displacement(t), self.velocity(t)

    @property
    def stroke(self) -> float:
        return -self.displacement(self.duration)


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
    S' = t (3 a t + 2 b), the bracket linear in t from 2 b at 0 to a_end / T at T: with a_end >= 0
    the plan is monotone (S' >= 0 on [0, T]) exactly when b >= 0, i.e. v_r <= -a_end T / 3 (tested).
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


_BLEND_MOMENT = 0.25 + 1.0 / math.pi ** 2      # ∫0^1 u b(u) du for b(u) = (1 - cos(pi u)) / 2


class MinPeakForceProfile(HipProfile):
    """The planner that minimises the peak contact force for a given hip stroke.

    Physics: the ground force F sets the motion of the leg's centre of mass (CoM),
    M z̈_cm = F - M g, and its peak over a stop from |v_r| within a CoM stroke d is smallest for a
    CONSTANT deceleration, F = W + M v_r² / (2 d). The joint rates only set the hip's (and so the
    CoM's) motion relative to the foot, while the foot pad (stiffness k, damping c) turns the foot's
    motion into force: F = k δ + c δ̇ for a pad compression δ. A Hunt-Crossley pad (the sim's
    default, F = k δ (1 + β δ̇)) is planned with its damping linearised at the plateau compression,
    c = k β δ_p = β F_p (``damping_per_force`` = β; exact on the plateau, where δ̇ = 0, and an
    overestimate while the pad is still filling). So the plan is made for δ(t):

    * start: δ = δ_p - (δ_p + β t) e^{-λt} with δ(0) = 0 and δ̇(0) = |v_r| (the foot arrives at
      full speed). The CoM rate relative to the foot, ṙ = ż_cm + δ̇, is then ZERO at touchdown:
      the joints start from rest (no velocity step for the knee motor) and spin up as the pad stops
      the foot. λ = |v_r| / δ_p (β = 0) is the fastest start without force overshoot;
      ``start_time_constant`` > 0 sets a slower λ (the force then overshoots the plateau);
    * plateau: δ = δ_p = F_p / k, a constant force F_p (constant CoM deceleration) with no ringing,
      since the pad's motion is planned rather than excited;
    * end: δ blends to the static δ_g = W / k with a raised cosine over ``end_ramp_time`` (force and
      its rate continuous).

    F_p and the plateau length come from two conditions, closed-form in the pulse's moments: the
    impulse ∫ (F - W) dt = M |v_r| stops the CoM, and ∫ t (F - W) dt = M d (the CoM travel of a
    stopping pulse is |v_r| times its time centroid) uses the stroke. F_p is found by bisection.
    The hip rate relative to the foot is S = ṙ / (dr/dh), through ``com_model``.
    """

    def __init__(self, touchdown_velocity: float, stroke: float, com_model, gravity: float,
                 contact_stiffness: float, contact_damping: float, end_ramp_time: float = 0.02,
                 start_time_constant: float = 0.0, damping_per_force: float = 0.0):
        self.touchdown_velocity = v = _check_touchdown(touchdown_velocity)
        if not stroke > 0.0:
            raise ValueError(f'stroke must be positive, got {stroke}')
        if (contact_stiffness <= 0.0 or contact_damping < 0.0 or end_ramp_time < 0.0
                or damping_per_force < 0.0):
            raise ValueError('contact stiffness must be positive, damping and ramp time not negative')
        self.com_model = com_model
        self.mass = M = float(com_model.total_mass)
        self.gravity = g = float(gravity)
        self.k, self.c = float(contact_stiffness), float(contact_damping)
        self._linear_damping, self.damping_per_force = self.c, float(damping_per_force)
        self.com_stroke = float(com_model.com_descent(stroke))
        self.start_time_constant = float(start_time_constant)
        self.weight = M * g
        self.delta_static = self.weight / self.k
        speed = -v
        t3 = float(end_ramp_time)
        for _ in range(30):
            solution = self._solve(speed, t3)
            if solution is not None:
                break
            t3 *= 0.5            # stroke too short for the end ramp: shorten it
        else:
            raise ValueError(f'no plan stops {speed:.3f} m/s within a CoM stroke of {self.com_stroke:.4f} m')
        self.plateau_force, self.plateau_end, start = solution
        # The pad's start transient (see the class): plateau compression δ_p, rate λ and β.
        self._delta_p, self._rate, self._beta = start
        self.c = self._damping(self.plateau_force)
        self.end_ramp_time = t3
        self.duration = self.plateau_end + t3
        self._end_hip = self._hip(self.duration)

    # -- planning ----------------------------------------------------------------------------------
    def _damping(self, force: float) -> float:
        """Pad damping the plan assumes with plateau force ``force``: c + β F_p (see the class)."""
        return self._linear_damping + self.damping_per_force * force

    def _start_terms(self, force: float, speed: float):
        delta_p = force / self.k
        rate = 1.0 / self.start_time_constant if self.start_time_constant > 0.0 else speed / delta_p
        beta = rate * delta_p - speed
        e1 = delta_p / rate + beta / rate ** 2               # ∫ (δ_p - δ_A)
        e2 = delta_p / rate ** 2 + 2.0 * beta / rate ** 3    # ∫ s (δ_p - δ_A)
        return delta_p, rate, beta, e1, e2

    def _plateau_end(self, force: float, speed: float, t3: float) -> tuple[float, tuple]:
        M, k, c = self.mass, self.k, self._damping(force)
        terms = self._start_terms(force, speed)
        # Impulse: (F_p - W)(T_c + t3/2) - k E1 + c δ_g = M |v_r|.
        t_c = (M * speed + k * terms[3] - c * self.delta_static) / (force - self.weight) - t3 / 2.0
        return t_c, terms

    def _com_travel(self, force: float, speed: float, t3: float) -> float | None:
        M, k, c, W = self.mass, self.k, self._damping(force), self.weight
        t_c, (delta_p, rate, beta, e1, e2) = self._plateau_end(force, speed, t3)
        if t_c < 0.0:
            return None
        T = t_c + t3
        dg = self.delta_static
        moment = (k * (delta_p * T * T / 2.0 - e2)
                  + k * (dg - delta_p) * t3 * (t_c / 2.0 + t3 * _BLEND_MOMENT)
                  + c * (T * dg - (delta_p * T - e1 + (dg - delta_p) * t3 / 2.0))
                  - W * T * T / 2.0)
        return moment / M

    def _solve(self, speed: float, t3: float) -> tuple[float, float, tuple[float, float, float]] | None:
        """(plateau force F_p, plateau end T_c, start terms (δ_p, λ, β)) of the plan that stops
        ``speed`` within the stroke with an end ramp of ``t3``, or None if there is none."""
        # The CoM travels its stroke relative to the foot plus the pad's static sinking δ_g.
        W, M, d = self.weight, self.mass, self.com_stroke + self.delta_static
        bound = M * speed ** 2 / (2.0 * d)
        low, high = W + 0.5 * bound, W + 50.0 * bound
        travel_high = self._com_travel(high, speed, t3)
        if travel_high is None or travel_high > d:
            return None
        travel_low = self._com_travel(low, speed, t3)
        if travel_low is not None and travel_low > d:
            force = self._illinois(low, travel_low - d, high, travel_high - d, speed, t3, d)
        else:
            force = self._bisect(low, high, speed, t3, d)
        t_c, terms = self._plateau_end(force, speed, t3)
        if t_c < 0.0:
            return None
        return force, t_c, terms[:3]

    def _bisect(self, low: float, high: float, speed: float, t3: float, d: float) -> float:
        for _ in range(45):            # bracket / 2^45: far below a micronewton
            middle = 0.5 * (low + high)
            travel = self._com_travel(middle, speed, t3)
            if travel is not None and travel > d:
                low = middle               # too much travel: push harder
            else:
                high = middle
        return high

    def _illinois(self, low: float, excess_low: float, high: float, excess_high: float, speed: float,
                  t3: float, d: float) -> float:
        """The plateau force whose CoM travel is the stroke ``d``, bracketed by ``low`` (travel too long,
        ``excess_low`` > 0) and ``high`` (``excess_high`` <= 0): regula falsi with the Illinois
        correction, 8-15 travel evaluations to 1e-12 of the force where the bisection took 45 — this
        runs on the touchdown sample, whose answer has to make the next 1 kHz step. Returns the high
        side (travel <= d), as the bisection did."""
        tolerance = 1e-12 * high
        kept = 0                               # which end stayed put last time: halve its excess
        for _ in range(100):
            if high - low <= tolerance:
                break
            force = 0.5 * (low + high)
            if excess_high is not None and excess_high != excess_low:
                secant = high - excess_high * (high - low) / (excess_high - excess_low)
                if low < secant < high:
                    force = secant
            travel = self._com_travel(force, speed, t3)
            if travel is None:                 # no plateau left: too hard; halve from here
                high, excess_high, kept = force, None, 0
                continue
            excess = travel - d
            if excess > 0.0:
                low, excess_low = force, excess
                if kept == 1 and excess_high is not None:
                    excess_high *= 0.5
                kept = 1
            else:
                high, excess_high = force, excess
                if excess == 0.0:
                    break
                if kept == -1:
                    excess_low *= 0.5
                kept = -1
        return high

    # -- the planned motion --------------------------------------------------------------------------
    def _pad(self, t: float) -> tuple[float, float, float, float]:
        """Pad compression δ, its rate, ∫0^t δ and ∫0^t∫ δ."""
        dp, lam, beta = self._delta_p, self._rate, self._beta
        e = math.exp(-lam * t)
        delta = dp - (dp + beta * t) * e
        rate = (lam * (dp + beta * t) - beta) * e
        integral = dp * t - (dp * (1.0 - e) / lam + beta * (1.0 - e * (1.0 + lam * t)) / lam ** 2)
        double = (dp * t * t / 2.0 - dp / lam * (t - (1.0 - e) / lam)
                  - beta / lam ** 2 * (t - (2.0 * (1.0 - e) - lam * t * e) / lam))
        t3, span = self.end_ramp_time, self.delta_static - dp
        if t3 > 0.0 and t > self.plateau_end:
            s = t - self.plateau_end
            if s < t3:
                u = s / t3
                delta += span * (1.0 - math.cos(math.pi * u)) / 2.0
                rate += span * math.pi / (2.0 * t3) * math.sin(math.pi * u)
                integral += span * t3 * (u - math.sin(math.pi * u) / math.pi) / 2.0
                double += span * t3 * t3 / 2.0 * (u * u / 2.0 + (math.cos(math.pi * u) - 1.0) / math.pi ** 2)
            else:
                after = s - t3
                delta += span
                integral += span * (t3 / 2.0 + after)
                double += span * (t3 * t3 / 2.0 * (0.5 - 2.0 / math.pi ** 2) + t3 / 2.0 * after
                                  + after * after / 2.0)
        return delta, rate, integral, double

    def _com_state(self, t: float) -> tuple[float, float]:
        """CoM displacement and velocity relative to the (moving, then pinned) foot: r - r0, ṙ."""
        v, g, M, k, c = self.touchdown_velocity, self.gravity, self.mass, self.k, self.c
        delta, rate, integral, double = self._pad(t)
        com_velocity = v + (k * integral + c * delta) / M - g * t
        com_displacement = v * t + (k * double + c * integral) / M - g * t * t / 2.0
        # The foot sinks by δ into the pad: relative to the foot the CoM moves by Δz_cm + δ.
        return com_displacement + delta, com_velocity + rate

    def _hip(self, t: float) -> tuple[float, float]:
        relative, relative_rate = self._com_state(t)
        hip, slope = self.com_model.hip_displacement(relative)
        return hip, relative_rate / slope

    def contact_force(self, t: float) -> float:
        """Planned ground force k δ + c δ̇ (N)."""
        if t >= self.duration:
            return self.weight
        delta, rate, _, _ = self._pad(max(t, 0.0))
        return self.k * delta + self.c * rate

    def velocity(self, t: float) -> float:
        """Planned hip velocity relative to the foot (0 at touchdown: the joints start at rest)."""
        if t <= 0.0 or t >= self.duration:
            return 0.0
        return self._hip(t)[1]

    def acceleration(self, t: float, step: float = 1e-5) -> float:
        t0, t1 = max(0.0, t - step), min(self.duration, t + step)
        return (self.velocity(t1) - self.velocity(t0)) / (t1 - t0) if t1 > t0 else 0.0

    def displacement(self, t: float) -> float:
        if t <= 0.0:
            return 0.0
        if t >= self.duration:
            return self._end_hip[0]
        return self._hip(t)[0]

    def state(self, t: float) -> tuple[float, float]:
        if t <= 0.0:
            return 0.0, 0.0
        if t >= self.duration:
            return self._end_hip[0], 0.0
        return self._hip(t)

    def com_velocity(self, t: float) -> float:
        """Planned CoM velocity in the world (z up)."""
        t = min(max(t, 0.0), self.duration)
        v, g, M, k, c = self.touchdown_velocity, self.gravity, self.mass, self.k, self.c
        delta, rate, integral, double = self._pad(t)
        return v + (k * integral + c * delta) / M - g * t


def constant_deceleration_bound(mass: float, gravity: float, touchdown_speed: float,
                                stroke: float) -> float:
    """Smallest possible peak force stopping ``mass`` from ``touchdown_speed`` within ``stroke``:
    W + m v² / (2 d) (constant deceleration; any other pulse of the same stroke peaks higher)."""
    return mass * gravity + mass * touchdown_speed ** 2 / (2.0 * stroke)


def ground_compliant_bound(mass: float, gravity: float, touchdown_speed: float, stroke: float,
                           ground_stiffness: float) -> float:
    """Smallest possible peak ground force F stopping ``mass`` from ``touchdown_speed`` with ``stroke``
    of CoM travel in the joints and a linear ground (k) in series, which gives at most F/k more:
    the CoM's work-energy ∫(F − W) dz = m v²/2 over at most d + F/k of travel, so
    (F − W)(d + F/k) ≥ m v²/2, and the floor is the positive root of the equality. It holds for any
    planner, any pulse shape and any actuator (link inertia and torque limits only raise it); with
    k → ∞ it is ``constant_deceleration_bound``. A Hunt-Crossley ground (F = k δ (1 + β δ̇)) is stiffer
    than k while it is compressed, so its sinking is at most F/k too."""
    weight = mass * gravity
    energy = 0.5 * mass * touchdown_speed ** 2
    if not math.isfinite(ground_stiffness) or ground_stiffness <= 0.0:
        raise ValueError(f'ground stiffness must be positive and finite, got {ground_stiffness!r}')
    # F²/k + F (d − W/k) − (W d + m v²/2) = 0
    a = 1.0 / ground_stiffness
    b = stroke - weight / ground_stiffness
    c = -(weight * stroke + energy)
    return (-b + math.sqrt(b * b - 4.0 * a * c)) / (2.0 * a)
