import math

import pytest

from leg_common.joint_command import (NOT_FINITE, WRONG_LENGTH, CommandRejected, JointCommandLimiter,
                                      clamp)


@pytest.fixture
def limiter():
    return JointCommandLimiter(('hip_joint', 'knee_joint'), (20.0, 10.0), (150.0, 100.0))


def test_within_limits_passes_unchanged(limiter):
    assert limiter.apply('velocity', [1.0, -9.9]) == (1.0, -9.9)
    assert limiter.apply('effort', [-150.0, 100.0]) == (-150.0, 100.0)
    assert (limiter.accepted, limiter.clamped, limiter.rejected_total) == (2, 0, 0)


def test_over_limit_is_clamped_per_joint_and_counted(limiter):
    assert limiter.apply('velocity', [25.0, -10.5]) == (20.0, -10.0)
    assert limiter.apply('effort', [0.0, 101.0]) == (0.0, 100.0)
    assert limiter.apply('effort', [1.0, 1.0]) == (1.0, 1.0)
    assert (limiter.accepted, limiter.clamped, limiter.rejected_total) == (3, 2, 0)


@pytest.mark.parametrize('mode, values, reason', [
    ('velocity', [1.0], WRONG_LENGTH), ('effort', [1.0, 2.0, 3.0], WRONG_LENGTH), ('velocity', [], WRONG_LENGTH),
    ('velocity', [math.nan, 0.0], NOT_FINITE), ('effort', [0.0, -math.inf], NOT_FINITE)])
def test_malformed_commands_are_rejected_and_counted(limiter, mode, values, reason):
    with pytest.raises(CommandRejected) as error:
        limiter.apply(mode, values)
    assert error.value.reason == reason
    assert limiter.rejected[reason] == 1 and limiter.accepted == 0
    assert limiter.counts()['rejected'] == 1 and limiter.counts()['last_rejection'] == str(error.value)


def test_unknown_mode_and_bad_limits():
    limiter = JointCommandLimiter(('a',), (1.0,), (1.0,))
    with pytest.raises(CommandRejected, match='unknown command mode'):
        limiter.apply('position', [0.0])
    with pytest.raises(ValueError, match='positive'):
        JointCommandLimiter(('a',), (0.0,), (1.0,))
    with pytest.raises(ValueError, match='1 velocity limits for 2 joints'):
        JointCommandLimiter(('a', 'b'), (1.0,), (1.0, 1.0))


def test_clamp():
    assert clamp(2.0, 1.0) == (1.0, True) and clamp(-2.0, 1.0) == (-1.0, True) and clamp(0.5, 1.0) == (0.5, False)
