"""Stopping guidance: a buffer closed on the measured state, with no model of the foot pad (pure, no rclpy).

The ground force sets the motion of the leg's centre of mass (CoM), M z̈_cm = F - M g (the integral
form of Eq. 9-10). Stopping the CoM from a downward speed |v| within a remaining CoM travel s with the
smallest peak force asks for a CONSTANT deceleration; re-solved at every sample from the measured state
this is the constant-deceleration-to-go law

    a_req = v² / (2 s),      F_d = M g + M a_req                                        (G1)

If the leg realises F_d, a_req stays constant (d/dt (v²/2s) = 0 when v̇ = a_req, ṡ = v); if the force
falls short early (the pad's onset, the actuators' lag), s shrinks faster than planned and a_req rises:
the law corrects itself from what the leg measures, whatever the pad. It needs the CoM's velocity and
its remaining travel, both from the joints and the hip's IMU:

    v_cm = v_hip - ∇x2_cm(q) · q̇          (x2_cm: the CoM's depth below the hip, Eq. 1 geometry)
    s    = h_cm(q) - h_end                (h_cm: the CoM's height above the pinned foot)

v_hip is the touchdown speed integrated on with the IMU after touchdown (v̇_hip = a_z - g). With the
foot pinned the hip's rate relative to the foot that moves the CoM at v_cm is S = v_cm / (dh_cm/dx2)
(dh_cm/dx2 = ∇h_cm · J⁻¹ [0, 1], the CoM's share of the hip's motion); the joints are told
q̇ = J⁻¹ [0, S] (the corrected Eq. 13) plus the feed-forward τ_ff = Jᵀ [0, F_d] (Eq. 4). In the MIT
velocity mode τ = kd (q̇_des - q̇) the feed-forward goes through the rate, q̇_des = q̇ + τ_ff / kd;
as a task-space impedance (effort mode) it is τ = Jᵀ [0, F_d - D (ẋ2 - S)], which commands only the
freedom the rail and the pinned foot leave (the hip's height): zero force along x1, the hip compliant.

End of the stroke h_end: the deepest hip descent the joint limits allow from the touchdown pose
(``available_stroke``) times ``stroke_fraction``, shortened until the torques that hold the plateau force
F_p = M g + M v² / (2 d_cm) at the deepest pose stay within ``torque_fraction`` of the actuator's peak
(``guidance_stroke``): so the stroke follows from the touchdown pose, the joint limits and the speed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from leg_common.leg_model import LegModel

def _depth_weights(model: LegModel) -> tuple[float, float]:
    """(a, b) with the CoM's depth below the hip x2_cm = a l1 cos q1 + b l2 cos(q1 + q2) (Eq. 1
    geometry, uniform links: the thigh's mass at its middle, the shank's at its middle)."""
    total = model.total_mass
    return ((0.5 * model.thigh_mass + model.shank_mass) / total, 0.5 * model.shank_mass / total)


def _depth_gradient(model: LegModel, q, a: float, b: float) -> tuple[float, float]:
    """∇ of a l1 cos q1 + b l2 cos(q1 + q2) over (q1, q2), in floats (per sample: no arrays)."""
    s1, s12 = math.sin(float(q[0])), math.sin(float(q[0]) + float(q[1]))
    return (-a * model.l1 * s1 - b * model.l2 * s12, -b * model.l2 * s12)


def com_depth(model: LegModel, q1: float, q2: float) -> float:
    """Depth of the leg's CoM below the hip (x2 of ``com_point``, x2 down)."""
    return model.com_point(q1, q2)[1]


def com_velocity(model: LegModel, q, qd, hip_velocity: float) -> float:
    """World vertical velocity of the CoM (z up) from the hip's and the joints' rates."""
    g1, g2 = _depth_gradient(model, q, *_depth_weights(model))
    return float(hip_velocity) - (g1 * float(qd[0]) + g2 * float(qd[1]))


