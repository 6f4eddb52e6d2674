import math

import numpy as np
import pytest

from leg_buffer_control.joint_mapping import CenterOfMassModel, FootPinnedMapping
from leg_buffer_control.profiles import (CubicProfile, MinPeakForceProfile, SigmoidProfile,
                                         constant_deceleration_bound, ground_compliant_bound)
from leg_common.leg_model import LegModel

TOUCHDOWN = np.array([-math.pi / 6, math.pi / 3])


def integrate(f, t0, t1, n=20001):
    t = np.linspace(t0, t1, n)
    return np.trapezoid([f(x) for x in t], t)


@pytest.mark.parametrize('v_r', [-0.5, -1.0, -1.4, -2.0, -3.3])
def test_cubic_coefficients_equal_eq12_for_any_touchdown_velocity(v_r):
    p = CubicProfile(v_r, 0.3, 3.0)
    a, b, c, d = p.a, p.b, p.c, p.d
    assert a == pytest.approx(100 / 3 + 2000 / 27 * v_r, abs=1e-9)
    assert b == pytest.approx(-(10 + 100 / 3 * v_r), abs=1e-9)
    assert c == 0.0 and d == v_r


@pytest.mark.parametrize('v_r,T,a_end', [(-1.4, 0.3, 3.0), (-0.8, 0.25, 1.0), (-2.5, 0.5, 0.0)])
def test_cubic_boundary_conditions_and_monotone_for_negative_v(v_r, T, a_end):
    p = CubicProfile(v_r, T, a_end)
    assert p.velocity(0.0) == v_r and p.acceleration(0.0) == 0.0
    assert p.velocity(T - 1e-12) == pytest.approx(0.0, abs=1e-9)
    assert p.acceleration(T) == pytest.approx(a_end)
    assert p.b >= 0.0                       # the monotonicity condition of the docstring
    assert all(p.acceleration(t) >= -1e-12 for t in np.linspace(0, T, 301))
    assert -p.displacement(T) == pytest.approx(p.stroke)
    assert p.displacement(T) == pytest.approx(integrate(p.velocity, 0, T), abs=1e-8)


def test_cubic_with_positive_v_or_slow_touchdown_is_flagged():
    with pytest.raises(ValueError, match='negative'):
        CubicProfile(1.4)
    # v_r > -a_end T / 3: the cubic overshoots zero (not monotone, b < 0); the paper's sign matters.
    slow, limit = CubicProfile(-0.25, 0.3, 3.0), CubicProfile(-0.3, 0.3, 3.0)
    assert slow.b < 0.0 and min(slow.acceleration(t) for t in np.linspace(0, 0.3, 301)) < 0.0
    assert limit.b >= -1e-12 and min(limit.acceleration(t) for t in np.linspace(0, 0.3, 301)) >= -1e-9


@pytest.mark.parametrize('k', [2.0, 10.0, 25.0])
def test_sigmoid_is_monotone_s_shaped_and_consistent(k):
    p = SigmoidProfile(-1.4, 0.3, k)
    assert p.velocity(0.0) == -1.4 and p.velocity(0.3) == 0.0
    times = np.linspace(0.0, 0.3, 601)
    v = np.array([p.velocity(t) for t in times])
    assert np.all(np.diff(v) >= 0.0)
    accel = np.array([p.acceleration(t) for t in times])
    assert accel.argmax() == pytest.approx(300, abs=1)          # steepest in the middle (S shape)
    numeric = np.gradient(v, times)
    np.testing.assert_allclose(accel[5:-5], numeric[5:-5], rtol=1e-3, atol=1e-3)
    assert p.displacement(0.3) == pytest.approx(integrate(p.velocity, 0, 0.3), abs=1e-8)
    # Symmetric S: half the stroke of a constant speed over T.
    assert p.stroke == pytest.approx(1.4 * 0.3 / 2, rel=1e-9)


def com_model(stroke, masses=(8.0, 8.0, 3.0)):
    return CenterOfMassModel(FootPinnedMapping(LegModel(0.3, 0.3, *masses), TOUCHDOWN), stroke)


