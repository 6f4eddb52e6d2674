"""Stopping guidance (guidance.py and the stopping_guidance strategy): the law, the CoM state from the
joints, the stroke from the pose, joint limits, speed and torque, the pre-contact retraction, the stance."""
from __future__ import annotations

import math

import numpy as np
import pytest

from leg_buffer_control.guidance import (com_depth, com_share, com_velocity, fall_extension_rate,
                                         guidance_stroke, hold_torques, limit_torques, push_torques, quadratic_retraction_rate,
                                         retraction_rate, stopping_force)
from leg_buffer_control.joint_mapping import FootPinnedMapping
from leg_buffer_control.strategies import (EFFORT, VELOCITY, StoppingGuidanceStrategy, available_extension,
                                           available_stroke)
from leg_common.leg_model import LegModel, UnreachableError

MODEL = LegModel(0.3, 0.3, 8.0, 8.0, 3.0)
Q0 = np.array((-math.pi / 6, math.pi / 3))        # the touchdown pose: foot under the hip
M, G = MODEL.total_mass, 9.81


class Leg:
    hip_mass, thigh_mass, shank_mass, gravity = 8.0, 8.0, 3.0, 9.81
    total_mass = 19.0
    weight = 19.0 * 9.81
    position_min = (-math.pi / 2, 0.05)
    position_max = (math.pi / 2, 2.6)


class Settings:
    stance_control = 'joint_rates'
    stroke_fraction = 0.9
    torque_fraction = 0.9
    spin_up_time = 0.005
    retraction_profile = 'proportional'
    retraction_foot_speed = 2.0
    retraction = 0.2
    retraction_limit = 0.05
    fall_extension = 0.0
    fall_extension_share = 1.0
    impedance_damping = 1000.0
    force_switch_time = 0.01
    force_model = 'static'
    force_damping = 300.0
    hold_time = 0.6
    hold_stiffness = 20.0


def stop(speed, stroke, shortfall=1.0, shortfall_time=0.0, dt=1e-4):
    """A point mass under the law (G1); the force realised is ``shortfall`` x F_d before ``shortfall_time``."""
    v, s, t, forces = -speed, stroke, 0.0, []
    while v < -0.01 and s > 0.0:          # the strategy's stop: 1 cm/s
        force = stopping_force(M, G, v, s) * (shortfall if t < shortfall_time else 1.0)
        forces.append(force)
        v += (force / M - G) * dt
        s += v * dt
        t += dt
    return v, s, np.array(forces)


def test_the_law_stops_at_a_constant_force_equal_to_the_bound_within_the_stroke():
    v, s, forces = stop(1.4, 0.2)
    bound = M * G + M * 1.4 ** 2 / (2 * 0.2)
    assert v >= -0.01 and s > 0.0                         # stopped, within the stroke
    assert forces.max() == pytest.approx(bound, rel=0.02)
    assert forces.max() / forces[:-5].min() < 1.02         # constant: the smallest peak there is


def test_the_law_corrects_an_early_shortfall_from_the_measured_state():
    # The force falls 40 % short in the first 30 ms (a soft pad's onset, the actuators' lag): the
    # law asks for more afterwards and still stops within the stroke, its peak above the bound.
    v, s, forces = stop(1.4, 0.2, shortfall=0.6, shortfall_time=0.03)
    assert v >= -0.01 and s > 0.0
    assert forces.max() > M * G + M * 1.4 ** 2 / 0.4
    assert stopping_force(M, G, 0.1, 0.1) == pytest.approx(M * G)      # rising: only the weight


def pose_path(q0, descent_rate, t):
    mapping = FootPinnedMapping(MODEL, q0)
    return mapping.pose(-descent_rate * t)


def test_com_velocity_and_share_match_the_geometry_along_a_pinned_foot_path():
    rate, t, h = 1.2, 0.05, 1e-5
    q_a, q_b = pose_path(Q0, rate, t - h), pose_path(Q0, rate, t + h)
    q = pose_path(Q0, rate, t)
    qd = (q_b - q_a) / (2 * h)
    hip_velocity = -rate                     # the hip descends at ``rate`` above a pinned foot at rest
    hip_height = lambda tau: -rate * tau                                        # noqa: E731
    com_height = [hip_height(tau) - com_depth(MODEL, *pose_path(Q0, rate, tau)) for tau in (t - h, t + h)]
    assert com_velocity(MODEL, q, qd, hip_velocity) == pytest.approx((com_height[1] - com_height[0]) / (2 * h),
                                                                    rel=1e-4)
    share = com_share(MODEL, q)
    heights = [MODEL.com_height_above_foot(*qq) for qq in (q_a, q_b)]
    assert share == pytest.approx((heights[1] - heights[0]) / (-rate * 2 * h), rel=1e-4)
    assert 0.5 < share < 1.0                 # the CoM moves less than the hip (the shank stays behind)