def com_share(model: LegModel, q) -> float:
    """dh_cm/dx2 with the foot pinned: how much of the hip's motion relative to the foot the CoM makes."""
    a, b = _depth_weights(model)
    # h_cm = foot depth - CoM depth = (1 - a) l1 cos q1 + (1 - b) l2 cos(q1 + q2)
    g1, g2 = _depth_gradient(model, q, 1.0 - a, 1.0 - b)
    model.check_invertible(q)
    (j11, j12), (j21, j22) = model.jacobian_entries(float(q[0]), float(q[1]))
    det = j11 * j22 - j12 * j21
    return (g2 * j11 - g1 * j12) / det          # ∇h_cm · J⁻¹ [0, 1], in floats (every stance sample)


def stopping_force(mass: float, gravity: float, velocity: float, remaining: float) -> float:
    """(G1): the ground force that stops ``velocity`` (z up) at a constant deceleration in ``remaining``."""
    if velocity >= 0.0:
        return mass * gravity
    return mass * gravity + mass * velocity * velocity / (2.0 * max(remaining, 1e-6))


def _pinned_foot_inertia(model: LegModel, q1: float, q2: float, reflected,
                         entries=None) -> tuple[float, float]:
    """(m, σ) at the pose: the leg's effective mass along x2 (the hip's height above the pinned foot,
    2 T / ẋ2²) and the CoM's share σ = dh_cm/dx2. The links uniform (each its mass at its midpoint, a
    rod's m l² / 12 about it), the hip block on the rail; ``reflected``: the rotors' inertia at the
    joints [kg m²]; ``entries``: J at the pose when the caller has it."""
    (j11, j12), (j21, j22) = entries if entries is not None else model.jacobian_entries(q1, q2)
    det = j11 * j22 - j12 * j21
    rate1, rate2 = -j12 / det, j11 / det          # q̇ per unit ẋ2: J⁻¹ [0, 1] (the corrected Eq. 13)
    l1, l2 = model.l1, model.l2
    s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
    rate12 = rate1 + rate2
    # Per unit ẋ2 (the hip rises at ẋ2 over the pinned foot): a point at depth d below the hip rises at
    # 1 - ḋ and moves sideways at ẋ1 of its hip-frame position.
    thigh_x, thigh_z = 0.5 * l1 * c1 * rate1, 1.0 + 0.5 * l1 * s1 * rate1
    shank_x = l1 * c1 * rate1 + 0.5 * l2 * c12 * rate12
    shank_z = 1.0 + l1 * s1 * rate1 + 0.5 * l2 * s12 * rate12
    m_t, m_s = model.thigh_mass, model.shank_mass
    mass = (model.hip_mass + m_t * (thigh_x * thigh_x + thigh_z * thigh_z)
            + m_s * (shank_x * shank_x + shank_z * shank_z)
            + m_t * l1 * l1 / 12.0 * rate1 * rate1 + m_s * l2 * l2 / 12.0 * rate12 * rate12
            + reflected[0] * rate1 * rate1 + reflected[1] * rate2 * rate2)
    share = (model.hip_mass + m_t * thigh_z + m_s * shank_z) / model.total_mass
    return mass, share


def ground_force_push(model: LegModel, q, height_rate: float, ground_force: float, gravity: float,
                      reflected=(0.0, 0.0), step: float = 1e-4) -> float:
    """The push F along x2 (τ = Jᵀ [0, F], Eq. 4) that makes the ground's vertical force ``ground_force``
    with the foot pinned: the inverse dynamics of the one freedom the rail and the foot leave.

    Eq. 4 maps a foot force to torques for a massless leg; with the thigh and shank (11 of the 19 kg)
    the ground force is not the push. With u = ẋ2, the effective mass m(x2) and the CoM share σ(x2)
    (``_pinned_foot_inertia``), Lagrange's equation along x2 and the CoM's vertical motion are

        m u̇ + ½ m' u² + M g σ = F,        F_g = M g + M (σ u̇ + σ' u²)

    (' = d/dx2, taken by a difference ``step`` along the pinned-foot path), so for the wanted F_g:
    u̇ = ((F_g - M g)/M - σ' u²) / σ and F = m u̇ + ½ m' u² + M g σ. At rest F = M g σ, not M g: the
    links' weight the ground carries through the shank is not pushed by the joints."""
    q1, q2 = float(q[0]), float(q[1])
    entries = (j11, j12), (j21, j22) = model.jacobian_entries(q1, q2)
    mass, share = _pinned_foot_inertia(model, q1, q2, reflected, entries)
    det = j11 * j22 - j12 * j21
    ahead = _pinned_foot_inertia(model, q1 - j12 / det * step, q2 + j11 / det * step, reflected)
    mass_slope, share_slope = (ahead[0] - mass) / step, (ahead[1] - share) / step
    total = model.total_mass
    u = float(height_rate)
    acceleration = ((float(ground_force) - total * gravity) / total - share_slope * u * u) / share
    return mass * acceleration + 0.5 * mass_slope * u * u + total * gravity * share