def planner(v=-1.4, stroke=0.23, **kw):
    args = dict(gravity=9.81, contact_stiffness=1e5, contact_damping=300.0, end_ramp_time=0.02)
    args.update(kw)
    return MinPeakForceProfile(v, stroke, com_model(stroke), **args)


def test_com_model_of_the_symmetric_leg_is_linear():
    model = com_model(0.2)
    # l1 = l2, foot under the hip: CoM = (m_h + 3/4 m_t + 1/4 m_s) / M of the hip height.
    ratio = (8 + 6 + 0.75) / 19
    assert model.com_descent(0.1) == pytest.approx(ratio * 0.1, rel=1e-9)
    hip, slope = model.hip_displacement(-ratio * 0.05)
    assert hip == pytest.approx(-0.05, rel=1e-9) and slope == pytest.approx(ratio)


@pytest.mark.parametrize('v', [-0.7, -1.4, -2.2])
def test_min_peak_force_plan_stops_the_com_within_the_stroke(v):
    p = planner(v)
    T = p.duration
    # Joints start at rest (no velocity step) and end at rest.
    assert p.velocity(0.0) == 0.0 and p.velocity(1e-9) == pytest.approx(0.0, abs=1e-5)
    assert p.velocity(T - 1e-9) == pytest.approx(0.0, abs=1e-4)
    assert p.com_velocity(0.0) == v and p.com_velocity(T) == pytest.approx(0.0, abs=1e-6)
    # The hip uses exactly the stroke it was given, and the displacement is the velocity's integral.
    assert p.stroke == pytest.approx(0.23, rel=1e-6)
    assert p.displacement(T) == pytest.approx(integrate(p.velocity, 0.0, T, 40001), abs=2e-5)


def test_min_peak_force_plan_is_near_the_constant_deceleration_bound_without_overshoot():
    v, stroke = -1.4, 0.23
    p = planner(v, stroke)
    mass, weight = 19.0, 19.0 * 9.81
    bound = constant_deceleration_bound(mass, 9.81, -v, p.com_stroke + weight / 1e5)
    times = np.linspace(0.0, p.duration, 4001)
    force = np.array([p.contact_force(t) for t in times])
    # At touchdown only the pad's damper acts (c |v|); then the force settles onto the plateau
    # from above without ringing, and the plateau is within 5 % of the physical bound.
    assert force[0] == pytest.approx(300.0 * 1.4)
    plateau = force[(times > 0.02) & (times < p.plateau_end)]
    assert plateau.max() - plateau.min() < 1e-4 * plateau.max()
    # (The pad's damper at touchdown gives some of the impulse early, so the plateau may sit a
    # little below the bound; the plan's peak, c |v| at touchdown, does not.)
    assert p.plateau_force == pytest.approx(bound, rel=0.05)
    assert np.all(np.diff(force[times < p.plateau_end]) <= 1e-9)
    assert force[-1] == pytest.approx(weight, rel=1e-6)
    # The CoM impulse equals its momentum at touchdown.
    impulse = np.trapezoid(force - weight, times)
    assert impulse == pytest.approx(mass * 1.4, rel=2e-3)


def test_min_peak_force_beats_the_cubic_on_the_same_stroke():
    cubic = CubicProfile(-1.4)
    p = planner(-1.4, cubic.stroke)
    # The cubic's peak force if the whole leg followed its hip deceleration (it does not: the
    # rig measurement in bench/drop_trial_targets.py also counts the touchdown transient).
    cubic_peak = 19.0 * (9.81 + max(cubic.acceleration(t) for t in np.linspace(0.0, cubic.duration, 2001)))
    assert p.plateau_force < cubic_peak


def test_min_peak_force_slow_start_overshoots_and_short_stroke_shortens_the_ramp():
    fast, slow = planner(), planner(start_time_constant=0.01)
    t = np.linspace(0.0, 0.05, 501)
    assert max(slow.contact_force(x) for x in t) > fast.plateau_force
    short = planner(stroke=0.03, end_ramp_time=0.2)
    assert short.end_ramp_time < 0.2 and short.stroke == pytest.approx(0.03, rel=1e-6)
    with pytest.raises(ValueError, match='stroke'):
        planner(stroke=0.0)