def test_the_stroke_follows_from_the_pose_the_joint_limits_the_speed_and_the_torque():
    mapping = FootPinnedMapping(MODEL, Q0)
    allowed = available_stroke(MODEL, Q0, Leg.position_min, Leg.position_max, 0.02)
    slow = guidance_stroke(MODEL, mapping, allowed, 1.0, G, (108.0, 108.0))
    assert slow.limited_by == 'joint limits'
    assert slow.hip_descent == pytest.approx(0.9 * allowed)
    assert 0.0 < slow.com_descent < slow.hip_descent
    # A slow touchdown needs little more than the weight, whose lever grows as the knee folds: a
    # tight torque limit shortens the stroke to the deepest pose that holds it.
    short = guidance_stroke(MODEL, mapping, allowed, 0.5, G, (50.0, 50.0))
    assert short.limited_by == 'torque limit' and short.hip_descent < slow.hip_descent
    assert np.all(np.abs(hold_torques(MODEL, mapping.pose(-short.hip_descent), short.plateau_force)) <= 50.0)
    assert guidance_stroke(MODEL, mapping, allowed, 0.5, G, (45.0, 45.0)).hip_descent < short.hip_descent
    # A faster touchdown asks more force for the same stroke; none within 45 N m: the least torque.
    fast = guidance_stroke(MODEL, mapping, allowed, 2.0, G, (108.0, 108.0))
    assert fast.plateau_force > slow.plateau_force
    least = guidance_stroke(MODEL, mapping, allowed, 1.0, G, (45.0, 45.0))
    assert least.peak_torque > 45.0 and least.limited_by == 'torque limit'
    crouched = np.array((-1.0, 2.0))          # a pose nearer the knee limit leaves less travel
    allowed_crouched = available_stroke(MODEL, crouched, Leg.position_min, Leg.position_max, 0.02)
    deep = guidance_stroke(MODEL, FootPinnedMapping(MODEL, crouched), allowed_crouched, 1.0, G, (108.0, 108.0))
    assert deep.hip_descent < slow.hip_descent
    with pytest.raises(ValueError, match='hip travel left'):
        guidance_stroke(MODEL, mapping, 0.0005, 1.0, G, (108.0, 108.0))


def _stroke_one_pose_at_a_time(mapping, allowed, speed, limits, fraction=0.9, steps=40):
    """The definition, pose by pose (mapping.pose, stopping_force, hold_torques): what the one-pass
    ``guidance_stroke`` of the touchdown sample must equal."""
    h0 = MODEL.com_height_above_foot(*mapping.touchdown_position)
    best = None
    for i in range(steps):
        descent = allowed * fraction * (1.0 - i / steps)
        if descent < 1e-3:
            break
        try:
            q = mapping.pose(-descent)
        except UnreachableError:
            continue
        d_cm = h0 - MODEL.com_height_above_foot(*q)
        if d_cm <= 0.0:
            continue
        force = stopping_force(M, G, -speed, d_cm)
        torque = np.abs(hold_torques(MODEL, q, force))
        if np.all(torque <= limits):
            return descent, force, 'joint limits' if i == 0 else 'torque limit'
        if best is None or torque.max() < best[3]:
            best = (descent, force, 'torque limit', torque.max())
    return best[:3]


def _allowed_by_bisection(q0, margin):
    mapping = FootPinnedMapping(MODEL, q0)
    low_limit, high_limit = np.add(Leg.position_min, margin), np.subtract(Leg.position_max, margin)

    def inside(descent):
        try:
            q = mapping.pose(-descent)
        except UnreachableError:
            return False
        return bool(np.all(q >= low_limit) and np.all(q <= high_limit))
    low, high = 0.0, float(mapping.foot[1]) - 1e-9
    if not inside(0.0):
        return 0.0
    if inside(high):
        return high
    for _ in range(60):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if inside(middle) else (low, middle)
    return low


