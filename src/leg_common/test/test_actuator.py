"""The datasheet actuator on its own: envelope, MIT velocity law, friction, reflected inertia, specs."""
from __future__ import annotations

import pytest

from leg_common.actuator import ActuatorSpec, MitActuator, actuator_specs_from_params, envelope_curve

SPEC = dict(name='test', gear_ratio=9.0, peak_torque=120.0, continuous_torque=40.0, no_load_speed=20.0,
            corner_speed=10.0, rotor_inertia=1e-4, coulomb_friction=0.5, viscous_friction=0.1,
            velocity_kd=20.0, velocity_kp=0.0)


def spec(**changes):
    return ActuatorSpec(**{**SPEC, **changes})


def test_envelope_flat_to_the_corner_then_linear_to_zero_at_no_load_speed():
    s = spec()
    assert s.available_torque(1.0, 0.0) == 120.0
    assert s.available_torque(1.0, 10.0) == 120.0
    assert s.available_torque(1.0, 15.0) == pytest.approx(60.0)
    assert s.available_torque(-1.0, -15.0) == pytest.approx(60.0)      # symmetric
    assert s.available_torque(1.0, 25.0) == 0.0
    assert list(envelope_curve(s, [0.0, 15.0, 20.0])) == pytest.approx([120.0, 60.0, 0.0])


def test_braking_a_back_driven_joint_gets_the_peak_at_any_speed():
    # A landing drives the knee backwards while the motor resists: generator quadrant.
    s = spec()
    assert s.available_torque(-1.0, 18.0) == 120.0
    assert s.clip(-500.0, 18.0) == -120.0 and s.clip(500.0, 18.0) == pytest.approx(24.0)


def test_mit_velocity_law_is_kd_times_speed_error_clipped():
    a = MitActuator(spec(coulomb_friction=0.0, viscous_friction=0.0, rotor_inertia=0.0))
    t = a.torque('velocity', 2.0, 1.0)
    assert t.motor == pytest.approx(20.0) and t.joint == pytest.approx(20.0) and not t.saturated
    t = a.torque('velocity', 12.0, 0.0)                 # kd * 12 = 240 > 120
    assert t.motor == 120.0 and t.saturated
    t = a.torque('effort', -30.0, 0.0)                  # torque mode: t_ff passes through
    assert t.motor == -30.0


def test_friction_and_reflected_inertia_reach_the_joint_not_the_motor_reading():
    s = spec()
    a = MitActuator(s)
    t = a.torque('effort', 10.0, 2.0, acceleration=100.0)
    assert s.reflected_inertia == pytest.approx(1e-4 * 81.0)
    assert t.motor == 10.0
    assert t.joint == pytest.approx(10.0 - 0.0081 * 100.0 - (0.5 + 0.1 * 2.0), rel=1e-6)
    assert a.torque('effort', 0.0, 0.0).joint == pytest.approx(0.0)   # smoothed Coulomb: 0 at rest


@pytest.mark.parametrize('change, word', [(dict(peak_torque=0.0), 'peak_torque'),
                                          (dict(corner_speed=30.0), 'corner_speed'),
                                          (dict(continuous_torque=200.0), 'continuous_torque'),
                                          (dict(velocity_kd=float('nan')), 'velocity_kd')])
def test_bad_figures_are_refused_by_name(change, word):
    with pytest.raises(ValueError, match=word):
        spec(**change)


def test_specs_from_parameters_one_per_joint():
    p = {'actuator.name': 'x', **{f'actuator.{k}': [v, v] for k, v in SPEC.items() if k != 'name'}}
    p['actuator.peak_torque'] = [100.0, 120.0]
    hip, knee = actuator_specs_from_params(p)
    assert (hip.peak_torque, knee.peak_torque) == (100.0, 120.0) and knee.name == 'x'
    p['actuator.gear_ratio'] = [9.0]
    with pytest.raises(ValueError, match="'actuator.gear_ratio' needs 2"):
        actuator_specs_from_params(p)


def test_velocity_reference_integrates_the_command_within_the_error_bound():
    from leg_common.actuator import VelocityReference
    r = VelocityReference(0.3)
    assert r.advance(2.0, 0.01, 1.0) == pytest.approx(1.02)      # starts at the measured position
    assert r.advance(2.0, 0.01, 1.0) == pytest.approx(1.04)
    for _ in range(100):                                        # the joint held back: no wind-up
        r.advance(2.0, 0.01, 1.0)
    assert r.position == pytest.approx(1.3)
    assert r.advance(-1.0, 0.01, 1.0) == pytest.approx(1.29)    # turns round at once
    r.reset(0.5)
    assert r.advance(0.0, 0.01, 0.45) == pytest.approx(0.5)
    with pytest.raises(ValueError, match='max_error'):
        VelocityReference(float('nan'))


def hold_under_load(kp: float, seconds: float = 1.0, load: float = -25.7, inertia: float = 0.05,
                    dt: float = 1e-3):
    """A joint in zero-velocity hold under a constant load torque (the leg's weight at the knee),
    integrated like the rig (explicit actuator, semi-implicit joint); returns (position, velocity)."""
    a = MitActuator(spec(velocity_kd=40.0, velocity_kp=kp, coulomb_friction=0.0, viscous_friction=0.0,
                         rotor_inertia=0.0))
    a.reset(0.0)
    p = v = 0.0
    for _ in range(round(seconds / dt)):
        tau = a.torque('velocity', 0.0, v, 0.0, p, dt).joint
        v += dt * (tau + load) / inertia
        p += dt * v
    return p, v


def test_zero_velocity_hold_creeps_without_the_position_term_and_holds_with_it():
    p, v = hold_under_load(kp=0.0)
    assert v == pytest.approx(-25.7 / 40.0, rel=1e-3) and p < -0.6      # damping only: sinks at tau / kd
    p, v = hold_under_load(kp=400.0)
    assert abs(v) < 1e-3 and p == pytest.approx(-25.7 / 400.0, rel=0.02)  # held: the static error tau / kp
    p2, _ = hold_under_load(kp=400.0, seconds=3.0)
    assert p2 == pytest.approx(p, abs=1e-4)                               # and no drift over time


def test_velocity_mode_kp_term_restarts_at_a_mode_change():
    a = MitActuator(spec(velocity_kd=0.0, velocity_kp=100.0))
    a.reset(0.0)
    assert a.commanded_torque('velocity', 1.0, 0.0, 0.0, 0.1) == pytest.approx(10.0)   # kp x 0.1 rad
    assert a.commanded_torque('effort', 5.0, 0.0, 0.5, 0.1) == 5.0
    assert a.commanded_torque('velocity', 0.0, 0.0, 0.5, 0.1) == pytest.approx(0.0)    # from 0.5 rad
    assert a.commanded_torque('velocity', 0.0, 0.0, 0.4, 0.1) == pytest.approx(10.0)
    assert a.commanded_torque('velocity', 0.0, 0.0, -5.0, 0.1) == pytest.approx(120.0)  # bounded error:
    assert spec(velocity_kp=100.0).position_error_limit == pytest.approx(1.2)           # kp x 1.2 = peak
