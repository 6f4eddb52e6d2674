import math

import pytest

from can_motor_driver.joint_map import (CommandRejected, JointLimits, JointTransform, check_command, clamp,
                                        limit_velocity)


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


def test_check_command():
    assert check_command([1, 2.5], 2, 'velocity') == [1.0, 2.5]
    with pytest.raises(CommandRejected, match='3 values, expected 2'):
        check_command([1.0, 2.0, 3.0], 2, 'velocity')
    with pytest.raises(CommandRejected, match='non-finite values at index \\[1\\]'):
        check_command([1.0, math.nan], 2, 'effort')
    with pytest.raises(CommandRejected, match='non-finite'):
        check_command([math.inf, 0.0], 2, 'effort')


def test_clamp_and_position_soft_stop():
    assert clamp(30.0, 20.0) == (20.0, True) and clamp(-30.0, 20.0) == (-20.0, True)
    assert clamp(5.0, 20.0) == (5.0, False)
    limits = JointLimits(velocity=20.0, effort=100.0, position_min=0.05, position_max=2.6)
    assert limit_velocity(-1.0, 0.0, limits) == (0.0, True)      # below the knee's minimum: no further
    assert limit_velocity(1.0, 0.0, limits) == (1.0, False)      # back towards the range is fine
    assert limit_velocity(2.0, 2.7, limits) == (0.0, True)
    assert limit_velocity(-25.0, None, limits) == (-20.0, True)  # unknown position: speed limit only