def test_the_closed_form_travel_to_the_joint_limits_equals_the_bisection_on_many_poses():
    rng = np.random.default_rng(7)
    poses = [Q0, (-1.0, 2.0), (-0.2, 0.5), (0.3, 1.2)] + [
        (rng.uniform(-1.4, 1.0), rng.uniform(0.2, 2.4)) for _ in range(300)]
    poses = [q for q in poses if MODEL.forward(q)[1] > 0.05]          # feet below the hip
    assert len(poses) > 150
    for q0 in poses:
        q0 = np.asarray(q0, float)
        for margin in (0.0, 0.02, 0.1):
            assert available_stroke(MODEL, q0, Leg.position_min, Leg.position_max, margin) == \
                pytest.approx(_allowed_by_bisection(q0, margin), abs=1e-9), (q0, margin)


@pytest.mark.parametrize('q0', [Q0, (-1.0, 2.0), (-0.2, 0.5), (0.3, 1.2)])
def test_the_touchdown_samples_one_pass_searches_equal_the_pose_by_pose_definition(q0):
    q0 = np.asarray(q0, float)
    allowed = available_stroke(MODEL, q0, Leg.position_min, Leg.position_max, 0.02)
    mapping = FootPinnedMapping(MODEL, q0)
    for speed in (0.0, 0.5, 1.0, 1.6, 2.5):
        for limits in ((108.0, 108.0), (50.0, 50.0), (45.0, 45.0), (20.0, 108.0)):
            stroke = guidance_stroke(MODEL, mapping, allowed, speed, G, limits)
            descent, force, limited_by = _stroke_one_pose_at_a_time(mapping, allowed, speed, np.array(limits))
            assert (stroke.hip_descent, stroke.plateau_force, stroke.limited_by) == \
                (pytest.approx(descent, abs=1e-12), pytest.approx(force, rel=1e-12), limited_by)


