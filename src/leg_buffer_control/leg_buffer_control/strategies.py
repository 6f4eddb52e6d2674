"""What the leg does after touchdown: one class per strategy, all driven by sample stamps.

A strategy is started at the touchdown sample with the measured joint angles and the estimated
touchdown velocity (z up, negative), then asked for a command at every later sample. Velocity
strategies (none, velocity_planning, sigmoid, min_peak_force) plan the HIP vertical velocity and map
it to joint rates with the foot pinned (joint_mapping); vmc outputs joint torques.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from leg_common.actuator import VelocityReference
from leg_common.leg_model import LegModel, UnreachableError

from .guidance import (GuidanceStroke, com_share, com_velocity, ground_force_push, guidance_stroke,
                       fall_extension_rate, hold_torques, limit_torques, push_torques, quadratic_retraction_rate,
                       retraction_rate, stopping_force)
from .joint_mapping import CenterOfMassModel, FootPinnedMapping
from .pad_estimate import PadStiffnessEstimator
from .profiles import CubicProfile, HipProfile, MinPeakForceProfile, SigmoidProfile
from .stamps import reached

VELOCITY, EFFORT = 'velocity', 'effort'


class StrategyStep:
    """One strategy output: joint values, the planned hip velocity (or None), whether it is done."""
    __slots__ = ('values', 'planned_hip_velocity', 'done')

    def __init__(self, values: tuple[float, float], planned_hip_velocity: float | None, done: bool):
        self.values = values
        self.planned_hip_velocity = planned_hip_velocity
        self.done = done


class Strategy:
    name = ''
    mode = VELOCITY

    def prepare(self, position) -> None:
        """Optional: precompute what depends only on the pose (called when a fall starts)."""

    def start(self, t: float, position: np.ndarray, touchdown_velocity: float) -> None:
        raise NotImplementedError

    def observe_force(self, t: float, axial_force: float) -> None:
        """Optional: each force sample while BUFFERING, before ``step`` (pad estimation)."""

    def observe_imu(self, t: float, vertical_specific_force: float) -> None:
        """Optional: each IMU a_z while BUFFERING (the hip's velocity after touchdown)."""

    def fall_command(self, t: float, position, velocity, fall_speed: float):
        """Optional: joint rates while FALLING (None: the zero-velocity hold)."""
        return None

    def step(self, t: float, position: np.ndarray, velocity: np.ndarray) -> StrategyStep:
        raise NotImplementedError


class HoldStrategy(Strategy):
    """``none``: both joints hold (zero rates) for ``duration``, the unbuffered reference."""
    name = 'none'

    def __init__(self, duration: float):
        self.duration = duration
        self._t0 = 0.0

    def start(self, t, position, touchdown_velocity):
        self._t0 = t

    def step(self, t, position, velocity):
        return StrategyStep((0.0, 0.0), None, reached(t - self._t0, self.duration))


class ProfileStrategy(Strategy):
    """Follow a hip velocity profile with the foot pinned: q̇ = J⁻¹ [0, S(t)] (corrected Eq. 13).

    The joint rates are evaluated at the PLANNED pose q(t) = ik(foot, x2(0) + z(t)) (Eq. 2), so
    integrating the commanded rates reproduces the planned hip trajectory exactly, independent of
    sensor noise; the measured pose only sets the start.
    """

    def __init__(self, name: str, model: LegModel,
                 make_profile: Callable[[float, np.ndarray, FootPinnedMapping], HipProfile],
                 command_lead_time: float = 0.0):
        self.name = name
        # A rate commanded at sample t acts over the next control period: evaluate the plan that
        # much ahead so the realised motion is on time (zero-order hold + velocity-loop delay).
        self.command_lead_time = command_lead_time
        self.model = model
        self._make_profile = make_profile
        self.profile: HipProfile | None = None
        self.mapping: FootPinnedMapping | None = None
        self._t0 = 0.0

    def prepare(self, position) -> None:
        prepare = getattr(self._make_profile, 'prepare', None)
        if prepare is not None:
            prepare(np.asarray(position, float))

    def start(self, t, position, touchdown_velocity):
        self._t0 = t
        self._touchdown_velocity = touchdown_velocity
        self.mapping = FootPinnedMapping(self.model, position)
        self.profile = self._make_profile(touchdown_velocity, position, self.mapping)
        estimate = getattr(self._make_profile, 'stiffness_estimator', None)
        self.estimator = estimate(-touchdown_velocity) if estimate is not None else None
        self.estimated_stiffness: float | None = None

    def observe_force(self, t, axial_force):
        estimator = self.estimator
        if estimator is None or self.estimated_stiffness is not None:
            return
        estimator.add(t, axial_force)
        if estimator.loaded_samples < self._make_profile.estimate_samples:
            return
        k = estimator.estimate()
        if k is None:
            return
        # Re-plan once with the pad the leg landed on; the plan keeps its clock (time since touchdown).
        self.estimated_stiffness = k
        try:
            self.profile = self._make_profile.with_stiffness(k)(
                self._touchdown_velocity, self.mapping.touchdown_position, self.mapping)
        except ValueError:
            pass                         # keep the plan made with the configured pad

    def step(self, t, position, velocity):
        profile, mapping = self.profile, self.mapping
        elapsed = t - self._t0 + self.command_lead_time
        if reached(elapsed, profile.duration):
            return StrategyStep((0.0, 0.0), 0.0, True)
        displacement, hip_velocity = profile.state(elapsed)
        try:
            q = mapping.pose(displacement)
        except UnreachableError:
            q = position
        rates = mapping.joint_rates(q, hip_velocity)
        return StrategyStep((float(rates[0]), float(rates[1])), hip_velocity, False)


class VirtualModelStrategy(Strategy):
    """``vmc``: a virtual vertical spring-damper between hip and foot (the paper's ref. [20]).

    The leg pushes the ground with F = W_s + k (z0 - z) - c ż (x2 down, so [0, F] in the hip frame),
    z the hip height above the foot from Eq. 1, ż = (J q̇)_2; the torques are τ = Jᵀ [0, F] (Eq. 4).
    W_s is the weight the leg carries (hip + thigh) when ``gravity_compensation`` is on.
    """
    name = 'vmc'
    mode = EFFORT

    def __init__(self, model: LegModel, stiffness: float, damping: float,
                 duration: float, supported_weight: float):
        self.model = model
        self.stiffness, self.damping = stiffness, damping
        self.duration, self.supported_weight = duration, supported_weight
        self._t0 = 0.0
        self._rest_height = 0.0

    def start(self, t, position, touchdown_velocity):
        self._t0 = t
        self._rest_height = float(self.model.forward(position)[1])

    def step(self, t, position, velocity):
        jacobian = self.model.jacobian(position)
        height = float(self.model.forward(position)[1])
        height_rate = float(jacobian[1] @ velocity)
        push = (self.supported_weight + self.stiffness * (self._rest_height - height)
                - self.damping * height_rate)
        push = max(0.0, push)      # a foot can only push on the ground
        torques = jacobian.T @ np.array([0.0, push])
        return StrategyStep((float(torques[0]), float(torques[1])), None,
                            reached(t - self._t0, self.duration))


def _limit_depths(model: LegModel, foot_x1: float, knee_positive: bool, hip_bounds, knee_bounds) -> list[float]:
    """Foot depths x2 below the hip (foot at ``foot_x1``) at which a joint angle equals one of its
    bounds on this knee branch (Eq. 1 solved for x2): the knee's from r² = l1² + l2² + 2 l1 l2 cos q2,
    the hip's from the knee at l1 (sin q1, cos q1) with the foot l2 from it. Each root is checked
    through Eq. 2 (``inverse_angles``): a root of the other branch is dropped."""
    l1, l2 = model.l1, model.l2
    candidates = []
    for bound in knee_bounds:
        rest = l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * math.cos(bound) - foot_x1 * foot_x1
        if rest >= 0.0:
            candidates.append((1, bound, math.sqrt(rest)))
    for bound in hip_bounds:
        offset = foot_x1 - l1 * math.sin(bound)
        rest = l2 * l2 - offset * offset
        if rest >= 0.0:
            root = math.sqrt(rest)
            candidates += [(0, bound, l1 * math.cos(bound) - root), (0, bound, l1 * math.cos(bound) + root)]
    depths = []
    for joint, bound, depth in candidates:
        angles = model.inverse_angles(foot_x1, depth, knee_positive)
        if angles is not None and abs(angles[joint] - bound) <= 1e-9:
            depths.append(depth)
    return depths


def available_stroke(model: LegModel, position, position_min, position_max,
                     margin: float, iterations: int = 40, mapping: FootPinnedMapping | None = None) -> float:
    """Largest hip descent (m) from ``position`` with the foot pinned before a joint comes within
    ``margin`` of its limit (Eq. 2; both joint angles are monotone in the descent on the leg's folding
    branch, so the first depth at which one reaches a bound is the boundary).

    It runs on the touchdown sample whenever the pose moved during the fall (the stopping guidance's
    retraction): a bisection of 40 Eq. 2 solutions took 0.1-0.4 ms there, and the touchdown's answer
    missed its 1 kHz step. The boundary is solved in closed form (``_limit_depths``) and checked on
    both sides; the bisection remains for a pose where that check fails. ``mapping``: the pose's
    FootPinnedMapping if the caller has one (saves building it again on that sample)."""
    if mapping is None:
        mapping = FootPinnedMapping(model, position)
    low1, low2 = (float(v) + margin for v in position_min)
    high1, high2 = (float(v) - margin for v in position_max)
    reach_min = abs(model.l1 - model.l2)
    foot_x1, height = float(mapping.foot[0]), float(mapping.foot[1])
    knee_positive = mapping.knee_positive
    solve = model.inverse_angles
    # The foot must stay farther than |l1 - l2| from the hip.
    deepest = height - math.sqrt(max(0.0, reach_min ** 2 - foot_x1 ** 2)) - 1e-9

    def inside(descent: float) -> bool:
        angles = solve(foot_x1, height - descent, knee_positive)
        if angles is None:
            return False
        q1, q2 = angles
        return low1 <= q1 <= high1 and low2 <= q2 <= high2

    if not inside(0.0):
        return 0.0
    low, high = 0.0, max(0.0, deepest)
    if inside(high):
        return high
    crossings = [height - depth for depth in _limit_depths(model, foot_x1, knee_positive, (low1, high1),
                                                           (low2, high2))]
    crossings = [d for d in crossings if 0.0 < d < high]
    if crossings:
        boundary = min(crossings)
        step = 1e-12 * max(1.0, height)
        if inside(boundary - step) and not inside(boundary + 2.0 * step):
            return boundary if inside(boundary) else boundary - step
    return _last_inside(inside, low, high, iterations)


def _last_inside(inside, low: float, high: float, iterations: int) -> float:
    """Bisection for the boundary of ``inside`` between ``low`` (inside) and ``high`` (outside)."""
    for _ in range(iterations):
        middle = 0.5 * (low + high)
        if inside(middle):
            low = middle
        else:
            high = middle
    return low


def available_extension(model: LegModel, position, position_min, position_max, margin: float,
                        iterations: int = 40) -> float:
    """Largest foot travel (m) away from the hip, straight down in the hip frame (the foot's x1 kept),
    from ``position`` before a joint comes within ``margin`` of its limit or the leg is straight (Eq. 2;
    the stopping guidance's ``fall_extension``). A bisection: it runs once, as the fall begins."""
    mapping = FootPinnedMapping(model, position)
    low1, low2 = (float(v) + margin for v in position_min)
    high1, high2 = (float(v) - margin for v in position_max)
    foot_x1, depth = float(mapping.foot[0]), float(mapping.foot[1])
    reach = model.l1 + model.l2
    furthest = math.sqrt(max(0.0, reach * reach - foot_x1 * foot_x1)) - depth - 1e-9

    def inside(extension: float) -> bool:
        angles = model.inverse_angles(foot_x1, depth + extension, mapping.knee_positive)
        if angles is None:
            return False
        q1, q2 = angles
        return (low1 <= q1 <= high1 and low2 <= q2 <= high2
                and abs(math.sin(q2)) >= model.singular_sine)

    if furthest <= 0.0 or not inside(0.0):
        return 0.0
    if inside(furthest):
        return furthest
    return _last_inside(inside, 0.0, furthest, iterations)


def cubic_profile(duration: float, end_acceleration: float):
    return lambda v, position, mapping: CubicProfile(v, duration, end_acceleration)


def sigmoid_profile(duration: float, steepness: float):
    return lambda v, position, mapping: SigmoidProfile(v, duration, steepness)


class MinPeakForcePlanner:
    """The min_peak_force profile factory: the configured hip stroke, capped by what the joint limits allow.

    The stroke and the CoM model depend only on the touchdown pose, which the held joints keep
    during the fall: ``prepare`` computes them when the fall starts, so the touchdown sample only
    solves the speed-dependent part (a bisection of closed forms).
    """

    POSE_TOLERANCE = 1e-3       # rad: a prepared pose this close is reused

    def __init__(self, model: LegModel, leg, stroke: float, contact_stiffness: float,
                 contact_damping: float, end_ramp_time: float, start_time_constant: float,
                 margin: float, damping_per_force: float = 0.0):
        self.model, self.leg, self.stroke = model, leg, stroke
        self.contact_stiffness, self.contact_damping = contact_stiffness, contact_damping
        self.damping_per_force = damping_per_force
        self.end_ramp_time, self.start_time_constant = end_ramp_time, start_time_constant
        self.margin = margin
        self._prepared: tuple[np.ndarray, float, CenterOfMassModel | None] | None = None
        self.estimate_samples = 0          # > 0: re-plan with the pad stiffness estimated from this
                                           #      many loaded samples (pad_estimate)

    def stiffness_estimator(self, touchdown_speed: float):
        if self.estimate_samples <= 0:
            return None
        return PadStiffnessEstimator(touchdown_speed, self.leg.total_mass, self.leg.gravity,
                                     self.damping_per_force)

    def with_stiffness(self, stiffness: float) -> 'MinPeakForcePlanner':
        planner = MinPeakForcePlanner(self.model, self.leg, self.stroke, stiffness, self.contact_damping,
                                      self.end_ramp_time, self.start_time_constant, self.margin,
                                      self.damping_per_force)
        planner._prepared = self._prepared
        return planner

    def prepare(self, position: np.ndarray) -> tuple[float, CenterOfMassModel | None]:
        leg = self.leg
        allowed = available_stroke(self.model, position, leg.position_min, leg.position_max,
                                   self.margin)
        usable = min(self.stroke, allowed)
        com = None
        if usable >= 1e-3:
            com = CenterOfMassModel(FootPinnedMapping(self.model, position), usable)
        self._prepared = (np.array(position, float), usable, com)
        return usable, com

    def __call__(self, v, position, mapping):
        prepared = self._prepared
        if prepared is not None and np.all(np.abs(prepared[0] - position) <= self.POSE_TOLERANCE):
            usable, com = prepared[1], prepared[2]
        else:
            usable, com = self.prepare(position)
        if com is None:
            raise ValueError(f'only {usable * 1000:.1f} mm of hip travel left before a joint limit')
        return MinPeakForceProfile(v, usable, com, self.leg.gravity, self.contact_stiffness,
                                   self.contact_damping, self.end_ramp_time, self.start_time_constant,
                                   self.damping_per_force)


def min_peak_force_profile(model: LegModel, leg, stroke: float, contact_stiffness: float,
                           contact_damping: float, end_ramp_time: float, start_time_constant: float,
                           margin: float, damping_per_force: float = 0.0) -> MinPeakForcePlanner:
    """The min_peak_force profile factory, made like ``cubic_profile`` and ``sigmoid_profile``."""
    return MinPeakForcePlanner(model, leg, stroke, contact_stiffness, contact_damping, end_ramp_time,
                               start_time_constant, margin, damping_per_force)


class StoppingGuidanceStrategy(Strategy):
    """``stopping_guidance``: the constant-deceleration-to-go law (G1 in ``guidance``), closed at every
    sample on the measured CoM velocity and remaining travel; no pad model, no fixed stroke.

    * FALLING: optionally retracts the foot towards the hip (``retraction_profile``: v² / (4 v_f) of
      the fall speed v so far, or ``retraction`` × v; at most ``retraction_limit``), so it meets the
      ground slower than the hip falls.
    * BUFFERING: F_d = M g + M v_cm² / (2 s) and S = v_cm / (dh_cm/dx2) (the module docstring), as
      joint rates with the feed-forward torque (``stance_control`` 'joint_rates', velocity mode), as a
      task-space impedance along the hip's height only (``task_impedance``, effort mode:
      τ = Jᵀ [0, F_d - D (ẋ2 - S)]), or (``spin_up_then_force``, the default) as joint rates for the
      first ``force_switch_time`` — the velocity step spins the links up with the drives' full torque,
      which no effort law on 2 ms old joint rates can do — and then as a force source,
      τ = Jᵀ [0, F] in effort mode, F the push that makes the ground force F_d - D_f (ẋ2 - S)
      (``force_model``: the pinned-foot leg's inverse dynamics): the ground in series takes the compression the
      force needs (soft soil must sink ~F/k before it pushes back; a rate command that takes the foot
      as pinned yields that travel away and the force never builds). The rate step (or the torques)
      are scaled together into the actuator's peak torque in the first ``spin_up_time`` and into
      ``torque_fraction`` of it after.
    * Once the CoM has stopped (or the stroke is used) the leg holds the pose it stopped in, the
      supported weight fed forward and a position term (no creep), until ``hold_time`` after touchdown.
    """
    name = 'stopping_guidance'

    STOPPED_SPEED = 0.01      # [m/s] CoM speed below which the stop is complete
    END_TRAVEL = 0.002        # [m] CoM travel left at which the stop is complete

    def __init__(self, model: LegModel, leg, settings, peak_torque, velocity_gain: float,
                 margin: float, command_lead_time: float, position_gain=(0.0, 0.0),
                 reflected_inertia=(0.0, 0.0)):
        self.model, self.leg, self.settings = model, leg, settings
        self.reflected_inertia = tuple(float(v) for v in np.broadcast_to(reflected_inertia, (2,)))
        self.mode = EFFORT if settings.stance_control == 'task_impedance' else VELOCITY
        self._spin_up_then_force = settings.stance_control == 'spin_up_then_force'
        self.peak_torque = np.asarray(peak_torque, float)
        self.velocity_gain = np.asarray(velocity_gain, float)     # per joint [hip, knee]
        # The same as floats, for the per-sample stance step.
        self._velocity_gains = tuple(float(v) for v in np.broadcast_to(self.velocity_gain, (2,)))
        self._peak_torques = tuple(float(v) for v in np.broadcast_to(self.peak_torque, (2,)))
        self._stance_torques = tuple(peak * settings.torque_fraction for peak in self._peak_torques)
        # The drive's velocity mode also holds the integral of what it is sent (kp on p_ref - q,
        # leg_common.actuator): modelled here with the drive's own VelocityReference, one per joint.
        self.position_gain = np.broadcast_to(np.asarray(position_gain, float), self.velocity_gain.shape).copy()
        self._references = [VelocityReference(float(peak) / kp) if kp > 0.0 else None
                            for peak, kp in zip(np.broadcast_to(self.peak_torque, self.position_gain.shape),
                                                self.position_gain)]
        self._sent: np.ndarray | None = None
        self._sent_at: float | None = None
        self.margin = float(margin)
        self.command_lead_time = float(command_lead_time)
        self.supported_weight = (leg.hip_mass + leg.thigh_mass) * leg.gravity
        self._prepared: tuple[np.ndarray, float] | None = None
        self._retracted = 0.0
        self._extended = 0.0
        self._extension = 0.0     # [m] of fall_extension the pose allows (prepare)
        self._last_fall_time: float | None = None
        self.stroke: GuidanceStroke | None = None

    # -- before the contact --------------------------------------------------------------------------
    def prepare(self, position) -> None:
        self._retracted = 0.0
        self._extended = 0.0
        self._last_fall_time = None
        self._allowed(position)
        extension = self.settings.fall_extension
        if extension > 0.0:
            leg = self.leg
            extension = min(extension, available_extension(self.model, position, leg.position_min,
                                                           leg.position_max, self.margin))
        self._extension = extension

    def _allowed(self, position, mapping: FootPinnedMapping | None = None) -> float:
        position = np.asarray(position, float)
        prepared = self._prepared
        if (prepared is not None and abs(prepared[0][0] - position[0]) <= 1e-3
                and abs(prepared[0][1] - position[1]) <= 1e-3):
            return prepared[1]
        leg = self.leg
        allowed = available_stroke(self.model, position, leg.position_min, leg.position_max, self.margin,
                                   mapping=mapping)
        self._prepared = (position.copy(), allowed)
        return allowed

    def fall_command(self, t, position, velocity, fall_speed):
        s = self.settings
        profile = s.retraction_profile
        extending = self._extended < self._extension
        if not extending and (profile == 'none' or (profile == 'proportional' and s.retraction <= 0.0)):
            return None
        dt = 0.0 if self._last_fall_time is None else max(0.0, t - self._last_fall_time)
        self._last_fall_time = t
        if extending:
            # First the foot moves away from the hip (x2 grows): on ground farther than the extension
            # reaches it lands earlier, the hip slower and the stroke longer; the retraction follows.
            speed = fall_extension_rate(fall_speed, s.fall_extension_share, self._extended, self._extension)
            self._extended += speed * dt
            rates = self.model.joint_rates(position, (0.0, speed))
            return (float(rates[0]), float(rates[1]))
        if profile == 'quadratic':
            rate = quadratic_retraction_rate(fall_speed, s.retraction_foot_speed, self._retracted,
                                             s.retraction_limit)
        elif profile == 'proportional':
            rate = retraction_rate(fall_speed, s.retraction, self._retracted, s.retraction_limit)
        else:
            rate = 0.0
        self._retracted += rate * dt
        if rate <= 0.0:
            return (0.0, 0.0)
        # The foot moves up towards the hip: x2 (the hip's height above the foot, Eq. 1) shrinks.
        rates = self.model.joint_rates(position, (0.0, -rate))
        return (float(rates[0]), float(rates[1]))

    # -- stance ---------------------------------------------------------------------------------------
    def start(self, t, position, touchdown_velocity):
        s, model = self.settings, self.model
        self._t0 = t
        self._last_imu: float | None = None
        self.hip_velocity = float(touchdown_velocity)
        self.mapping = FootPinnedMapping(model, position)
        allowed = self._allowed(position, self.mapping)
        self.stroke = guidance_stroke(model, self.mapping, allowed, -touchdown_velocity, self.leg.gravity,
                                      self._stance_torques,
                                      s.stroke_fraction)
        self._stopped_pose: np.ndarray | None = None
        self.last_force_demand = self.leg.weight
        for reference, q in zip(self._references, position):   # the drive's reference: at the pose now
            if reference is not None:
                reference.reset(float(q))
        self._sent, self._sent_at = None, None
        if self._spin_up_then_force:
            self.mode = VELOCITY

    def _to_velocity_mode(self, q: np.ndarray) -> None:
        """Back from effort to velocity mode: the drive restarts its reference at the measured pose
        (leg_common.actuator.VelocityReference, on every change of mode), and so does our copy."""
        if self.mode == VELOCITY:
            return
        self.mode = VELOCITY
        for reference, qi in zip(self._references, q):
            if reference is not None:
                reference.reset(float(qi))
        self._sent, self._sent_at = None, None

    def _through_drive(self, t: float, q: np.ndarray, rates: np.ndarray) -> np.ndarray:
        """The velocity to send so that the drive's law τ = kp (p_ref − q) + kd (q̇_des − q̇) gives what
        ``rates`` asks of a pure damping loop, kd (rates − q̇): its reference has integrated everything
        sent since the touchdown, kp (p_ref − q) of torque the plan did not ask for, which is taken out
        of the rate (− kp/kd (p_ref − q)). Without it the feed-forward rate τ_ff/kd wound into p_ref and
        the stop came out stiffer than planned (default rig: 519 N, 1.03 × the cubic, against 364 N
        with a damping-only drive)."""
        if self._sent is None:
            dt = 0.0
            self._sent = np.zeros_like(rates)
        else:
            dt = max(0.0, t - self._sent_at)
        command = np.array(rates, float)
        for i, reference in enumerate(self._references):
            if reference is None or self.velocity_gain[i] <= 0.0:
                continue
            drive_reference = reference.advance(float(self._sent[i]), dt, float(q[i]))
            command[i] -= self.position_gain[i] / self.velocity_gain[i] * (drive_reference - q[i])
        self._sent, self._sent_at = command, t
        return command

    def observe_imu(self, t, vertical_specific_force):
        if self._last_imu is not None and t > self._last_imu:
            self.hip_velocity += (float(vertical_specific_force) - self.leg.gravity) * (t - self._last_imu)
        self._last_imu = t

    def _limit(self, elapsed: float) -> tuple[float, float]:
        if not reached(elapsed, self.settings.spin_up_time):
            return self._peak_torques
        return self._stance_torques

    def step(self, t, position, velocity):
        s, model, leg = self.settings, self.model, self.leg
        elapsed = t - self._t0
        if reached(elapsed, s.hold_time):
            return StrategyStep((0.0, 0.0), 0.0, True)
        q = np.asarray(position, float)
        qd = np.asarray(velocity, float)
        if self._last_imu is None:
            self._last_imu = t
        v_cm = com_velocity(model, q, qd, self.hip_velocity)
        remaining = model.com_height_above_foot(*q) - self.stroke.com_end_height
        if self._stopped_pose is None and (v_cm >= -self.STOPPED_SPEED or remaining <= self.END_TRAVEL):
            self._stopped_pose = q.copy()
        if self._stopped_pose is not None:
            return self._hold_step(t, q, qd)
        M, g = model.total_mass, leg.gravity
        demand = stopping_force(M, g, v_cm, remaining)
        self.last_force_demand = demand
        deceleration = demand / M - g
        # The CoM velocity one command period ahead, as the hip's rate relative to the pinned foot.
        hip_rate = (v_cm + deceleration * self.command_lead_time) / com_share(model, q)
        limit = self._limit(elapsed)
        if self._spin_up_then_force and reached(elapsed, s.force_switch_time):
            self.mode = EFFORT
            return self._task_force(q, qd, demand, hip_rate, s.force_damping, limit)
        if self.mode == EFFORT:
            return self._task_force(q, qd, demand, hip_rate, s.impedance_damping, limit)
        rates = model.joint_rates(q, (0.0, hip_rate))
        gain1, gain2 = self._velocity_gains
        if gain1 > 0.0 and gain2 > 0.0:
            # The feed-forward torque τ = Jᵀ [0, F_d] (Eq. 4, hold_torques) through the MIT velocity law
            # τ = kd (q̇_des - q̇), scaled together within the torque the stance may use (limit_torques);
            # the spin-up beyond it is clipped by the firmware. In floats: this runs on the touchdown
            # sample, whose answer has to make the next step.
            torque1, torque2 = push_torques(model, q, demand, self._stance_torques)
            rates = np.array((rates[0] + torque1 / gain1, rates[1] + torque2 / gain2))
        rates = self._through_drive(t, q, rates)
        return StrategyStep((float(rates[0]), float(rates[1])), hip_rate, False)

    def _task_force(self, q, qd, demand, hip_rate, damping, limit) -> StrategyStep:
        """Effort mode along the hip's height only: τ = Jᵀ [0, F] (Eq. 4), scaled together into
        ``limit`` (the foot force keeps its direction, nothing along x1), F the push that makes the
        ground force F_d − D (ẋ2 − S): ``force_model`` 'inverse_dynamics' (guidance.ground_force_push,
        the pinned-foot leg with its link masses) or 'static' (F itself, as for a massless leg)."""
        model = self.model
        _, (j21, j22) = model.jacobian_entries(float(q[0]), float(q[1]))
        height_rate = j21 * float(qd[0]) + j22 * float(qd[1])          # ẋ2 = (J q̇)₂
        push = demand - damping * (height_rate - hip_rate)
        if self.settings.force_model == 'inverse_dynamics':
            push = ground_force_push(model, q, height_rate, push, self.leg.gravity, self.reflected_inertia)
        return StrategyStep(push_torques(model, q, push, limit), hip_rate, False)

    def _hold_step(self, t, q, qd):
        """Stand in the stopped pose: the supported weight fed forward, a position term against creep
        (spin_up_then_force stands in velocity mode, where the drive's own loop holds the pose)."""
        if self._spin_up_then_force:
            self._to_velocity_mode(q)
        torques = hold_torques(self.model, q, self.supported_weight)
        error = self._stopped_pose - q
        if self.mode == EFFORT:
            torques = torques + self.settings.hold_stiffness * error * self.velocity_gain - self.velocity_gain * qd
            torques = limit_torques(torques, self.peak_torque * self.settings.torque_fraction)
            return StrategyStep((float(torques[0]), float(torques[1])), 0.0, False)
        rates = self.settings.hold_stiffness * error
        if np.all(self.velocity_gain > 0.0):
            rates = rates + torques / self.velocity_gain
        rates = self._through_drive(t, q, rates)
        return StrategyStep((float(rates[0]), float(rates[1])), 0.0, False)