def hold_torques(model: LegModel, q, force: float) -> np.ndarray:
    """τ = Jᵀ [0, F] (Eq. 4): the joint torques with which the foot pushes the ground with ``force``."""
    return np.array(push_torques(model, q, force))


def push_torques(model: LegModel, q, force: float, torque_limit=None) -> tuple[float, float]:
    """``hold_torques`` in floats, scaled together into ``torque_limit`` (per joint, as
    ``limit_torques``) when one is given: the stance's torques every sample, where numpy's per-call
    cost on two-element arrays (≈ 10 µs for Jᵀ and the scaling) was half the strategy's sample."""
    _, (j21, j22) = model.jacobian_entries(float(q[0]), float(q[1]))
    torques = j21 * float(force), j22 * float(force)
    return torques if torque_limit is None else _scaled_into(torques, torque_limit)


def _scaled_into(torques, torque_limit) -> tuple[float, float]:
    """Two torques scaled together into their per-joint limits (the foot force keeps its direction)."""
    torque1, torque2 = float(torques[0]), float(torques[1])
    ratio = max(abs(torque1) / float(torque_limit[0]), abs(torque2) / float(torque_limit[1]))
    return (torque1 / ratio, torque2 / ratio) if ratio > 1.0 else (torque1, torque2)


@dataclass(frozen=True)
class GuidanceStroke:
    hip_descent: float            # [m] hip travel relative to the foot the plan may use
    com_end_height: float         # [m] h_end: CoM height above the foot at its end
    com_descent: float            # [m] the CoM travel it gives
    plateau_force: float          # [N] F_p = M g + M v² / (2 d_cm)
    peak_torque: float            # [N m] the larger joint torque holding F_p at the deepest pose
    limited_by: str               # 'joint limits' | 'torque limit'


def guidance_stroke(model: LegModel, mapping, allowed_descent: float, speed: float, gravity: float,
                    torque_limit, stroke_fraction: float = 0.9, steps: int = 40) -> GuidanceStroke:
    """The deepest usable stroke from the touchdown pose for a touchdown at ``speed`` (m/s, > 0).

    ``allowed_descent`` is what the joint limits leave (``available_stroke``); of it ``stroke_fraction``
    is planned (the rest is the guidance's margin). Deeper strokes lower the plateau force but fold the
    knee, whose lever grows: the stroke is shortened until the torques Jᵀ [0, F_p] at the deepest pose are
    within ``torque_limit`` (per joint, N m).
    """
    if not allowed_descent > 1e-3:
        raise ValueError(f'only {allowed_descent * 1000:.1f} mm of hip travel left before a joint limit')
    M = model.total_mass
    q0 = mapping.touchdown_position
    h0 = model.com_height_above_foot(float(q0[0]), float(q0[1]))
    if isinstance(torque_limit, (int, float)):
        limit1 = limit2 = float(torque_limit)
    else:
        limit1, limit2 = (float(v) for v in torque_limit)
    foot_x1, foot_x2 = float(mapping.foot[0]), float(mapping.foot[1])
    # In floats, pose by pose (the touchdown sample's work: with numpy arrays per pose the 40 candidates
    # took up to 2 ms there, a missed control step).
    best = None
    for i in range(steps):
        descent = allowed_descent * stroke_fraction * (1.0 - i / steps)
        if descent < 1e-3:
            break
        angles = model.inverse_angles(foot_x1, foot_x2 - descent, mapping.knee_positive)
        if angles is None:
            continue
        h_end = model.com_height_above_foot(*angles)
        d_cm = h0 - h_end
        if d_cm <= 0.0:
            continue
        force = stopping_force(M, gravity, -speed, d_cm)
        _, (j21, j22) = model.jacobian_entries(*angles)      # τ = Jᵀ [0, F] (Eq. 4, hold_torques)
        torque1, torque2 = abs(j21 * force), abs(j22 * force)
        candidate = (descent, h_end, d_cm, force, max(torque1, torque2))
        if torque1 <= limit1 and torque2 <= limit2:
            return GuidanceStroke(*(float(v) for v in candidate),
                                  'joint limits' if i == 0 else 'torque limit')
        if best is None or candidate[4] < best[4]:
            best = candidate
    if best is None:
        raise ValueError('no pose along the stroke is reachable with the foot pinned')
    # No stroke keeps within the limit: the one that asks the least torque (the firmware clips the rest).
    return GuidanceStroke(*(float(v) for v in best), 'torque limit')