def test_the_float_stance_torques_are_those_of_the_arrays():
    """push_torques (the stance's every sample, in floats) against Jᵀ [0, F] and the scaling in numpy."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = (rng.uniform(-0.6, 0.6), rng.uniform(0.3, 2.5))
        force = rng.uniform(-200.0, 2000.0)
        limits = tuple(rng.uniform(5.0, 120.0, 2))
        expected = limit_torques(MODEL.jacobian(np.array(q)).T @ np.array((0.0, force)), limits)
        assert np.allclose(push_torques(MODEL, q, force, limits), expected, rtol=1e-12, atol=1e-12)
        assert np.allclose(push_torques(MODEL, q, force), hold_torques(MODEL, q, force), rtol=1e-12)
        rate1, rate2 = MODEL.joint_rates(q, (0.0, 1.0))
        g1, g2 = (com_depth(MODEL, q[0] + h, q[1] + k) for h, k in ((1e-7, 0.0), (0.0, 1e-7)))
        depth = com_depth(MODEL, *q)
        foot = MODEL.foot_point(*q)[1]
        foot1, foot2 = (MODEL.foot_point(q[0] + h, q[1] + k)[1] for h, k in ((1e-7, 0.0), (0.0, 1e-7)))
        # dh_cm/dx2 = ∇(foot depth - CoM depth) · J⁻¹ [0, 1], by finite differences of Eq. 1
        share = ((foot1 - foot) - (g1 - depth)) / 1e-7 * rate1 + ((foot2 - foot) - (g2 - depth)) / 1e-7 * rate2
        assert com_share(MODEL, q) == pytest.approx(share, rel=1e-5)


def test_torques_are_scaled_together_and_the_retraction_stops_at_its_limit():
    assert np.allclose(limit_torques((200.0, -100.0), (100.0, 100.0)), (100.0, -50.0))
    assert np.allclose(limit_torques((20.0, -10.0), (100.0, 100.0)), (20.0, -10.0))
    assert retraction_rate(1.0, 0.2, 0.0, 0.05) == pytest.approx(0.2)
    assert retraction_rate(1.0, 0.2, 0.05, 0.05) == 0.0
    assert retraction_rate(1.0, 0.0, 0.0, 0.05) == 0.0


def strategy(**changes):
    settings = Settings()
    for key, value in changes.items():
        setattr(settings, key, value)
    return StoppingGuidanceStrategy(MODEL, Leg, settings, (120.0, 120.0), (40.0, 40.0), 0.02, 0.001)


def test_in_the_fall_the_foot_retracts_towards_the_hip_until_the_limit():
    s = strategy(retraction=0.5, retraction_limit=0.01)
    s.prepare(Q0)
    rates = s.fall_command(0.0, Q0, np.zeros(2), 0.2)
    foot_rate = MODEL.jacobian(Q0) @ np.array(rates)
    assert foot_rate[0] == pytest.approx(0.0, abs=1e-9) and foot_rate[1] == pytest.approx(-0.1)
    t, speed = 0.0, 0.2
    while rates != (0.0, 0.0) and t < 1.0:
        t += 0.001
        speed += G * 0.001
        rates = s.fall_command(t, Q0, np.zeros(2), speed)
    assert rates == (0.0, 0.0) and 0.01 <= s._retracted < 0.012
    assert strategy(retraction=0.0).fall_command(0.0, Q0, np.zeros(2), 1.0) is None
    assert strategy(retraction_profile='none').fall_command(0.0, Q0, np.zeros(2), 1.0) is None


def test_the_fall_extension_moves_the_foot_down_first_then_the_retraction_takes_over():
    assert fall_extension_rate(1.0, 1.0, 0.0, 0.02) == pytest.approx(1.0)
    assert fall_extension_rate(1.0, 0.5, 0.0, 0.02) == pytest.approx(0.5)
    assert fall_extension_rate(1.0, 1.0, 0.02, 0.02) == 0.0
    assert fall_extension_rate(float('nan'), 1.0, 0.0, 0.02) == 0.0
    assert fall_extension_rate(1.0, 0.0, 0.0, 0.02) == 0.0
    s = strategy(retraction_profile='quadratic', fall_extension=0.02, fall_extension_share=1.0)
    s.prepare(Q0)
    t, speed, feet = 0.03, G * 0.03, []
    while t < 0.3:
        rates = s.fall_command(t, Q0, np.zeros(2), speed)
        feet.append((MODEL.jacobian(Q0) @ np.array(rates))[1])    # x2: the hip's height above the foot
        t += 0.001
        speed += G * 0.001
    feet = np.array(feet)
    assert feet[0] == pytest.approx(G * 0.03) and np.all(feet[:5] > 0.0)     # away from the hip, at v
    extending = int(np.argmax(feet <= 0.0))
    # The 20 mm at the fall speed g t from 30 ms: until g (t² - 0.03²) / 2 = 0.02, t ~ 72 ms.
    assert abs(extending - (math.sqrt(2 * 0.02 / G + 0.03 ** 2) - 0.03) * 1000) <= 2
    assert s._extended == pytest.approx(0.02, abs=0.001)
    assert feet[extending] < 0.0 and np.all(feet[extending:] <= 0.0)   # then the retraction, to its limit
    # Off by default: the fall is the retraction's alone.
    plain = strategy(retraction_profile='quadratic')
    plain.prepare(Q0)
    assert (MODEL.jacobian(Q0) @ np.array(plain.fall_command(0.03, Q0, np.zeros(2), G * 0.03)))[1] < 0.0
    # No retraction and no extension: the joints hold, as before.
    none = strategy(retraction_profile='none', fall_extension=0.02)
    none.prepare(Q0)
    assert none.fall_command(0.03, Q0, np.zeros(2), 0.3) is not None
    assert strategy(retraction_profile='none').fall_command(0.03, Q0, np.zeros(2), 0.3) is None


def test_the_fall_extension_stops_short_of_the_joint_limits_and_the_straight_leg():
    # From the touchdown pose (knee 60 deg, foot 0.520 m below the hip) the leg is straight at 0.600 m:
    # with the knee's limit at 0.05 rad and a margin of 0.02 rad, 2 x 0.3 cos(0.035) = 0.5996 m.
    reach = available_extension(MODEL, Q0, Leg.position_min, Leg.position_max, 0.02)
    assert reach == pytest.approx(2 * 0.3 * math.cos(0.035) - MODEL.foot_point(*Q0)[1], abs=1e-6)
    q1, q2 = MODEL.inverse_angles(0.0, MODEL.foot_point(*Q0)[1] + reach, True)
    assert q2 == pytest.approx(0.07, abs=1e-6)
    # A pose already at the knee's limit has none; the strategy never asks for more than there is.
    assert available_extension(MODEL, np.array((-0.035, 0.07)), Leg.position_min, Leg.position_max, 0.02) \
        == pytest.approx(0.0, abs=1e-6)
    s = strategy(fall_extension=0.2)
    s.prepare(Q0)
    assert s._extension == pytest.approx(reach)


def test_the_quadratic_retraction_grows_with_the_square_of_the_speed_and_caps_the_foot_speed():
    foot = 2.0
    for v in (0.5, 1.0, 2.0, 3.9):
        assert quadratic_retraction_rate(v, foot, 0.0, 0.05) == pytest.approx(v * v / (4 * foot))
    for v in (4.0, 4.5, 8.0):   # beyond 2 v_f the foot falls at v_f
        assert v - quadratic_retraction_rate(v, foot, 0.0, 0.05) == pytest.approx(foot)
    # the two pieces meet with the same value and slope at 2 v_f (no step in the joint rate command)
    h = 1e-6
    below, above = (quadratic_retraction_rate(2 * foot + d, foot, 0.0, 0.05) for d in (-h, h))
    assert above - below == pytest.approx(2 * h, rel=1e-3)
    assert all(v - quadratic_retraction_rate(v, foot, 0.0, 0.05) <= foot + 1e-12 for v in np.linspace(0, 10, 101))
    assert quadratic_retraction_rate(1.0, foot, 0.05, 0.05) == 0.0
    assert quadratic_retraction_rate(-1.0, foot, 0.0, 0.05) == 0.0
    assert quadratic_retraction_rate(float('nan'), foot, 0.0, 0.05) == 0.0


def _fall_until_contact(rate_of, foot_drop, dt=1e-5):
    """A free fall from rest whose foot retracts at rate_of(v); until the foot has fallen foot_drop:
    (hip speed, foot speed at the contact, distance retracted)."""
    v = hip = retracted = 0.0
    while hip - retracted < foot_drop:
        rate = rate_of(v)
        retracted += rate * dt
        hip += v * dt
        v += G * dt
    return v, v - rate_of(v), retracted


@pytest.mark.parametrize('foot_drop', [0.05, 0.1, 0.2])
def test_for_the_same_foot_speed_at_the_contact_the_quadratic_retraction_costs_less_than_half_the_travel(foot_drop):
    """The design claim of the quadratic profile (guidance.quadratic_retraction_rate): the foot meets the
    ground as slowly as under the proportional profile with the share that gives the same foot speed,
    after retracting less than half as far (0.41-0.46 x over 50-200 mm: the retraction that starts early
    also lengthens the hip's fall, which makes the hip faster still)."""
    foot = 2.0
    speed, foot_speed, quadratic = _fall_until_contact(lambda v: quadratic_retraction_rate(v, foot, 0.0, 1.0),
                                                       foot_drop)
    assert foot_speed < 0.9 * speed                   # it does retract
    low, high = 0.0, 0.9                              # the proportional share with the same foot speed
    for _ in range(30):
        share = 0.5 * (low + high)
        _, foot_speed_p, proportional = _fall_until_contact(lambda v: retraction_rate(v, share, 0.0, 1.0),
                                                            foot_drop, dt=1e-4)
        low, high = (share, high) if foot_speed_p > foot_speed else (low, share)
    assert foot_speed_p == pytest.approx(foot_speed, rel=0.01)
    assert 0.35 < quadratic / proportional < 0.5


def test_the_stance_commands_the_stop_and_then_stands_without_creeping():
    s = strategy()
    s.start(0.0, Q0, -1.4)
    step = s.step(0.001, Q0, np.zeros(2))
    assert not step.done and s.mode == VELOCITY
    # The hip's rate relative to the foot keeps the CoM's speed (momentum) at first: faster than the CoM.
    assert step.planned_hip_velocity < -1.4
    rates = np.array(step.values)
    assert (MODEL.jacobian(Q0) @ rates)[1] < -1.4 - 1e-3           # the hip goes down relative to the foot
    # Stopped (the CoM at rest): the leg holds the pose it stopped in, the weight fed forward.
    s.hip_velocity = 0.0
    still = s.step(0.1, Q0, np.zeros(2))
    expected = hold_torques(MODEL, Q0, (8.0 + 8.0) * G) / 40.0
    assert np.allclose(still.values, expected)
    drifted = s.step(0.11, Q0 + np.array((0.0, 0.01)), np.zeros(2))
    assert drifted.values[1] < still.values[1]                        # the position term pulls it back
    assert s.step(0.6, Q0, np.zeros(2)).done


def test_the_task_impedance_commands_only_the_hip_height_with_the_hip_compliant():
    s = strategy(stance_control='task_impedance')
    s.start(0.0, Q0, -1.4)
    assert s.mode == EFFORT
    q = FootPinnedMapping(MODEL, Q0).pose(-0.05)
    s.hip_velocity = -1.2                      # the hip falls at 1.2 m/s above the pinned foot
    step = s.step(0.02, q, MODEL.joint_rates(q, (0.0, -1.2)))
    torques = np.array(step.values)
    foot_force = np.linalg.solve(MODEL.jacobian(q).T, torques)       # τ = Jᵀ F  (Eq. 4)
    assert foot_force[0] == pytest.approx(0.0, abs=1e-6)             # nothing along x1
    assert foot_force[1] > M * G                                     # pushing the stop
    assert abs(torques[0]) < 0.2 * abs(torques[1])                   # the hip nearly free, the knee works


def test_spin_up_then_force_spins_up_with_rates_then_is_a_force_source_and_stands_in_velocity_mode():
    """spin_up_then_force: the first force_switch_time exactly the joint_rates command (the velocity
    step that spins the links up), then effort mode τ = Jᵀ [0, F_d − D_f (ẋ2 − S)] within the stance's
    torque limit (nothing along x1: the ground in series takes the compression the force needs), and
    the stand back in velocity mode with the drive's reference restarted at the pose (as the drive
    restarts it on a change of mode)."""
    kp, kd = 1000.0, 40.0
    rates_only = StoppingGuidanceStrategy(MODEL, Leg, Settings(), (120.0, 120.0), (kd, kd), 0.02, 0.001, (kp, kp))
    settings = Settings()
    settings.stance_control = 'spin_up_then_force'
    s = StoppingGuidanceStrategy(MODEL, Leg, settings, (120.0, 120.0), (kd, kd), 0.02, 0.001, (kp, kp))
    for x in (rates_only, s):
        x.start(0.0, Q0, -1.4)
    assert s.mode == VELOCITY
    for k in range(1, 10):                                   # 1-9 ms: the spin-up, as joint_rates
        t = 0.001 * k
        a, b = rates_only.step(t, Q0, np.zeros(2)), s.step(t, Q0, np.zeros(2))
        assert s.mode == VELOCITY and np.allclose(a.values, b.values)
    q = FootPinnedMapping(MODEL, Q0).pose(-0.02)
    s.hip_velocity = -1.3
    qd = MODEL.joint_rates(q, (0.0, -1.3))
    step = s.step(0.012, q, qd)
    assert s.mode == EFFORT
    torques = np.array(step.values)
    foot_force = np.linalg.solve(MODEL.jacobian(q).T, torques)          # τ = Jᵀ F (Eq. 4)
    assert foot_force[0] == pytest.approx(0.0, abs=1e-6)
    height_rate = (MODEL.jacobian(q) @ qd)[1]
    expected = s.last_force_demand - settings.force_damping * (height_rate - step.planned_hip_velocity)
    assert np.all(np.abs(torques) < 0.9 * 120.0)              # within the stance's limit, unclipped
    assert foot_force[1] == pytest.approx(expected, rel=1e-6) and foot_force[1] > M * G
    # Stopped: velocity mode again, the weight fed forward through the rate; a fresh drive reference,
    # so no position term from the effort phase's motion.
    s.hip_velocity = 0.0
    still = s.step(0.1, q, np.zeros(2))
    assert s.mode == VELOCITY
    assert np.allclose(still.values, hold_torques(MODEL, q, (8.0 + 8.0) * G) / kd)


def test_the_force_switch_comes_at_the_same_sample_whatever_the_stamps_rounding():
    """0.21 − 0.20 is 0.00999999999999998 in floats, a message stamp's integer nanoseconds give 0.010000000:
    the switch at force_switch_time must fall on the same sample either way (it moved by one between the
    in-process path and the node set: 396.6 against 385.3 N on the default rig)."""
    settings = Settings()
    settings.stance_control = 'spin_up_then_force'
    s = StoppingGuidanceStrategy(MODEL, Leg, settings, (120.0, 120.0), (40.0, 40.0), 0.02, 0.001)
    s.start(0.20, Q0, -1.4)
    s.step(0.205, Q0, np.zeros(2))
    assert s.mode == VELOCITY
    s.step(0.21, Q0, np.zeros(2))
    assert s.mode == EFFORT


@pytest.mark.parametrize('profile', ['proportional', 'quadratic'])
def test_in_the_controller_the_fall_retracts_only_with_stopping_guidance_and_the_stance_follows(profile):
    import os
    import sys
    sys.path.insert(0, os.path.dirname(__file__))
    from test_controller import drop, make

    from leg_buffer_control.controller import Phase

    c = make(strategy='stopping_guidance', **{'stopping_guidance.retraction_limit': 0.01,
                                              'stopping_guidance.retraction_profile': profile})
    commands, leg = drop(c, after=100)
    falling = [cmd for cmd in commands if cmd.phase == Phase.FALLING]
    assert falling and all(cmd.mode == 'velocity' for cmd in falling)
    foot = [(MODEL.jacobian(leg_q) @ cmd.values)[1] for cmd, leg_q in zip(falling, [Q0] * len(falling))]
    assert min(foot) < -0.1                                     # the foot moves up towards the hip
    # From the confirmation at 30 ms (the fall started at 0), the 10 mm limit is reached at t with
    # 0.2 g (t² - 0.03²) / 2 = 0.01 (proportional: ~105 ms) or g² (t³ - 0.03³) / (12 x 2 m/s) = 0.01
    # (quadratic, v_f = 2 m/s: ~136 ms), the fall speed being g t: then held.
    if profile == 'proportional':
        limit_time = math.sqrt(2 * 0.01 / (0.2 * G) + 0.03 ** 2)
    else:
        limit_time = (0.01 * 12 * 2.0 / G ** 2 + 0.03 ** 3) ** (1 / 3)
    last = 50 + int(round(1000 * limit_time))
    assert np.any(commands[last - 5].values != 0.0) and np.all(commands[last + 5].values == 0.0)
    buffering = [cmd for cmd in commands if cmd.phase == Phase.BUFFERING]
    assert buffering and buffering[0].planned_hip_velocity < 0.0
    # Every other strategy holds the joints in the fall, as before.
    c = make(strategy='min_peak_force')
    commands, _ = drop(c, after=10)
    assert all(np.all(cmd.values == 0.0) for cmd in commands if cmd.phase == Phase.FALLING)


def test_through_a_drive_with_a_position_term_the_stance_gets_the_torque_it_asks_for():
    """The drive integrates every velocity it is sent (kp on p_ref − q, leg_common.actuator): a rate that
    carries a feed-forward torque (τ_ff / kd) winds into p_ref. Modelled with the drive's own law on a
    joint held in place, the torque the drive makes must stay what a damping-only loop would make of
    the same plan (kd × the uncompensated rate), step after step; without the compensation it grew by
    kp ∫ τ_ff/kd dt (the test fails so with the compensation taken out)."""
    from leg_common.actuator import VelocityReference

    kp, kd = 1000.0, 40.0
    damping_only = StoppingGuidanceStrategy(MODEL, Leg, Settings(), (120.0, 120.0), (kd, kd), 0.02, 0.001)
    with_kp = StoppingGuidanceStrategy(MODEL, Leg, Settings(), (120.0, 120.0), (kd, kd), 0.02, 0.001, (kp, kp))
    drives = [VelocityReference(120.0 / kp), VelocityReference(120.0 / kp)]
    for s in (damping_only, with_kp):
        s.start(0.0, Q0, -1.4)
    for drive, q in zip(drives, Q0):
        drive.reset(float(q))
    held = np.zeros(2)                                    # the joints do not move (the worst case)
    previous = None
    for k in range(1, 21):
        t = 0.001 * k
        wanted = np.array(damping_only.step(t, Q0, held).values)
        sent = np.array(with_kp.step(t, Q0, held).values)
        if previous is not None:                         # the drive moved its reference by what it got
            for i, drive in enumerate(drives):
                drive.advance(float(previous[i]), 0.001, float(Q0[i]))
        reference = np.array([d.position for d in drives])
        torque = kp * (reference - Q0) + kd * (sent - held)
        assert np.allclose(torque, kd * wanted, atol=1e-6), (k, torque, kd * wanted)
        previous = sent
    assert not np.allclose(sent, wanted)                 # it did take something out


def _pinned_path(height, foot_x1=None):
    """The pose with the hip ``height`` above the pinned foot (Eq. 2), the foot where Q0 puts it."""
    if foot_x1 is None:
        foot_x1 = MODEL.foot_point(*Q0)[0]
    return np.array(MODEL.inverse_angles(foot_x1, height, True))


def _kinetic_mass(height, reflected, dh=1e-6):
    """2 T / ẋ2² from the links' point velocities by finite differences of Eq. 1 along the pinned-foot path
    (independent of guidance's closed form): hip on the rail, uniform links, the rotors at the joints."""
    q_a, q_b = _pinned_path(height - dh), _pinned_path(height + dh)
    rate = (q_b - q_a) / (2 * dh)                      # q̇ per unit ẋ2

    def points(q, h):
        thigh = MODEL._point(MODEL_TRIG(q), 0.5, 0.0)
        shank = MODEL._point(MODEL_TRIG(q), 1.0, 0.5)
        # world (x, z) with the foot at the origin: the hip at height h, a point at depth d below it
        return [(-thigh[0], h - thigh[1]), (-shank[0], h - shank[1])]
    (ta, sa), (tb, sb) = points(q_a, height - dh), points(q_b, height + dh)
    vt = [(b - a) / (2 * dh) for a, b in zip(ta, tb)]
    vs = [(b - a) / (2 * dh) for a, b in zip(sa, sb)]
    m_t, m_s, l1, l2 = MODEL.thigh_mass, MODEL.shank_mass, MODEL.l1, MODEL.l2
    return (MODEL.hip_mass + m_t * (vt[0] ** 2 + vt[1] ** 2) + m_s * (vs[0] ** 2 + vs[1] ** 2)
            + m_t * l1 ** 2 / 12 * rate[0] ** 2 + m_s * l2 ** 2 / 12 * (rate[0] + rate[1]) ** 2
            + reflected[0] * rate[0] ** 2 + reflected[1] * rate[1] ** 2)


def MODEL_TRIG(q):
    from leg_common.leg_model import _trig
    return _trig(float(q[0]), float(q[1]))


def test_the_pinned_foot_inertia_is_the_kinetic_energy_of_the_links():
    from leg_buffer_control.guidance import _pinned_foot_inertia
    reflected = (0.0097, 0.0097)
    for height in (0.50, 0.45, 0.35, 0.25):
        q = _pinned_path(height)
        mass, share = _pinned_foot_inertia(MODEL, float(q[0]), float(q[1]), reflected)
        assert mass == pytest.approx(_kinetic_mass(height, reflected), rel=1e-6)
        assert share == pytest.approx(com_share(MODEL, q), rel=1e-9)
        assert MODEL.hip_mass < mass < MODEL.total_mass


def test_the_inverse_dynamics_push_gives_the_ground_force_it_was_asked_for():
    """At rest the push is M g σ (the joints do not carry the links' weight the shank puts on the ground).
    In motion: the pinned-foot leg integrated under that push, its CoM's acceleration from the CoM height
    (Eq. 1) by differences, M (g + z̈_cm) is the ground force asked for — which the static push (the
    wanted force itself) is not."""
    from leg_buffer_control.guidance import _pinned_foot_inertia, ground_force_push
    reflected = (0.0097, 0.0097)
    assert ground_force_push(MODEL, Q0, 0.0, MODEL.total_mass * G, G, reflected) == pytest.approx(
        MODEL.total_mass * G * com_share(MODEL, Q0), rel=1e-9)
    wanted, dt = 400.0, 1e-5

    def run(push_of):
        height, u, heights = float(MODEL.foot_point(*Q0)[1]), -2.0, []
        for _ in range(2000):                                  # 20 ms
            q = _pinned_path(height)
            mass, share = _pinned_foot_inertia(MODEL, float(q[0]), float(q[1]), reflected)
            ahead = _pinned_path(height + 1e-6)
            slope = (_pinned_foot_inertia(MODEL, float(ahead[0]), float(ahead[1]), reflected)[0] - mass) / 1e-6
            u += (push_of(q, u) - 0.5 * slope * u * u - MODEL.total_mass * G * share) / mass * dt
            height += u * dt
            q = _pinned_path(height)
            heights.append(MODEL.com_height_above_foot(float(q[0]), float(q[1])))
        z = np.array(heights)
        return MODEL.total_mass * (G + (z[2:] - 2 * z[1:-1] + z[:-2]) / dt ** 2)
    ground = run(lambda q, u: ground_force_push(MODEL, q, u, wanted, G, reflected))
    assert np.allclose(ground[10:], wanted, rtol=2e-3), (ground.min(), ground.max())
    static = run(lambda q, u: wanted)
    assert np.max(np.abs(static - wanted)) > 0.1 * wanted      # 330-404 N over the 20 ms
