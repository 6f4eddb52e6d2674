import pytest

from can_motor_driver.joint_map import JointLimits, JointTransform, soft_stop


def test_transform_round_trip_with_direction_gear_and_offset():
    t = JointTransform(direction=-1, gear_ratio=2.0, zero_offset=0.5)
    assert t.joint_position(0.5) == 0.0
    assert t.joint_position(0.5 - 2.0) == pytest.approx(1.0)
    assert t.motor_velocity(1.0) == -2.0 and t.joint_velocity(-2.0) == 1.0
    assert t.motor_torque(10.0) == -5.0 and t.joint_effort(-5.0) == 10.0
    for q in (-1.2, 0.0, 0.7):
        assert t.joint_position(t.motor_position(q)) == pytest.approx(q)


def test_transform_rejects_bad_values():
    with pytest.raises(ValueError, match='direction'):
        JointTransform(direction=0)
    with pytest.raises(ValueError, match='gear ratio'):
        JointTransform(gear_ratio=0.0)


LIMITS = JointLimits(velocity=20.0, effort=100.0, position_min=0.05, position_max=2.6)


def test_soft_stop_past_a_limit():
    assert soft_stop('velocity', -1.0, 0.0, LIMITS, 0.1) == 0.0       # below the knee's minimum: no further
    assert soft_stop('velocity', 1.0, 0.0, LIMITS, 0.1) == 1.0        # back towards the range is fine
    assert soft_stop('velocity', 2.0, 2.7, LIMITS, 0.1) == 0.0
    assert soft_stop('effort', 5.0, 2.7, LIMITS, 0.1) is None         # effort outwards: hold instead
    assert soft_stop('effort', -5.0, 2.7, LIMITS, 0.1) == -5.0


def test_soft_stop_braking_zone_ramps_to_zero():
    assert soft_stop('velocity', 20.0, 2.0, LIMITS, 0.1) == 20.0      # outside the zone: untouched
    assert soft_stop('velocity', 20.0, 2.55, LIMITS, 0.1) == pytest.approx(10.0)   # half way: half the limit
    assert soft_stop('velocity', 3.0, 2.55, LIMITS, 0.1) == 3.0       # already below the ramp
    assert soft_stop('velocity', -20.0, 0.06, LIMITS, 0.1) == pytest.approx(-2.0)
    assert soft_stop('effort', 50.0, 2.58, LIMITS, 0.1) == pytest.approx(10.0)
    assert soft_stop('velocity', 20.0, 2.55, LIMITS, 0.0) == 20.0     # no zone: only the hard stop