def limit_torques(torques, torque_limit) -> np.ndarray:
    """Torques scaled together into ``torque_limit`` (the foot force keeps its direction)."""
    return np.array(_scaled_into(torques, np.broadcast_to(np.asarray(torque_limit, float), (2,))))


def retraction_rate(fall_speed: float, fraction: float, retracted: float, limit: float) -> float:
    """Pre-contact retraction of the foot towards the hip [m/s, >= 0], the ``proportional`` profile:
    ``fraction`` of the fall speed so far, until ``limit`` metres are retracted. The foot then meets the
    ground at (1 - fraction) of the hip's speed, which lowers the force of the first milliseconds that
    no command after the contact can reach (the bus and the loop delay)."""
    if fraction <= 0.0 or retracted >= limit or not math.isfinite(fall_speed):
        return 0.0
    return max(0.0, fraction * fall_speed)


def quadratic_retraction_rate(fall_speed: float, foot_speed: float, retracted: float, limit: float) -> float:
    """Pre-contact retraction [m/s, >= 0], the ``quadratic`` profile: v² / (4 v_f) of the fall speed v,
    and v - v_f once v > 2 v_f (the two meet with the same slope there), until ``limit`` metres are
    retracted. The foot falls at v - v²/(4 v_f), never faster than ``foot_speed`` v_f.

    Why the square: the impact is set by the foot's speed at the contact, the cost (the hip falls the
    retracted distance farther, and that travel is missing from the stroke) by the distance retracted.
    A share of the speed that grows with the speed retracts late in the fall: over a hip fall h from
    rest, the same share ρ at the contact costs ρ h proportionally and 2/3 ρ h here (∫ v²/(4 v_f) dt
    = v³ / (12 g v_f), v = g t); for the same foot drop and the same foot speed at the contact, 0.41-0.46
    of the proportional profile's distance over 50-200 mm (its early retraction lengthens the hip's
    fall, so the hip lands faster still; test_guidance.py).
    """
    if not foot_speed > 0.0 or retracted >= limit or not math.isfinite(fall_speed) or fall_speed <= 0.0:
        return 0.0
    if fall_speed > 2.0 * foot_speed:
        return fall_speed - foot_speed
    return fall_speed * fall_speed / (4.0 * foot_speed)


def fall_extension_rate(fall_speed: float, share: float, extended: float, limit: float) -> float:
    """Foot extension away from the hip early in the fall [m/s, >= 0]: ``share`` κ of the fall speed v
    so far, until ``limit`` metres are extended (then the retraction takes over). The foot falls at
    (1 + κ) v meanwhile.

    Why a share of the speed and not a fast step: where the ground comes before the extension is done,
    the foot lands at (1 + κ) v with the hip having fallen 1 / (1 + κ) of the clearance, so at
    sqrt(1 + κ) times the foot speed the leg would have had without it (the impact, on stiff ground)
    and 1 / (1 + κ) of the energy (the stance) — bounded at every height. A step of a fixed speed adds
    that speed to a short drop's impact whatever the drop: 2 m/s gave 2.9 x the cubic's peak at 10-20
    mm (bench/results/fall_extension_step_prototype.md)."""
    if not share > 0.0 or extended >= limit or not math.isfinite(fall_speed) or fall_speed <= 0.0:
        return 0.0
    return share * fall_speed