def test_min_peak_force_plans_a_hunt_crossley_pad_with_damping_linearised_at_the_plateau():
    beta = 0.4
    p = planner(contact_damping=0.0, damping_per_force=beta)
    # c = k beta delta_p = beta F_p: exact on the plateau (no pad motion there).
    assert p.c == pytest.approx(beta * p.plateau_force, rel=1e-12)
    assert p.com_velocity(p.duration) == pytest.approx(0.0, abs=1e-6)
    assert p.stroke == pytest.approx(0.23, rel=1e-6)
    # The planner's start force (c |v|) is what the linearised damper gives, not the pad's zero:
    # the plan is conservative there, and the plateau sits between the undamped and KV-300 plans.
    undamped, kelvin_voigt = planner(contact_damping=0.0), planner(contact_damping=300.0)
    assert kelvin_voigt.plateau_force < p.plateau_force < undamped.plateau_force
    with pytest.raises(ValueError):
        planner(damping_per_force=-1.0)


def test_the_ground_compliant_floor_is_below_any_stop_and_is_the_rigid_bound_on_stiff_ground():
    """(F − W)(d + F/k) = m v²/2: the floor solves it, tends to W + m v²/(2d) as k grows, and lies
    below the peak of a real stop through a spring ground in series with a constant-force joint (the
    force ramps up through the spring first, so that stop needs more than the floor)."""
    m, g, v, d = 19.0, 9.81, 1.4, 0.2
    for k in (5e3, 3e4, 1e5):
        floor = ground_compliant_bound(m, g, v, d, k)
        assert (floor - m * g) * (d + floor / k) == pytest.approx(0.5 * m * v * v, rel=1e-9)

        def stops(force, dt=1e-5):
            x, speed, joint = 0.0, v, 0.0        # x: spring compression; joint: its travel
            while speed > 0.0:
                spring = k * x
                if spring >= force:              # the joint slides at the force
                    joint += speed * dt
                    acceleration = force / m - g
                else:
                    x += speed * dt
                    acceleration = spring / m - g
                speed -= acceleration * dt
                if joint > d:
                    return False
            return True

        low, high = m * g, 20 * m * g
        for _ in range(30):
            mid = 0.5 * (low + high)
            low, high = (low, mid) if stops(mid) else (mid, high)
        assert floor < high                      # the best constant-force stop peaks above the floor
        assert floor < constant_deceleration_bound(m, g, v, d)
    assert ground_compliant_bound(m, g, v, d, 1e12) == pytest.approx(constant_deceleration_bound(m, g, v, d))
    with pytest.raises(ValueError, match='stiffness'):
        ground_compliant_bound(m, g, v, d, 0.0)


@pytest.mark.parametrize('speed', [0.5, 1.0, 1.4, 1.8, 2.5, 3.5])
@pytest.mark.parametrize('stiffness', [3e4, 1e5, 3e5, 1e6])
def test_the_plateau_force_solve_equals_the_bisection_with_a_third_of_the_evaluations(speed, stiffness):
    p = planner(-speed, contact_stiffness=stiffness)
    d = p.com_stroke + p.delta_static
    bound = p.mass * speed ** 2 / (2.0 * d)
    low, high = p.weight + 0.5 * bound, p.weight + 50.0 * bound
    calls = []
    travel = p._com_travel
    p._com_travel = lambda *a: calls.append(a) or travel(*a)
    t3 = p.end_ramp_time
    solved = p._illinois(low, travel(low, speed, t3) - d, high, travel(high, speed, t3) - d, speed, t3, d)
    assert len(calls) <= 20
    assert solved == pytest.approx(p._bisect(low, high, speed, t3, d), rel=1e-10)     # float noise of the travel
    assert solved == pytest.approx(p.plateau_force, rel=1e-10)
    assert travel(solved, speed, t3) <= d + 1e-12         # the high side, as the bisection returns
